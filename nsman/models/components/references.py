"""References the templates never make, read on the tagged query before the parser sees it.

- **A pronoun in a parallel relation** ("are more things left of the mug than right of *it*?", "is there less stuff in
  front of the bowl than behind *it*?"): a pronoun right after a relation phrase, when an earlier relation phrase of
  the same clause is joined to it by "than" / "and" / "or", is that relation's anchor noun phrase ("right of the
  mug"). The templates' pronoun ("there is a pink thing; is there a book further than *it*?") refers across a
  clause break to the clause's subject and is left to the parser, which learned it.
- **The viewer as the first anchor of a comparison** ("how many things are closer to *me* than the mug?", "is
  anything closer to *you* than the cup?", "closer to *the camera* than the keyboard"; the training questions say
  "closest to the camera" for the location): the vocabulary's viewer-relative relations ("closer than", "further
  than") already mean "to the viewer", so "closer to me than the mug" is the relation "closer than" with the
  anchor "the mug".

No template question of mini (train, val, gen_test) has either, so the parses of the dataset's questions are
unchanged; ``ParseResult.rewrites`` lists what was read (tests/models/test_references.py).
"""

from __future__ import annotations

from functools import cache

from nsman.domain.words import PUNCT
from nsman.models.components.tags import spans_of

PRONOUNS = frozenset({"it", "them"})
VIEWPOINTS = (("me",), ("you",), ("us",), ("the", "camera"))  # the viewer, as the questions name it
VIEWER = frozenset({"closer", "further"})  # measured from the viewer's edge of the table (nsman/scene/relations.py)
JOINERS = frozenset({"than", "and", "or"})
MAX_ANCHOR = 6  # words of an anchor noun phrase copied for a pronoun


@cache
def _viewer_relations() -> frozenset[str]:
    """Relation words "<comparative> than" of the viewer-relative relations ("closer than", "further than": nearer
    to / farther from the camera than the anchor)."""
    from nsman.domain.vocabulary import vocabulary

    return frozenset(w.word for w in vocabulary().words(heldout=False)
                     if w.kind == "relation" and w.concept in VIEWER and w.word.endswith(" than"))


def resolve_references(words: list[str], tags: list[str]) -> tuple[list[str], list[str], list[tuple[str, str]]]:
    """(words, tags, rewrites): the query with the references above read; ``rewrites`` holds (what was written,
    how it is read) per rewrite. The input lists are not modified."""
    words, tags, rewrites = list(words), list(tags), []
    words, tags = _viewer_comparisons(words, tags, rewrites)
    words, tags = _parallel_pronouns(words, tags, rewrites)
    return words, tags, rewrites


def _viewer_comparisons(words, tags, rewrites):
    for s, e, t in reversed(spans_of(tags)):  # from the end: earlier indices stay valid
        if t not in ("REL", "HREL"):
            continue
        view = next((v for v in VIEWPOINTS if tuple(words[e:e + len(v)]) == v), None)
        end = e + len(view) if view else e
        if view is None or end >= len(words) or words[end] != "than" or any(x != "O" for x in tags[e:end + 1]):
            continue
        relation = f"{words[s]} than"
        if relation not in _viewer_relations():
            continue
        rewrites.append((" ".join(words[s:end + 1]), relation))
        words[s:end + 1] = relation.split()
        tags[s:end + 1] = ["B-REL", "I-REL"]
    return words, tags


def _anchor(words, tags, start) -> tuple[int, int] | None:
    """The noun phrase right after a relation phrase ending at ``start``: up to the end of its first category
    phrase ("the mug", "the red mug"), at most ``MAX_ANCHOR`` words, no relation inside; None if there is none."""
    for s, e, t in spans_of(tags):
        if s < start:
            continue
        if t in ("REL", "HREL") or e - start > MAX_ANCHOR or any(w in PUNCT for w in words[start:e]):
            return None
        if t == "CAT":
            return start, e
    return None


def _parallel_pronouns(words, tags, rewrites):
    for i in range(len(words) - 1, -1, -1):
        if words[i] not in PRONOUNS or tags[i] != "O":
            continue
        spans = spans_of(tags)
        rel = [(s, e) for s, e, t in spans if t == "REL"]
        here = next(((s, e) for s, e in rel if e == i), None)
        if here is None:
            continue
        earlier = [(s, e) for s, e in rel if e <= here[0]]
        if not earlier:
            continue
        s0, e0 = earlier[-1]
        between = words[e0:here[0]]
        if any(w in PUNCT for w in between) or not JOINERS & set(between):
            continue
        np_ = _anchor(words, tags, e0)
        if np_ is None:
            continue
        a, b = np_
        rewrites.append((words[i], " ".join(words[a:b])))
        words[i:i + 1], tags[i:i + 1] = words[a:b], tags[a:b]
    return words, tags
