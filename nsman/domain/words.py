"""Words of a query, in one rule for the whole system: lower case, ``? . , ; !`` as their own tokens.

The question engine's records' ``words`` follow it (:mod:`nsman.questions.text` renders punctuation as
tokens of its own), and the parser splits a user's text with it (:class:`nsman.models.parser.Parser`),
so a typed query and a generated one tokenise alike.
"""

from __future__ import annotations

PUNCT = frozenset("?.,;!")


def split_words(text: str) -> list[str]:
    """Lower-case words with ``? . , ; !`` as their own tokens (the question engine's ``words``)."""
    out: list[str] = []
    for raw in str(text).lower().split():
        lead: list[str] = []
        while raw and raw[0] in PUNCT:
            lead.append(raw[0])
            raw = raw[1:]
        trail: list[str] = []
        while raw and raw[-1] in PUNCT:
            trail.insert(0, raw[-1])
            raw = raw[:-1]
        out += lead + ([raw] if raw else []) + trail
    return out


def content_words(words: list[str]) -> list[str]:
    """The words of a query without its punctuation."""
    return [w for w in words if w not in PUNCT]
