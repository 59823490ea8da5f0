"""split_words: one tokenisation for generated and typed queries; contractions, possessives, quotes."""

import pytest

from nsman.domain.words import content_words, split_words


@pytest.mark.parametrize("text, words", [
    ("Pick up the coca-cola, please!", ["pick", "up", "the", "coca-cola", ",", "please", "!"]),
    ("What's the banana's colour?", ["what", "is", "the", "banana", "'s", "colour", "?"]),
    ("Where’s the mug?", ["where", "is", "the", "mug", "?"]),
    ("There's a cup; that's it.", ["there", "is", "a", "cup", ";", "that", "is", "it", "."]),
    ("I'd like the 'soda can' moved.", ["i", "would", "like", "the", "soda", "can", "moved", "."]),
    ("Don't grab it, I'm fine", ["do", "not", "grab", "it", ",", "i", "am", "fine"]),
    ("Can't you see the books' covers?", ["can", "not", "you", "see", "the", "books", "covers", "?"]),
    ("'", []),
])
def test_split_words(text, words):
    assert split_words(text) == words


def test_template_words_are_unchanged():
    # the engine's questions have no apostrophes: their words are the text's, as before
    text = "Is there a red mug that is left of the leftmost book?"
    assert split_words(text) == text.lower()[:-1].split() + ["?"]
    assert content_words(split_words(text)) == text.lower()[:-1].split()
