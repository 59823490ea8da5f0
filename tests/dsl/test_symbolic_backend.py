"""The SymbolicBackend's word resolution (nsman/dsl/backends/symbolic.py)."""

from __future__ import annotations

import pytest

from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import UnknownConcept


def test_vocabulary_words_resolve_held_out_included():
    b = SymbolicBackend()
    assert b.resolve(("color",), "red") == ("color", "red")
    assert b.resolve(("color",), "cyan") == ("color", "blue")  # a held-out word of the vocabulary
    assert b.resolve(("category",), "soda drink") == ("category", "soda_can")


@pytest.mark.parametrize("word, concept", [("grey", "silver"), ("light blue", "blue"), ("navy", "black"),
                                           ("dark red", "red")])
def test_colour_names_outside_the_vocabulary_resolve_through_the_colour_lexicon(word, concept):
    assert SymbolicBackend().resolve(("color",), word) == ("color", concept)


def test_other_unknown_words_stay_unknown():
    b = SymbolicBackend()
    with pytest.raises(UnknownConcept, match="unknown color concept word 'zebra'"):
        b.resolve(("color",), "zebra")
    with pytest.raises(UnknownConcept, match="unknown material concept word 'grey'"):
        b.resolve(("material",), "grey")  # the lexicon is for colour words only
