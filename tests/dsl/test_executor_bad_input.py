"""Issue 17: the DSL's Python API names a bad program instead of an AttributeError / KeyError."""

import pytest

from nsman.dsl.executor import execute
from nsman.dsl.program import Program, Step
from nsman.dsl.typecheck import ProgramTypeError, check


@pytest.mark.parametrize("bad", [None, 123, ["scene", "count"]])
def test_execute_none_or_a_number_is_a_type_error_naming_it(toy_scene, bad):
    with pytest.raises(TypeError, match=rf"execute: program: expected a Program or program text, got {type(bad).__name__}"):
        execute(bad, toy_scene)


def test_hand_built_program_with_an_unknown_primitive_is_a_type_failure(toy_scene):
    program = Program((Step("scene"), Step("teleport"), Step("count")))
    with pytest.raises(ProgramTypeError, match=r"step 1 `teleport`: unknown primitive"):
        check(program)
    result = execute(program, toy_scene)
    assert result.failure is not None and result.failure.kind == "type" and result.failure.step == 1
    assert "unknown primitive 'teleport'" in result.failure.reason
