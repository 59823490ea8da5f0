"""What programs does a trained NS-VQA program generator write? ``python scripts/nsvqa_programs.py
[data=mini] [split=val] [ckpt=checkpoints/<data>/nsvqa_reinforce.ckpt] [top=3] [out=outputs/tables/nsvqa_programs_<data>_<split>_<ckpt name>.md]``

Per Table-2 column of the split: the share of questions whose predicted program is exactly the gold one,
the share ending in the column's most common predicted tail (its last three tokens), and the most common
tails. A policy that found a shortcut shows one tail for a whole column (e.g. ``scene exist`` for every
yes/no question: the prior answer, whatever the question). The Markdown table is printed and written to
``out``. ``ckpt`` may be an ``nsvqa_parser`` (supervised) or an ``nsvqa_reinforce`` checkpoint.
"""

from __future__ import annotations

import sys
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsman.checkpoint import ConfigError, exit_on_input_error  # noqa: E402

OPTIONS = ("data", "split", "ckpt", "top", "out")


def parse_args(argv: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for a in argv:
        k, sep, v = a.partition("=")
        if not sep or k not in OPTIONS:
            raise ConfigError(f"usage: python scripts/nsvqa_programs.py [{'=... '.join(OPTIONS)}=...]; got {a!r}")
        out[k] = v
    if not out.get("top", "3").isdigit() or int(out.get("top", "3")) < 1:
        raise ConfigError(f"top={out['top']!r}: expected a positive integer")
    return out


def tail(tokens: list[str], n: int = 3) -> str:
    return " ".join(tokens[-n:]) if tokens else "(no program)"


def summarise(records: list[dict], predicted: list[list[str]], top: int = 3) -> list[dict]:
    """Per column (Table-2 order, then Overall): n, exact-program %, the commonest tails with their share."""
    from nsman.eval.question_types import TABLE2_COLUMNS, column_of

    by: dict[str, list[tuple[dict, list[str]]]] = defaultdict(list)
    for r, p in zip(records, predicted):
        by[column_of(r["task"])].append((r, p))
        by["Overall"].append((r, p))
    rows = []
    for col in (*TABLE2_COLUMNS, "Overall"):
        pairs = by.get(col, [])
        if not pairs:
            continue
        n = len(pairs)
        tails = Counter(tail(p) for _, p in pairs).most_common(top)
        rows.append({"column": col, "n": n,
                     "exact": 100.0 * sum(p == r["program_tokens"] for r, p in pairs) / n,
                     "tails": [(t, 100.0 * c / n) for t, c in tails]})
    return rows


def markdown(rows: list[dict], title: str) -> str:
    lines = [f"{title}", "", "| column | questions | exact program % | commonest predicted tails (share %) |",
             "|---|---:|---:|---|"]
    for r in rows:
        tails = "; ".join(f"`{t}` {s:.1f}" for t, s in r["tails"])
        lines.append(f"| {r['column']} | {r['n']} | {r['exact']:.1f} | {tails} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> None:
    with exit_on_input_error():  # a bad argument, a missing or wrong checkpoint, a missing questions file: one line, exit 2
        run(argv)


def run(argv: list[str]) -> None:
    import torch

    from nsman.checkpoint import CheckpointError, load_module, require_file
    from nsman.scene.dataset import load_questions

    args = parse_args(argv)
    data, split = args.get("data", "mini"), args.get("split", "val")
    ckpt = args.get("ckpt") or f"checkpoints/{data}/nsvqa_reinforce.ckpt"
    out = Path(args.get("out") or f"outputs/tables/nsvqa_programs_{data}_{split}_{Path(ckpt).stem}.md")
    torch.set_num_threads(1)
    require_file(ROOT / ckpt, "ckpt", f"train it first: python train.py stage=nsvqa_reinforce data={data}")
    records = load_questions(ROOT / "data" / data, split)
    module = load_module(ROOT / ckpt)  # ROOT / an absolute path is that path
    parser = getattr(module, "parser", module)  # a REINFORCE module holds the generator it fine-tuned
    if not hasattr(parser, "parse_tokens"):
        raise CheckpointError(f"ckpt: {ckpt} is not an NS-VQA program generator ({type(module).__name__})")
    predicted = parser.parse_tokens([r["words"] for r in records])
    text = markdown(summarise(records, predicted, int(args.get("top", 3))),
                    f"NS-VQA programs on {data}/{split} ({len(records)} questions; {ckpt})")
    print(text)
    out = ROOT / out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"written: {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")


if __name__ == "__main__":
    main(sys.argv[1:])
