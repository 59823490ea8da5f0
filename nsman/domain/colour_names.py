"""Colour words outside the vocabulary, resolved through a colour-name lexicon (issue 16).

Language models place colour words by the contexts they occur in, not by what they look like: in
MiniLM and GloVe alike "cyan" is nearer "green" / "purple" than "blue" and "gray" nearer "white" than
"silver", so neither the grounders' concept tower nor nearest-neighbour search in a text space maps an
unseen colour word to the colour concept a person means (measured on mini gen_test: the filter F1 of
cyan, magenta and gray was 0.00 each). A colour name does come with its look, though: the XKCD colour
survey (949 names with the sRGB value people gave them, shipped by matplotlib as ``XKCD_COLORS``; the
148 CSS4 names as the fallback) says what "cyan", "navy", "crimson" or "light grey" look like, and the
unseen word then names the trained colour concept whose own words' lexicon colours are nearest in sRGB
(a phrase ending in a concept's own word, "light blue", names that concept).

Spelling: the XKCD names spell grey with an e throughout ("grey", "light grey", "bluegrey"), so
"gray" is looked up as "grey" (the CSS4 list has both).

The rule is a heuristic: colour categories are not convex in any colour space and the nearest basic
colour depends on the space; CIELAB (perceptual distance) was measured too and sends cyan to silver and
magenta to pink with these concepts, so sRGB is used. :func:`colour_concept` returns None for a word the
lexicon does not know; callers then ground the word as before (its text embedding).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from functools import lru_cache

from nsman.domain.vocabulary import normalise


@lru_cache(maxsize=1)
def _lexicons() -> tuple[dict[str, tuple[float, float, float]], ...]:
    """(XKCD, CSS4): name -> sRGB; XKCD first (a survey of how people name colours; CSS4 is a web standard)."""
    from matplotlib import colors as mcolors

    xkcd = {k[len("xkcd:"):].lower(): mcolors.to_rgb(v) for k, v in mcolors.XKCD_COLORS.items()}
    css = {k.lower(): mcolors.to_rgb(v) for k, v in mcolors.CSS4_COLORS.items()}
    return xkcd, css


def colour_rgb(word: str) -> tuple[float, float, float] | None:
    """The sRGB colour (components in [0, 1]) the lexicon gives a colour name, or None."""
    w = normalise(word)
    keys = list(dict.fromkeys((w, w.replace("gray", "grey"), w.replace(" ", ""))))
    for lex in _lexicons():
        for key in keys:
            if key in lex:
                return lex[key]
    return None


def colour_concept(word: str, concepts: Mapping[str, Iterable[str]]) -> str | None:
    """The concept value (key of ``concepts``: value -> its words) that a colour name means, or None
    when the lexicon does not know ``word`` (or no concept's words): a phrase whose last word is a
    concept's word names that concept ("light blue", "dark red"); otherwise the concept whose words'
    lexicon colours lie nearest ``word``'s in sRGB."""
    concepts = {v: [normalise(w) for w in ws] for v, ws in concepts.items()}
    q = colour_rgb(word)
    if q is None:
        return None
    head = normalise(word).split()[-1]
    for value, words in concepts.items():
        if head in words or head.replace("gray", "grey") in words:
            return value
    best, best_d = None, math.inf
    for value, words in concepts.items():
        cols = [c for c in (colour_rgb(w) for w in words) if c is not None]
        if not cols:
            continue
        d = min(math.dist(q, c) for c in cols)
        if d < best_d:
            best, best_d = value, d
    return best


__all__ = ["colour_concept", "colour_rgb"]
