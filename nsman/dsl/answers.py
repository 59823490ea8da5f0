"""Answer matching: whether an executed answer (:meth:`ExecutionResult.answer_json`) equals a gold one.

Used by everything that scores an answer: evaluation, REINFORCE's reward, the robot's trials, the tests.
"""

from __future__ import annotations

from typing import Any


def target_of(answer: Any) -> Any:
    """The comparable core of an answer: an action's (action, targets, relation), anything else as it is.
    A ``sort``'s targets are a set (the executor lists them in the scene's object order, which differs
    between the ground-truth scene and the detections), so they compare sorted."""
    if isinstance(answer, dict) and "targets" in answer:
        targets = tuple(answer["targets"])
        if answer.get("action") == "sort":
            targets = tuple(sorted(targets))
        return (answer.get("action"), targets, answer.get("relation"))
    return answer


def answers_match(predicted: Any, gold: Any) -> bool:
    """Whether a predicted JSON answer (see ExecutionResult.answer_json) equals the gold one."""
    if predicted is None:
        return False
    return target_of(predicted) == target_of(gold)
