"""Colour names outside the vocabulary resolve through the XKCD / CSS4 colour lexicon."""

from __future__ import annotations

from nsman.domain.colour_names import colour_concept, colour_rgb
from nsman.domain.vocabulary import vocabulary

TRAINED = {v: c.words for v, c in vocabulary().concepts("color").items() if c.words}


def test_lexicon_lookup_spelling_and_unknown_words():
    assert colour_rgb("cyan") == (0.0, 1.0, 1.0)
    assert colour_rgb("Gray") == colour_rgb("grey")  # the XKCD survey's spelling
    assert colour_rgb("light grey") is not None and colour_rgb("table") is None


def test_unseen_colour_words_name_the_nearest_trained_colour():
    # the three held-out gen_test colours, and the words a person might use
    got = {w: colour_concept(w, TRAINED) for w in ("cyan", "magenta", "gray", "crimson", "violet", "ivory")}
    assert got == {"cyan": "blue", "magenta": "purple", "gray": "silver", "crimson": "red",
                   "violet": "purple", "ivory": "white"}
    assert colour_concept("dark blue", TRAINED) == "blue"  # a modifier + a trained word: that word's concept
    assert colour_concept("table", TRAINED) is None
    assert colour_concept("cyan", {"x": ("notacolourword",)}) is None  # no candidate the lexicon knows
