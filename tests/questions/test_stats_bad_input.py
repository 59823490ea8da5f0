"""Issue 17: ``scripts/dataset_stats.py`` on a bad question file: one line naming file and line, exit 2."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from nsman.questions.stats import stats_markdown
from nsman.scene.dataset import QuestionDataError

ROOT = Path(__file__).resolve().parents[2]
GOOD = {"id": "q1", "scene_id": "s1", "split": "train", "family": "f", "template": "t", "task": "count",
        "words": ["how"], "program": "scene count", "program_tokens": ["scene", "count"], "args": [], "answer": "1"}


@pytest.mark.parametrize("second, message", [
    ({k: v for k, v in GOOD.items() if k != "scene_id"}, r"q.jsonl:2: record 'q1' lacks scene_id"),
    (["a", "list"], r"q.jsonl:2: expected a JSON object, got a list"),
])
def test_dataset_stats_on_a_bad_record_names_file_and_line(tmp_path, second, message):
    p = tmp_path / "q.jsonl"
    p.write_text(json.dumps(GOOD) + "\n" + json.dumps(second) + "\n")
    with pytest.raises(QuestionDataError, match=message):
        stats_markdown(p)


def test_dataset_stats_script_on_a_record_without_scene_id_exits_2(tmp_path):
    p = tmp_path / "q.jsonl"
    p.write_text(json.dumps({k: v for k, v in GOOD.items() if k != "scene_id"}) + "\n")
    r = subprocess.run([sys.executable, "scripts/dataset_stats.py", str(p)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == f"error: {p}:1: record 'q1' lacks scene_id"
