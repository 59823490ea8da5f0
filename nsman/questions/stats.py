"""Dataset statistics as Markdown (Tables 10 and 13 style): families, templates, tasks, answers, vocabulary."""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path

from nsman.checkpoint import MissingInput
from nsman.domain.vocabulary import vocabulary
from nsman.questions.template import FAMILIES, TASKS, default_templates
from nsman.questions.text import pluralise
from nsman.scene.dataset import read_jsonl

TASK_LABEL = {"count": "VQA count", "exist": "VQA exist", "query": "VQA query", "compare_number": "VQA compare number",
              "compare_attribute": "VQA compare attribute", "ref": "REF", "grasp": "Grasp"}


STATS_FIELDS = ("scene_id", "family", "template", "task", "words", "program", "program_tokens", "args", "answer")


def question_files(path: Path | str) -> list[Path]:
    p = Path(path)
    if p.is_file():
        return [p]
    for d in (p / "questions", p):
        files = sorted(d.glob("*.jsonl"))
        if files:
            return files
    raise MissingInput(f"{p}: no questions/*.jsonl or *.jsonl")


def _pct(a: int, b: int) -> str:
    return f"{100 * a / b:.1f}%" if b else "-"


def stats_markdown(path: Path | str) -> str:
    files = question_files(path)
    recs = [r for f in files for r in read_jsonl(f, STATS_FIELDS)]
    library = default_templates()
    lines = [f"# Dataset statistics: {path}", ""]
    lines.append(f"Files: {', '.join(f.name for f in files)}")
    lines.append("")
    # Table 10 style summary
    scenes = {(r.get("split"), r["scene_id"]) for r in recs}
    by_split = Counter(r.get("split") for r in recs)
    lines += ["## Summary", "", "| split | scenes | questions | templates used | unique programs | mean words |",
              "|---|---:|---:|---:|---:|---:|"]
    for split in sorted(by_split):
        rs = [r for r in recs if r.get("split") == split]
        lines.append(f"| {split} | {len({s for sp, s in scenes if sp == split})} | {len(rs)} | "
                     f"{len({r['template'] for r in rs})} | {len({r['program'] for r in rs})} | "
                     f"{sum(len(r['words']) for r in rs) / len(rs):.1f} |")
    lines.append(f"| **all** | {len(scenes)} | {len(recs)} | {len({r['template'] for r in recs})} | "
                 f"{len({r['program'] for r in recs})} | {sum(len(r['words']) for r in recs) / max(1, len(recs)):.1f} |")
    lines.append("")
    # Table 13 style
    fam_recs = defaultdict(list)
    for r in recs:
        fam_recs[r["family"]].append(r)
    lines += ["## Template families (Table 13)", "",
              "| family | task types | sub-templates (library) | sub-templates used | questions | yes | no | yes % |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
    fams = [f for f in FAMILIES if f in library or f in fam_recs]
    for fam in fams:
        rs = fam_recs.get(fam, [])
        tasks = sorted({t.task for t in library.get(fam, [])} | {r["task"] for r in rs}, key=TASKS.index)
        yes = sum(r["answer"] == "yes" for r in rs)
        no = sum(r["answer"] == "no" for r in rs)
        lines.append(f"| {fam} | {', '.join(TASK_LABEL[t] for t in tasks)} | {len(library.get(fam, []))} | "
                     f"{len({r['template'] for r in rs})} | {len(rs)} | {yes} | {no} | {_pct(yes, yes + no)} |")
    lines.append(f"| **total** | | {sum(len(v) for v in library.values())} | {len({r['template'] for r in recs})} | "
                 f"{len(recs)} | | | |")
    lines.append("")
    # tasks
    tc = Counter(r["task"] for r in recs)
    lines += ["## Questions per task", "", "| task | questions | share |", "|---|---:|---:|"]
    for t in TASKS:
        lines.append(f"| {TASK_LABEL[t]} | {tc[t]} | {_pct(tc[t], len(recs))} |")
    lines.append("")
    # answers
    lines += ["## Answer distributions", ""]
    counts = Counter(r["answer"] for r in recs if r["task"] == "count")
    if counts:
        lines += ["Count answers: " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())), ""]
    for attr in ("color", "material", "category"):
        q = Counter(r["answer"] for r in recs if r["task"] == "query" and r["program_tokens"][-1] == f"query_{attr}")
        if q:
            lines += [f"Query {attr} answers: " + ", ".join(f"{k}: {v}" for k, v in q.most_common()), ""]
    cmp_ = Counter((r["program_tokens"][-1], r["answer"]) for r in recs if r["task"].startswith("compare"))
    if cmp_:
        lines += ["Comparison answers: " + ", ".join(f"{k[0]} {k[1]}: {v}" for k, v in sorted(cmp_.items())), ""]
    # gen-test kinds
    kinds = Counter(k for r in recs if r.get("split_kind") for k in r["split_kind"])
    if kinds:
        lines += ["## Generalization-test kinds (Table 4)", "", "| kind | questions |", "|---|---:|"]
        for k in ("category", "color", "material", "open"):
            lines.append(f"| {k} | {kinds[k]} |")
        lines.append("")
    # vocabulary coverage
    vocab = vocabulary()
    used_values = defaultdict(set)
    used_words = defaultdict(set)
    for r in recs:
        for s, e, kind, value, _ in r["args"]:
            used_values[kind].add(value)
            used_words[kind].add(" ".join(r["words"][s:e]))
    lines += ["## Vocabulary coverage", "", "| kind | concepts used | training words used | held-out words used |",
              "|---|---:|---:|---:|"]
    for kind in ("category", "open", "color", "material", "relation", "location", "hyper"):
        cs = vocab.concepts(kind)
        if kind == "category":
            from nsman.domain.catalogue import synhots

            cs = {k: v for k, v in cs.items() if k in synhots().categories}
        train_words = {w for c in cs.values() for w in c.words}
        held = {w for c in cs.values() for w in c.heldout}
        uw = used_words[kind]
        # a word counts as used in its own form or its plural (pluralise is the engine's own rule)
        uw_train = {w for w in train_words if w in uw or pluralise(w) in uw}
        uw_held = {w for w in held if w in uw or pluralise(w) in uw}
        lines.append(f"| {kind} | {len(used_values[kind] & set(cs))}/{len(cs)} | {len(uw_train)}/{len(train_words)} | "
                     f"{len(uw_held)}/{len(held)} |")
    lines.append("")
    return "\n".join(lines)
