import pytest

from nsman.domain.catalogue import synhots
from nsman.domain.vocabulary import VocabularyError, build_vocabulary, vocabulary


def test_every_catalogue_value_has_words():
    v = vocabulary()
    cat = synhots()
    for c in cat.categories:
        assert v.concept("category", c).words
    for c in cat.colors:
        assert v.concept("color", c).words
    for m in cat.materials:
        assert v.concept("material", m).words


def test_heldout_words_of_table_12():
    held = vocabulary().heldout_words()
    for w in ("cyan", "magenta", "gray", "transparent", "metallic", "polymer", "tin", "porcelain", "consumable",
              "pc", "computer screen", "coffee cup", "coke", "birds book", "strawberry juice"):
        assert w in held, w
    train = {cw.word for cw in vocabulary().words(heldout=False)}
    assert not held & train, held & train


def test_resolve_by_value_word_and_kind():
    v = vocabulary()
    assert v.resolve(("color",), "cyan") == ("color", "blue")
    assert v.resolve(("category", "open"), "soda drink") == ("category", "soda_can")
    assert v.resolve(("category", "open"), "Coca-Cola") == ("open", "can_coke")
    assert v.resolve(("category",), "soda_can") == ("category", "soda_can")
    assert v.resolve(("location", "relation"), "leftmost") == ("location", "left")
    assert v.resolve(("relation",), "to the left of") == ("relation", "left")
    assert v.resolve(("color",), "soda") is None
    kinds = {cw.kind for cw in v.lookup_any("orange")}
    assert kinds == {"category", "color"}


def test_malformed_vocabulary_is_rejected_naming_the_field():
    with pytest.raises(VocabularyError, match=r"color\.red\.words"):
        build_vocabulary({"color": {"red": {"words": []}}}, synhots())
    with pytest.raises(VocabularyError, match="unknown concept kind 'colour'"):
        build_vocabulary({"colour": {}}, synhots())
