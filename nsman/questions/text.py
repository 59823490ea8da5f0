"""Rendering a phrasing into words: slot words, optional words, plurals, articles, IOB tags, abstraction."""

from __future__ import annotations

import random
from collections.abc import Callable

from nsman.domain.words import PUNCT
from nsman.questions.template import Part

IRREGULAR_PLURAL = {
    "knife": "knives", "mouse": "mice", "scissors": "scissors", "pringles": "pringles", "milk": "milks",
}
VOWELS = frozenset("aeiou")
NULL_HEAD = (("thing", "object"), ("things", "objects"))

TAGS: tuple[str, ...] = ("O", "B-CAT", "I-CAT", "B-COL", "I-COL", "B-MAT", "I-MAT", "B-REL", "I-REL",
                         "B-LOC", "I-LOC", "B-HREL", "I-HREL")


def pluralise(phrase: str) -> str:
    """Plural of a (multi-word) noun phrase: the last word is inflected ('juice box' -> 'juice boxes')."""
    words = phrase.split()
    last = words[-1]
    if last in IRREGULAR_PLURAL:
        plural = IRREGULAR_PLURAL[last]
    elif last.endswith(("s", "x", "ch", "sh")):
        plural = last + "es"
    elif last.endswith("y") and len(last) > 1 and last[-2] not in VOWELS:
        plural = last[:-1] + "ies"
    else:
        plural = last + "s"
    return " ".join(words[:-1] + [plural])


def render(
    parts: tuple[Part, ...],
    rng: random.Random,
    slot_words: dict[str, str | None],
    slot_tag: Callable[[str], str],
) -> tuple[list[str], list[str], list[tuple[int, int, str]]]:
    """Words (original case), IOB tags, and (start, end, slot) spans of the filled slots."""
    words: list[str] = []
    tags: list[str] = []
    spans: list[tuple[int, int, str]] = []
    for p in parts:
        if p.kind == "word":
            words.append(p.value)
            tags.append("O")
        elif p.kind == "alt":
            opts = p.options
            choice = opts[rng.randrange(len(opts))]
            words.extend(choice)
            tags.extend("O" * len(choice))
        else:
            w = slot_words.get(p.value)
            if w is None:
                if p.value[0] == "Y":  # an empty category reads 'thing' / 'object'
                    heads = NULL_HEAD[1 if p.plural else 0]
                    words.append(heads[rng.randrange(2)])
                    tags.append("O")
                continue
            if p.plural:
                w = pluralise(w)
            toks = w.split()
            tag = slot_tag(p.value)
            spans.append((len(words), len(words) + len(toks), p.value))
            words.extend(toks)
            tags.append(f"B-{tag}")
            tags.extend(f"I-{tag}" for _ in toks[1:])
    # articles: 'a' before a vowel sound -> 'an'
    for i in range(len(words) - 1):
        if words[i] in ("a", "A") and words[i + 1][:1].lower() in VOWELS:
            words[i] = words[i] + "n"
    return words, tags, spans


def sentence(words: list[str]) -> str:
    """Words -> question text: no space before punctuation, first letter capitalised."""
    out = ""
    for w in words:
        if w in PUNCT or not out:
            out += w
        else:
            out += " " + w
    return out[:1].upper() + out[1:]


def abstract(words: list[str], spans: list[tuple[int, int, str]], slot_tag: Callable[[str], str]) -> list[str]:
    """The tag-abstracted sequence: every concept phrase replaced by its tag ('how many COL CAT ...')."""
    starts = {s: (e, slot) for s, e, slot in spans}
    out, i = [], 0
    while i < len(words):
        if i in starts:
            e, slot = starts[i]
            out.append(slot_tag(slot))
            i = e
        else:
            out.append(words[i])
            i += 1
    return out
