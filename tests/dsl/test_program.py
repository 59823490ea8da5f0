import numpy as np
import pytest

from nsman.dsl.primitives import PRIMITIVES, Type
from nsman.dsl.program import Program, ProgramParseError, Step, parse_program
from nsman.dsl.sampling import random_program
from nsman.scene.sample import sample_layout

EXAMPLE = "scene filter_category[book] filter_color[white] unique relate[front] filter_category[soda_can] count"


def test_parse_and_format_round_trip():
    p = parse_program(EXAMPLE)
    assert str(p) == EXAMPLE
    assert p.steps[1] == Step("filter_category", "book")
    assert p.tokens()[4] == "relate[front]"
    assert Program.from_tokens(p.tokens()) == p


def test_spaces_inside_brackets_are_normalised():
    p = parse_program("scene  filter_category[ coca-cola   zero ]  unique")
    assert p.steps[1].arg == "coca-cola zero"
    assert str(p) == "scene filter_category[coca-cola zero] unique"


def test_abstract_tokens_use_tag_slots():
    p = parse_program("scene locate[left] scene filter_color[red] unique hyper_relate[closer] filter_category[mug] count")
    assert p.abstract_tokens() == ["scene", "locate[LOC]", "scene", "filter_color[COL]", "unique",
                                   "hyper_relate[HREL]", "filter_category[CAT]", "count"]
    assert p.args() == [(1, "left"), (3, "red"), (5, "closer"), (6, "mug")]


@pytest.mark.parametrize("text, message", [
    ("", "empty program"),
    ("   ", "empty program"),
    ("scene filter_colour[red]", r"step 1 'filter_colour': unknown primitive"),
    ("scene filter_color count", r"step 1 'filter_color': needs an argument"),
    ("scene[x] count", r"step 0 'scene': takes no argument"),
    ("scene filter_color[] count", r"empty argument"),
    ("scene filter_color[red count", r"cannot parse token"),
    ("scene 3count", r"cannot parse token '3count'"),
])
def test_parse_errors_name_the_culprit(text, message):
    with pytest.raises(ProgramParseError, match=message):
        parse_program(text)


def test_random_programs_round_trip():
    rng = np.random.default_rng(0)
    scene = sample_layout(0)
    for _ in range(300):
        p = random_program(rng, scene)
        assert parse_program(str(p)) == p


def test_every_primitive_declares_a_signature():
    assert len(PRIMITIVES) == 27  # scene, unique, 4 per attribute x 3, and 13 more
    assert PRIMITIVES["hyper_relate"].inputs == (Type.OBJ, Type.OBJ)
    assert PRIMITIVES["locate"].output is Type.OBJ
    assert PRIMITIVES["pick_and_place"].tag == "REL" and PRIMITIVES["locate"].tag == "LOC"


def test_parse_accuracy_compares_up_to_wording():
    from nsman.dsl.program import canonical_program

    pred = "scene filter_category[apple juice] unique relate[bigger than] scene filter_color[red] unique relate[next to] and unique grasp"
    gold = "scene filter_category[juice_apple] unique relate[bigger] scene filter_color[red] unique relate[next] and unique grasp"
    assert canonical_program(pred) == canonical_program(gold)
    assert canonical_program(pred.replace("bigger than", "smaller than")) != canonical_program(gold)
