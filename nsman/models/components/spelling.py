"""Typo correction of a typed query against the words the parser knows (issue 16).

A word is corrected only when it is certainly not a word: it is not one the parser has met
(:meth:`nsman.models.parser.Parser.known_words`) and not in GloVe's 400,000-word vocabulary (English text
of 6B tokens, which has every held-out concept word: "cyan", "porcelain", "consumable"), and it has at
least 4 letters. Its correction is the known word at the smallest Damerau-Levenshtein distance (one
insertion, deletion, substitution or transposition of neighbours; two for words of 7 letters or more),
ties broken by GloVe frequency; none within reach: the word stays as typed. So "rihgt" -> "right",
"colur" -> "color", "keybaord" -> "keyboard", "scisors" -> "scissors", while "cyan" is never turned into
"can" (it is a word) and a name the parser never saw stays as written.
"""

from __future__ import annotations

from collections.abc import Iterable


def damerau_levenshtein(a: str, b: str, limit: int = 2) -> int:
    """Optimal-string-alignment distance between ``a`` and ``b``, or ``limit + 1`` once above ``limit``."""
    if abs(len(a) - len(b)) > limit:
        return limit + 1
    prev2: list[int] | None = None
    prev = list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        cur = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if prev2 is not None and i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        if min(cur) > limit:
            return limit + 1
        prev2, prev = prev, cur
    return prev[-1]


class SpellingCorrector:
    """``correct(words) -> (words, {index: (typed, corrected)})`` against ``known`` words."""

    def __init__(self, known: Iterable[str], dictionary=None, min_len: int = 4):
        self.known = frozenset(known)  # left as typed
        self.candidates = sorted(w for w in self.known if w.isalpha() or "-" in w)  # what a typo may become
        self._dictionary = dictionary
        self.min_len = min_len

    @property
    def dictionary(self):
        """The set of real words (GloVe's vocabulary, loaded on first use)."""
        if self._dictionary is None:
            from nsman.models.components.text_models import load_glove

            self._dictionary = load_glove().index
        return self._dictionary

    def _rank(self, w: str) -> int:
        """GloVe's frequency rank of ``w`` (its row), after every word it has when it has none."""
        return self.dictionary.get(w, len(self.dictionary))

    def suggest(self, word: str) -> str | None:
        """The known word a typo stands for, or None (a word, too short, or nothing close)."""
        if len(word) < self.min_len or not word.isalpha() or word in self.dictionary:
            return None
        limit = 2 if len(word) >= 7 else 1
        best, best_d = [], limit + 1
        for k in self.candidates:
            d = damerau_levenshtein(word, k, limit)
            if d < best_d:
                best, best_d = [k], d
            elif d == best_d and d <= limit:
                best.append(k)
        if not best:
            return None
        return min(best, key=lambda k: (self._rank(k), k))

    def correct(self, words: list[str]) -> tuple[list[str], dict[int, tuple[str, str]]]:
        out, fixes = list(words), {}
        for i, w in enumerate(words):
            if w in self.known:
                continue
            s = self.suggest(w)
            if s is not None:
                out[i] = s
                fixes[i] = (w, s)
        return out, fixes
