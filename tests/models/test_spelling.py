"""Typo correction: only non-words (not known, not in GloVe) are read as the nearest known word."""

import pytest

from nsman.models.components.spelling import SpellingCorrector, damerau_levenshtein

KNOWN = {"right", "left", "color", "keyboard", "scissors", "biggest", "please", "oranges", "can", "move", "many",
         "the", "of", "bowl", "spoon"}


@pytest.mark.parametrize("a, b, d", [("right", "rihgt", 1), ("color", "colur", 1), ("keyboard", "keybaord", 1),
                                     ("scissors", "scisors", 1), ("move", "moev", 1), ("abc", "abc", 0),
                                     ("kitten", "sitting", 3)])
def test_distance(a, b, d):
    assert damerau_levenshtein(a, b, limit=3) == d


def test_only_non_words_are_corrected():
    dictionary = {"cyan": 1, "magenta": 2, "teh": 3, "right": 4, "can": 5, "color": 6}  # stands in for GloVe
    c = SpellingCorrector(KNOWN, dictionary=dictionary)
    words, fixes = c.correct("put the spoon to the rihgt of the bowl , plese".split())
    assert words[5] == "right" and words[-1] == "please" and fixes == {5: ("rihgt", "right"), 10: ("plese", "please")}
    assert c.suggest("cyan") is None  # a real word (one deletion from 'can'): never turned into another
    assert c.suggest("teh") is None  # shorter than 4 letters
    assert c.suggest("zzzzzz") is None  # nothing within reach
    assert c.suggest("keybaord") == "keyboard" and c.suggest("scisors") == "scissors"


def test_parser_reads_typed_text_with_corrections_only():
    from nsman.models.parser import Parser

    class _Vocab:
        tokens = sorted(KNOWN)

    class _P:
        in_vocab = _Vocab()

    class _Seen(Exception):
        pass

    class _Tagger:  # records what the tagger would read, then stops the parse
        def predict_tags(self, words):
            self.words = words
            raise _Seen

    tagger = _Tagger()
    p = Parser(tagger=tagger, parser=_P())
    p._speller = SpellingCorrector(KNOWN, dictionary={"right": 0, "the": 1, "bowl": 2})
    with pytest.raises(_Seen):
        p.parse_batch(["the rihgt bowl"])
    assert tagger.words == [["the", "right", "bowl"]]
    with pytest.raises(_Seen):
        p.parse_batch([["the", "rihgt", "bowl"]])  # a word list (a dataset record) is taken as it is
    assert tagger.words == [["the", "rihgt", "bowl"]]
    p.spelling = False
    with pytest.raises(_Seen):
        p.parse_batch(["the rihgt bowl"])
    assert tagger.words == [["the", "rihgt", "bowl"]]
