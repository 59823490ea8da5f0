"""Mean and spread over training seeds: ``python scripts/seed_summary.py [data=mini] [seeds=0,1,2] [results=DIR] [name=NAME]``.

Reads what ``python scripts/demo.py --seed N`` wrote, ``outputs/demo[/seed<N>]/eval_<split>.json`` (one
per seed and split: Table 2 on ``val``, Table 4 on ``gen_test``, with the "GT perception" rows), and
prints per seed and as mean / sample standard deviation / min / max:

- val: Table 2 (full pipeline) by column, and Overall with GT perception;
- gen_test: Table 2 Overall and Table 4 by held-out kind (full pipeline, GT perception, GT perception +
  GT tags);
- the free-form dev set (``eval_freeform.json``): Overall with GT perception and full pipeline, and the
  same for the hold-out set (``eval_holdout.json``) where the seed's demo wrote it;
- the tagger's entity F1 per split, as the evaluation decoded (``tagger_f1`` of ``eval_<split>.json``; for
  an older file without it, the ``final metrics`` line of the seed's ``tagger.log``).

Writes ``outputs/tables/seeds_<data>.md`` and ``.json`` (``name=``: ``outputs/tables/<name>.md``).
``results=DIR`` (relative to the checkout) reads another folder laid out as ``outputs/demo``
(``DIR[/seed<N>]/eval_<split>.json``, e.g. evaluations of one setting written with ``eval.py ...
task.out_json=DIR/seed<N>/eval_<split>.json``). A seed whose files are missing is named with the command
that makes them; the summary is over the seeds found (at least one).
"""

from __future__ import annotations

import json
import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsman.checkpoint import ConfigError, MissingInput, exit_on_input_error  # noqa: E402


def parse_args(argv: list[str]) -> dict[str, str]:
    out = {"data": "mini", "seeds": "0,1,2", "results": DEMO, "name": ""}
    for a in argv:
        k, sep, v = a.partition("=")
        if not sep or k not in out:
            raise ConfigError(f"usage: python scripts/seed_summary.py [data=mini] [seeds=0,1,2] [results=outputs/demo] "
                              f"[name=seeds_<data>]; got {a!r}")
        out[k] = v
    try:
        seeds = [int(s) for s in out["seeds"].split(",") if s.strip()]
    except ValueError:
        raise ConfigError(f"seeds={out['seeds']!r}: expected a comma list of integers, e.g. seeds=0,1,2") from None
    if not seeds or any(s < 0 for s in seeds):
        raise ConfigError(f"seeds={out['seeds']!r}: expected non-negative integers")
    out["seeds"] = seeds  # type: ignore[assignment]
    return out


DEMO = "outputs/demo"


def result_path(seed: int, split: str, root: Path = ROOT, results: str = DEMO) -> Path:
    return root / results / (f"seed{seed}" if seed else "") / f"eval_{split}.json"


def tagger_f1(seed: int, root: Path = ROOT, results: str = DEMO) -> dict[str, float]:
    """The tagger stage's entity F1 (%) per split from its demo log's ``final metrics:`` line ({} if absent)."""
    p = root / results / (f"seed{seed}" if seed else "") / "tagger.log"
    if not p.is_file():
        return {}
    line = next((ln for ln in reversed(p.read_text(errors="replace").splitlines()) if ln.startswith("final metrics:")), "")
    out = {}
    for item in line[len("final metrics:"):].split(","):
        k, _, v = item.strip().partition("=")
        if k.endswith("/f1"):
            try:
                out[f"tagger F1 {k[:-3]}"] = 100.0 * float(v)
            except ValueError:
                continue
    return out


def read_result(seed: int, split: str, data: str, root: Path = ROOT, results: str = DEMO) -> dict | None:
    """A seed's ``eval_<split>.json``, None when absent; not JSON, or another dataset's: an error naming it."""
    p = result_path(seed, split, root, results)
    if not p.is_file():
        return None
    try:
        d = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise MissingInput(f"{p}: not JSON ({e.msg} at line {e.lineno}); rerun: python scripts/demo.py "
                           f"--seed {seed} --rerun 'eval {split}'") from None
    if d.get("data") not in (None, data):
        raise ConfigError(f"{p}: numbers of data={d.get('data')}, not data={data}")
    return d


def metrics(val: dict | None, gen: dict | None, free: dict | None = None,
            tagger: dict[str, float] | None = None, holdout: dict | None = None) -> dict[str, float | None]:
    """The numbers one seed contributes, by row label."""
    out: dict[str, float | None] = dict(tagger or {})
    for split, numbers in (("val", val), ("gen_test", gen)):
        if numbers is not None and numbers.get("tagger_f1") is not None:
            out[f"tagger F1 {split}"] = numbers["tagger_f1"]
    if val is not None:
        for col, v in val["table2"].items():
            out[f"val {col}"] = v
        out["val Overall, GT perception"] = val["gt_perception"]["table2"].get("Overall")
    if gen is not None:
        out["gen_test Overall"] = gen["table2"].get("Overall")
        for col, v in (gen.get("table4") or {}).items():
            out[f"gen_test {col}"] = v
        for key, name in (("gt_perception", "GT perception"), ("gt_perception_gt_tags", "GT perception + GT tags")):
            if key in gen:
                out[f"gen_test Overall, {name}"] = gen[key]["table4"].get("Overall")
    if free is not None:
        out["free-form Overall, GT perception"] = free["overall"].get("gt_perception")
        out["free-form Overall, full pipeline"] = free["overall"].get("full_pipeline")
    if holdout is not None:
        out["free-form hold-out Overall, GT perception"] = holdout["overall"].get("gt_perception")
        out["free-form hold-out Overall, full pipeline"] = holdout["overall"].get("full_pipeline")
    return {k: (None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)) for k, v in out.items()}


def summarise(per_seed: dict[int, dict[str, float | None]]) -> dict[str, dict]:
    rows: dict[str, dict] = {}
    labels = [k for m in per_seed.values() for k in m]
    for label in dict.fromkeys(labels):
        vals = [m[label] for m in per_seed.values() if m.get(label) is not None]
        if not vals:
            continue
        rows[label] = {"mean": statistics.fmean(vals), "std": statistics.stdev(vals) if len(vals) > 1 else None,
                       "min": min(vals), "max": max(vals), "n": len(vals),
                       "per_seed": {s: m.get(label) for s, m in per_seed.items()}}
    return rows


def markdown(data: str, seeds: list[int], rows: dict[str, dict], missing: list[str], results: str = DEMO) -> str:
    head = " | ".join(f"seed {s}" for s in seeds)
    where = "" if results == DEMO else f" ({results})"
    lines = [f"## NS-MAN on {data}: mean over seeds {', '.join(map(str, seeds))} (accuracy %){where}", "",
             f"| metric | {head} | mean | std | min | max |", "|---|" + "---:|" * (len(seeds) + 4)]
    for label, r in rows.items():
        cells = ["-" if r["per_seed"].get(s) is None else f"{r['per_seed'][s]:.1f}" for s in seeds]
        lines.append(f"| {label} | " + " | ".join(cells)
                     + f" | {r['mean']:.1f} | {'-' if r['std'] is None else format(r['std'], '.1f')} | {r['min']:.1f} | {r['max']:.1f} |")
    lines += ["", "std: sample standard deviation over the seeds found (-: one seed); each seed retrains every stage "
              "(`python scripts/demo.py --seed N`) on the same dataset."]
    lines += [f"- missing: {m}" for m in missing]
    return "\n".join(lines) + "\n"


def run(argv: list[str], root: Path = ROOT) -> dict:
    """``root``: the checkout whose ``outputs/`` is read and written (the tests point it at a temp dir)."""
    args = parse_args(argv)
    data, seeds, results = args["data"], args["seeds"], args["results"]
    if results != DEMO and not (root / results).is_dir():
        raise MissingInput(f"results={results}: no such folder under {root}")
    per_seed: dict[int, dict[str, float | None]] = {}
    missing: list[str] = []
    for s in seeds:
        loaded = {}
        for split in ("val", "gen_test", "freeform"):
            loaded[split] = read_result(s, split, data, root, results)
            if loaded[split] is None:
                missing.append(f"{result_path(s, split, root, results).relative_to(root)} (python scripts/demo.py --seed {s})")
        if any(v is not None for v in loaded.values()):
            per_seed[s] = metrics(loaded["val"], loaded["gen_test"], loaded["freeform"], tagger_f1(s, root, results),
                                  read_result(s, "holdout", data, root, results))  # optional: older demo runs lack it
    if not per_seed:
        raise MissingInput(f"no seed's evaluation found; run python scripts/demo.py --seed N first ({'; '.join(missing)})")
    rows = summarise(per_seed)
    md = markdown(data, [s for s in seeds if s in per_seed], rows, missing, results)
    print(md)
    out = root / "outputs" / "tables"
    out.mkdir(parents=True, exist_ok=True)
    name = args["name"] or f"seeds_{data}"
    (out / f"{name}.md").write_text(md)
    (out / f"{name}.json").write_text(json.dumps({"data": data, "seeds": list(per_seed), "results": results, "rows": rows,
                                                  "missing": missing}, indent=2) + "\n")
    print(f"wrote {out / f'{name}.md'} and .json")
    return rows


def main(argv: list[str] | None = None) -> None:
    with exit_on_input_error():
        run(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    main()
