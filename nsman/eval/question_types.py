"""Question types, in one place: which Table-2 / Table-4 column a question counts in.

Whether a predicted answer matches a gold one is the DSL's: :func:`nsman.dsl.answers.answers_match`.

Table 2 columns: Count, Exist, Compare Number, Compare Attribute, Query, REF (Grasp questions count
as REF: both ask for the one target object). Table 4 columns: the held-out kind of a gen-test
question (category, colour, material, open).
"""

from __future__ import annotations

from collections import defaultdict

TABLE2_COLUMNS: tuple[str, ...] = ("Count", "Exist", "Compare Number", "Compare Attribute", "Query", "REF")
COLUMN_OF_TASK: dict[str, str] = {
    "count": "Count",
    "exist": "Exist",
    "compare_number": "Compare Number",
    "compare_attribute": "Compare Attribute",
    "query": "Query",
    "ref": "REF",
    "grasp": "REF",
}
TABLE4_COLUMNS: tuple[str, ...] = ("category", "color", "material", "open")


def column_of(task: str) -> str:
    try:
        return COLUMN_OF_TASK[task]
    except KeyError:
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(COLUMN_OF_TASK)}") from None


def tally(records: list[dict], correct: list[bool]) -> dict[str, dict[str, float]]:
    """Accuracy (%) per Table-2 column and per Table-4 held-out kind (``split_kind``), with Overall."""
    by_col: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    by_kind: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for rec, ok in zip(records, correct):
        for key in (column_of(rec["task"]), "Overall"):
            by_col[key][0] += bool(ok)
            by_col[key][1] += 1
        for kind in (rec.get("split_kind") or []) + ["Overall"]:
            by_kind[kind][0] += bool(ok)
            by_kind[kind][1] += 1

    def pct(c):
        return 100.0 * c[0] / c[1] if c[1] else float("nan")

    return {"table2": {c: pct(by_col[c]) for c in (*TABLE2_COLUMNS, "Overall")},
            "table4": {c: pct(by_kind[c]) for c in (*TABLE4_COLUMNS, "Overall")}}
