from __future__ import annotations

import random

from nsman.questions.template import compile_phrasing
from nsman.questions.text import abstract, pluralise, render, sentence


def test_pluralise():
    assert pluralise("juice box") == "juice boxes"
    assert pluralise("knife") == "knives"
    assert pluralise("peach") == "peaches"
    assert pluralise("cup") == "cups"
    assert pluralise("scissors") == "scissors"
    assert pluralise("potato chips package") == "potato chips packages"


def test_render_tags_articles_and_abstract():
    parts = compile_phrasing("Is there a <C1> <Y1> [that is] <R1> the <X2>?", "t")
    words, tags, spans = render(parts, random.Random(0), {"C1": "orange", "Y1": "juice box", "R1": "to the left of",
                                                          "X2": "coca-cola"}, lambda s: {"C": "COL", "Y": "CAT",
                                                                                        "R": "REL", "X": "CAT"}[s[0]])
    assert words[:3] == ["Is", "there", "an"]  # a -> an before a vowel
    i = words.index("juice")
    assert tags[i - 1: i + 2] == ["B-COL", "B-CAT", "I-CAT"]
    j = words.index("to")
    assert tags[j: j + 4] == ["B-REL", "I-REL", "I-REL", "I-REL"]
    assert sentence(words).endswith("coca-cola?")
    ab = abstract([w.lower() for w in words], spans, lambda s: {"C": "COL", "Y": "CAT", "R": "REL", "X": "CAT"}[s[0]])
    assert ab[:5] == ["is", "there", "an", "COL", "CAT"] and ab[-3:] == ["the", "CAT", "?"]


def test_empty_category_reads_thing():
    parts = compile_phrasing("How many <C1> <Y1s> are there?", "t")
    words, tags, _ = render(parts, random.Random(1), {"C1": "red", "Y1": None}, lambda s: "COL")
    assert words[3] in ("things", "objects") and tags[3] == "O"
