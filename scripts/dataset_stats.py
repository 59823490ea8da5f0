"""Print question-dataset statistics as Markdown: ``python scripts/dataset_stats.py <dataset dir | file.jsonl>``.

Reads ``<dir>/questions/*.jsonl`` (or ``<dir>/*.jsonl``, or one file): per-family template counts, questions
per task, answer distributions (yes/no share per family), gen-test kinds and vocabulary coverage.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nsman.checkpoint import exit_on_input_error  # noqa: E402
from nsman.questions.stats import stats_markdown  # noqa: E402


def main(argv: list[str]) -> int:
    if len(argv) != 1 or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    with exit_on_input_error():  # a missing or malformed question file: one line, exit 2
        print(stats_markdown(argv[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
