"""Question types, in one place: which Table-2 / Table-4 column a question counts in.

Whether a predicted answer matches a gold one is the DSL's: :func:`nsman.dsl.answers.answers_match`.

Table 2 columns: Count, Exist, Compare Number, Compare Attribute, Query, REF (Grasp questions count
as REF: both ask for the one target object). Table 4 columns: the held-out kind of a gen-test
question (category, colour, material, open).
"""

from __future__ import annotations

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
