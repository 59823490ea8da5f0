"""Words of a query, in one rule for the whole system: lower case, ``? . , ; !`` as their own tokens.

People type contractions and possessives the templates never have: "what's" / "where's" / "that's"
read as "what is" ..., "don't" as "do not", "i'd" as "i would" (:data:`CONTRACTIONS`, the general
``n't`` / ``'re`` / ``'m`` / ``'ll`` / ``'ve`` / ``'d`` endings); any other ``'s`` is a possessive and
becomes a token of its own ("the banana's colour" -> ``the banana 's colour``), so the noun is the word
the tagger knows. Quotes around a word ('can') and curly apostrophes are dropped / straightened.

The question engine's records' ``words`` follow it (:mod:`nsman.questions.text` renders punctuation as
tokens of its own), and the parser splits a user's text with it (:class:`nsman.models.parser.Parser`),
so a typed query and a generated one tokenise alike.
"""

from __future__ import annotations

PUNCT = frozenset("?.,;!")
QUOTES = "'\"`‘’“”"
# ``'s`` after these words is "is" ("what's" = "what is"); after any other word, a possessive
IS_AFTER = frozenset("what where that there it here who how which everything nothing something anything "
                     "this one".split())
CONTRACTIONS = {"can't": ["can", "not"], "won't": ["will", "not"], "let's": ["let", "us"], "shan't": ["shall", "not"]}
ENDINGS = (("n't", ["not"]), ("'re", ["are"]), ("'m", ["am"]), ("'ll", ["will"]), ("'ve", ["have"]), ("'d", ["would"]))


def _word(raw: str) -> list[str]:
    """One whitespace-separated word (lower case, no punctuation) as its token(s)."""
    raw = raw.replace("’", "'").replace("‘", "'").strip(QUOTES)
    if "'" not in raw:
        return [raw] if raw else []
    if raw in CONTRACTIONS:
        return list(CONTRACTIONS[raw])
    for end, rest in ENDINGS:
        if raw.endswith(end) and len(raw) > len(end):
            return [raw[: -len(end)], *rest]
    if raw.endswith("'s") and len(raw) > 2:
        base = raw[:-2]
        return [base, "is"] if base in IS_AFTER else [base, "'s"]
    return [raw]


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
        out += lead + _word(raw) + trail
    return out


def content_words(words: list[str]) -> list[str]:
    """The words of a query without its punctuation."""
    return [w for w in words if w not in PUNCT]
