"""IOB spans, tag abstraction and entity-level F1."""

import pytest

from nsman.models.components.tags import TAGS, EntityF1, TagError, abstract, spans_of, tag_ids


def test_thirteen_tags_and_spans():
    assert len(TAGS) == 13 and TAGS[0] == "O"
    tags = ["O", "B-REL", "I-REL", "I-REL", "O", "B-CAT", "I-COL", "B-COL", "B-COL"]
    assert spans_of(tags) == [(1, 4, "REL"), (5, 6, "CAT"), (6, 7, "COL"), (7, 8, "COL"), (8, 9, "COL")]
    with pytest.raises(TagError, match="unknown tag 'B-FOO'"):
        tag_ids(["O", "B-FOO"])


def test_abstract_replaces_each_phrase_by_its_tag():
    words = "is the red mug to the left of the book ?".split()
    tags = ["O", "O", "B-COL", "B-CAT", "B-REL", "I-REL", "I-REL", "I-REL", "O", "B-CAT", "O"]
    a = abstract(words, tags)
    assert a.tokens == ("is", "the", "COL", "CAT", "REL", "the", "CAT", "?")
    assert a.phrase(4) == "to the left of" and a.position_of_span(9, 10) == 6
    with pytest.raises(TagError):
        a.phrase(0)


def test_entity_f1_counts_exact_spans_only():
    m = EntityF1()
    gold = [["B-COL", "B-CAT", "O", "B-REL", "I-REL"]]
    m.update([["B-COL", "B-CAT", "O", "B-REL", "O"]], gold)  # 2 tp, 1 fp (REL 3-4), 1 fn (REL 3-5)
    assert abs(float(m.compute()) - 4 / 6) < 1e-6
    m.reset()
    m.update(gold, gold)
    assert float(m.compute()) == 1.0
