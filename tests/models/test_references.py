"""References read on the tagged query before the parser (nsman.models.components.references)."""

import json
from pathlib import Path

import pytest

from nsman.models.components.references import resolve_references


def _t(s):
    return s.split()


def test_a_pronoun_in_a_parallel_relation_is_the_earlier_anchor():
    words = _t("are more things left of the red mug than right of it ?")
    tags = _t("O O O B-REL I-REL O B-COL B-CAT O B-REL I-REL O O")
    w, t, rw = resolve_references(words, tags)
    assert w == _t("are more things left of the red mug than right of the red mug ?")
    assert t == _t("O O O B-REL I-REL O B-COL B-CAT O B-REL I-REL O B-COL B-CAT O")
    assert rw == [("it", "the red mug")]
    assert words[-2] == "it"  # the input is not modified


def test_a_pronoun_across_a_clause_break_is_left_to_the_parser():
    # the templates' anaphora: "it" is the first clause's subject, not the last anchor
    words = _t("there is a purple object behind the bowl ; is there a cup left of it ?")
    tags = _t("O O O B-COL O B-REL O B-CAT O O O O B-CAT B-REL I-REL O O")
    assert resolve_references(words, tags) == (words, tags, [])
    lone = _t("is there a cup left of it ?")  # no earlier relation
    assert resolve_references(lone, _t("O O O B-CAT B-REL I-REL O O"))[2] == []


@pytest.mark.parametrize("viewer", ["me", "you", "the camera"])
def test_the_viewer_as_first_anchor_is_the_viewer_relative_relation(viewer):
    words = _t(f"how many things are closer to {viewer} than the mug ?")
    n = len(viewer.split())
    tags = _t("O O O O B-HREL I-HREL") + ["O"] * n + _t("O O B-CAT O")
    w, t, rw = resolve_references(words, tags)
    assert w == _t("how many things are closer than the mug ?")
    assert t == _t("O O O O B-REL I-REL O B-CAT O")
    assert rw == [(f"closer to {viewer} than", "closer than")]
    # an object as the first anchor is a real hyper-relation; "bigger" is not measured from the viewer
    obj = _t("how many things are closer to the cup than the mug ?")
    assert resolve_references(obj, _t("O O O O B-HREL I-HREL O B-CAT O O B-CAT O"))[2] == []
    big = _t("how many things are bigger to me than the mug ?")
    assert resolve_references(big, _t("O O O O B-REL I-REL O O O B-CAT O"))[2] == []


def test_no_template_question_is_rewritten():
    root = Path(__file__).resolve().parents[2] / "data" / "mini" / "questions"
    files = [root / f"{s}.jsonl" for s in ("val", "gen_test")]
    if not all(f.is_file() for f in files):
        pytest.skip("data/mini not generated (make data)")
    for f in files:
        for line in f.open():
            r = json.loads(line)
            assert resolve_references(r["words"], r["tags"])[2] == [], " ".join(r["words"])
