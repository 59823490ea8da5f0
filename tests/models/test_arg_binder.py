"""Tag-conditioned attention LSA: one-to-one slot binding, leftovers, missing tags."""

import numpy as np
import pytest

from nsman.models.components.arg_binder import BindingError, bind, slot_tag

PROGRAM = ["scene", "filter_color[COL]", "unique", "relate[REL]", "filter_color[COL]", "count"]
QUERY = ["how", "many", "COL", "things", "are", "REL", "the", "COL", "thing", "?"]


def test_hungarian_binds_distinct_phrases_even_when_argmax_collides():
    att = np.full((len(PROGRAM), len(QUERY)), 0.01)
    att[1, 7], att[1, 2] = 0.5, 0.4  # step 1 prefers position 7 ...
    att[4, 7], att[4, 2] = 0.9, 0.05  # ... and step 4 prefers it much more
    att[3, 5] = 0.3
    got = {b.step: b.position for b in bind(PROGRAM, QUERY, att)}
    assert got == {1: 2, 3: 5, 4: 7}  # the argmax would give 7 twice
    assert slot_tag("hyper_relate[HREL]") == "HREL" and slot_tag("count") is None


def test_more_slots_than_phrases_reuse_and_missing_tag_is_named():
    q = ["is", "the", "COL", "thing", "REL", "the", "CAT", "?"]
    prog = ["scene", "filter_color[COL]", "filter_color[COL]", "unique", "relate[REL]"]
    out = bind(prog, q, np.ones((len(prog), len(q))))
    assert [b.position for b in out] == [2, 2, 4]
    with pytest.raises(BindingError, match="step 1 `filter_material\\[MAT\\]` needs a MAT word"):
        bind(["scene", "filter_material[MAT]"], q, np.ones((2, len(q))))
