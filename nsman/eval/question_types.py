"""Question types, in one place: which Table-2 / Table-4 column a question counts in, and answer matching.

Table 2 columns: Count, Exist, Compare Number, Compare Attribute, Query, REF (Grasp questions count
as REF: both ask for the one target object). Table 4 columns: the held-out kind of a gen-test
question (category, colour, material, open).
"""

from __future__ import annotations

from typing import Any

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


def target_of(answer: Any) -> Any:
    """The comparable core of an answer: an action's targets, anything else as it is."""
    if isinstance(answer, dict) and "targets" in answer:
        return (answer.get("action"), tuple(answer["targets"]), answer.get("relation"))
    return answer


def answers_match(predicted: Any, gold: Any) -> bool:
    """Whether a predicted JSON answer (see ExecutionResult.answer_json) equals the gold one."""
    if predicted is None:
        return False
    return target_of(predicted) == target_of(gold)
