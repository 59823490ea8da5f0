"""Answer matching: whether an executed answer (:meth:`ExecutionResult.answer_json`) equals a gold one.

Used by everything that scores an answer: evaluation, REINFORCE's reward, the tests.
"""

from __future__ import annotations

from typing import Any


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
