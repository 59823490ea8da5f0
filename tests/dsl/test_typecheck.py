import numpy as np
import pytest

from nsman.dsl.primitives import Type
from nsman.dsl.program import parse_program
from nsman.dsl.sampling import random_program
from nsman.dsl.typecheck import ProgramTypeError, check
from nsman.scene.sample import sample_layout


@pytest.mark.parametrize("text, out", [
    ("scene count", Type.INT),
    ("scene filter_color[red] unique query_material", Type.MATERIAL),
    ("scene filter_color[red] count scene filter_color[blue] count greater", Type.BOOL),
    ("scene unique scene unique hyper_relate[closer]", Type.OBJSET),
    ("scene filter_color[red] unique scene filter_color[blue] unique pick_and_place[left]", Type.ACTION),
    ("scene filter_category[cup] sort", Type.ACTION),
])
def test_well_typed(text, out):
    assert check(parse_program(text)) is out


@pytest.mark.parametrize("text, step, message", [
    ("scene count unique", 2, r"step 2 `unique`: type mismatch: expects \(ObjSet\), got \(Int\)"),
    ("scene and", 1, r"step 1 `and`: needs 2 inputs, but only 1"),
    ("scene unique query_color scene unique query_material equal_color", 6, r"expects \(Concept\[color\], Concept\[color\]\)"),
    ("scene unique relate[left] grasp", 3, r"type mismatch: expects \(Obj\), got \(ObjSet\)"),
    ("scene filter_color[red] scene filter_color[blue]", None, r"leaves 2 values"),
])
def test_ill_typed_rejected_naming_step_and_reason(text, step, message):
    with pytest.raises(ProgramTypeError, match=message) as e:
        check(parse_program(text))
    assert e.value.step == step


def test_random_programs_are_well_typed():
    rng = np.random.default_rng(1)
    scene = sample_layout(1)
    for _ in range(500):
        check(random_program(rng, scene))
