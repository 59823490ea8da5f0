"""The language parser at inference: text -> words -> tags -> abstract query -> primitives -> Program.

    parser = Parser.from_checkpoints("checkpoints/mini/tagger.ckpt", "checkpoints/mini/parser.ckpt")
    r = parser.parse("Pick up the cyan mug left of the bowl.")
    r.program   # scene filter_category[bowl] unique relate[left of] filter_color[cyan] ... grasp
    r.error     # None, or a message for the user ("empty query: ...")

A typed word that is no word at all (not one the parser met, not in GloVe's vocabulary) is read as the
nearest known word (:mod:`nsman.models.components.spelling`; ``ParseResult.corrections`` lists them).
Program arguments are the bound words themselves (a held-out synonym stays what the user wrote; a
plural category phrase is put back in its singular lexicon form, see :func:`singular`);
the backend grounds them: the SymbolicBackend through the vocabulary, the NeuralBackend through
their concept embeddings (:meth:`ParseResult.arg_embeddings`, the same ``embed_phrases`` the
concept memory uses). Nothing raises on user input: a query that cannot be parsed gives a
:class:`ParseResult` whose ``error`` says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import torch

from nsman.checkpoint import load_module
from nsman.domain.vocabulary import vocabulary
from nsman.domain.words import content_words, split_words
from nsman.dsl.program import Program, ProgramParseError, program_of
from nsman.models.components.arg_binder import bind, slot_tag
from nsman.models.components.references import resolve_references
from nsman.models.components.tags import Abstracted, TagError, abstract
from nsman.models.components.text_models import embed_phrases
from nsman.questions.text import pluralise

# the program prior's decoding settings (Parser.set_prior, task.prior_*): the valid values, and how to say them
PRIOR_SETTINGS = {
    "prior_weight": (lambda x: x >= 0, ">= 0 (0: off)"),
    "prior_candidates": (lambda x: x >= 0, ">= 0 (0: off)"),
    "prior_gate": (lambda x: 0 < x <= 1, "in (0, 1] (1: always consulted)"),
}


@dataclass
class ParseResult:
    text: str
    words: list[str]
    tags: list[str] = field(default_factory=list)
    query: Abstracted | None = None
    tokens: list[str] = field(default_factory=list)  # primitives with tag slots
    program: Program | None = None
    arg_spans: dict[int, tuple[int, int]] = field(default_factory=dict)  # step -> word span
    error: str | None = None
    # with n_best > 1: the other programs of the beam that bind and build, most probable first
    alternatives: list[Program] = field(default_factory=list)
    # typed words read as another (word index -> (typed, read as)); see nsman.models.components.spelling
    corrections: dict[int, tuple[str, str]] = field(default_factory=dict)
    # references read on the tagged words (what was written, how it is read): "it" -> "the mug" in "left of the
    # mug than right of it", "closer to me than" -> "closer than"; see nsman.models.components.references
    rewrites: list[tuple[str, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.error is None and self.program is not None

    def arg_embeddings(self, text_model: str = "minilm") -> dict[int, torch.Tensor]:
        """Concept embedding of every bound argument, by program step."""
        if self.program is None or not self.arg_spans:
            return {}
        steps = sorted(self.arg_spans)
        emb = embed_phrases([self.program.steps[i].arg for i in steps], text_model=text_model)  # type: ignore[misc]
        return dict(zip(steps, emb))


@cache
def _singular_of() -> dict[str, str]:
    """Plural -> singular for every category / open-name phrase of the vocabulary lexicon.

    The question engine writes plurals (``books``, ``soda drinks``) with
    :func:`nsman.questions.text.pluralise`; the vocabulary lists singular words. This inverts the
    engine's own rule on the lexicon (training and held-out word forms alike: it is morphology, it
    says nothing about what a word means), so ``filter_category[books]`` becomes ``[book]``.
    """
    out: dict[str, str] = {}
    for cw in vocabulary().words():
        if cw.kind in ("category", "open"):
            pl = pluralise(cw.word)
            if pl != cw.word:
                out.setdefault(pl, cw.word)
    return out


def singular(phrase: str, tag: str | None) -> str:
    """The singular lexicon form of a CAT phrase, else the phrase as written."""
    if tag != "CAT":
        return phrase
    if vocabulary().resolve(("category", "open"), phrase) is not None:
        return phrase
    return _singular_of().get(phrase, phrase)


def query_error(words: list[str], known: frozenset[str] | set[str]) -> str | None:
    """Why a query cannot be parsed before any model runs, or None: it has no words (punctuation
    aside), or not one of its words is ``known`` (the one known-words rule: :meth:`Parser.known_words`)."""
    content = content_words(words)
    if not content:
        return "empty query: say what to find or do, e.g. 'pick up the red mug'"
    if not any(w in known for w in content):
        shown = ", ".join(repr(w) for w in content[:6]) + (" ..." if len(content) > 6 else "")
        return f"I don't know any of these words: {shown}. Name an object by its category, colour or material."
    return None


class Parser:
    """Tagger + seq2seq + binder. ``tagger`` may be None when gold tags are always given."""

    def __init__(self, tagger, parser, singularise: bool = True, spelling: bool = True):
        self.tagger = tagger
        self.parser = parser
        self.singularise = singularise
        self.spelling = spelling  # typed text: correct non-words to the nearest known word
        self._known: frozenset[str] | None = None
        self._speller = None

    @classmethod
    def from_checkpoints(cls, tagger_ckpt: str | Path | None, parser_ckpt: str | Path, tag_cache: bool = False) -> Parser:
        """``tag_cache``: keep the tagger's predictions on disk beside its checkpoint
        (:class:`nsman.models.tag_cache.TagCache`; for evaluation over dataset questions)."""
        tagger = load_module(tagger_ckpt) if tagger_ckpt else None
        if tagger is not None and tag_cache:
            tagger.use_tag_cache(tagger_ckpt)
        return cls(tagger, load_module(parser_ckpt))

    def set_prior(self, weight: float | None = None, candidates: int | None = None, gate: float | None = None) -> None:
        """Decode the beam with this weight of the program prior (0: off), this many retrieved candidates (the
        programs of the query's nearest training examples, scored by the seq2seq; 0: none) and this gate (a beam
        whose best program is at least this probable is left as decoded; 1: none is), instead of the
        checkpoint's ``prior_weight`` / ``prior_candidates`` / ``prior_gate`` (None: keep it; docs/parser.md
        "Program prior")."""
        settings = {"prior_weight": weight, "prior_candidates": candidates, "prior_gate": gate}
        for key, v in settings.items():
            ok, want = PRIOR_SETTINGS[key]
            if v is not None and not ok(float(v)):
                raise ValueError(f"{key} must be {want}, got {v}")
        lit = getattr(self.parser, "parser", self.parser)  # a REINFORCE / parser_manip checkpoint wraps its LitParser
        if not hasattr(lit, "prior"):
            raise ValueError(f"{' / '.join(settings)}: {type(lit).__name__} has no program prior")
        if weight is not None:
            lit.hparams.prior_weight = float(weight)
        if candidates is not None:
            lit.hparams.prior_candidates = int(candidates)
        if gate is not None:
            lit.hparams.prior_gate = float(gate)

    def known_words(self) -> frozenset[str]:
        """Words the parser has met: its input vocabulary and the training concept words."""
        if self._known is None:
            lexicon = {w for cw in vocabulary().words(heldout=False) for w in cw.word.split()}
            self._known = frozenset(set(self.parser.in_vocab.tokens) | lexicon)
        return self._known

    def parse(self, text: str, tags: list[str] | None = None) -> ParseResult:
        return self.parse_batch([text], None if tags is None else [tags])[0]

    def parse_batch(self, texts: list[str] | list[list[str]], tags: list[list[str]] | None = None,
                    n_best: int = 1) -> list[ParseResult]:
        """Parse many queries (text, or pre-split word lists) with one tagger and one decoder pass.

        ``n_best`` > 1 decodes by beam search of that width: ``program`` is the most probable decoding
        that binds and builds, ``alternatives`` the others (for execution-guided selection, see
        :meth:`nsman.models.nsman.NSMAN.execute_first`)."""
        results = [
            ParseResult(t if isinstance(t, str) else " ".join(t), split_words(t) if isinstance(t, str) else list(t))
            for t in texts
        ]
        known = self.known_words()
        if self.spelling and any(isinstance(t, str) for t in texts):
            if self._speller is None:
                from nsman.models.components.spelling import SpellingCorrector

                self._speller = SpellingCorrector(known)
            for r, t in zip(results, texts):
                if isinstance(t, str):  # typed text; pre-split word lists (dataset records) are taken as they are
                    r.words, r.corrections = self._speller.correct(r.words)
        for r in results:
            r.error = query_error(r.words, known)
        live = [r for r in results if r.error is None]
        if not live:
            return results
        if tags is not None:
            given = [t for r, t in zip(results, tags) if r.error is None]
        elif self.tagger is None:
            raise ValueError("this Parser has no tagger: pass gold tags")
        else:
            given = self.tagger.predict_tags([r.words for r in live])
        todo: list[ParseResult] = []
        for r, t in zip(live, given):
            try:
                r.words, r.tags, r.rewrites = resolve_references(r.words, list(t))
                r.query = abstract(r.words, r.tags)
            except TagError as e:
                r.error = f"bad tags: {e}"
                continue
            todo.append(r)
        if todo:
            queries = [r.query for r in todo]
            nbest = (self.parser.parse_abstract_nbest(queries, n_best) if n_best > 1
                     else [[p] for p in self.parser.parse_abstract(queries)])
            for r, cands in zip(todo, nbest):
                built = [(p, *self._build(r, p)) for p in cands]
                good = [(p, program) for p, program, _ in built if program is not None]
                if good:  # the most probable decoding that builds; the others stay as alternatives
                    (p, r.program), r.alternatives = good[0], [program for _, program in good[1:]]
                    r.tokens, r.arg_spans = p.tokens, p.spans(r.query)
                elif built:
                    r.tokens, r.error = built[0][0].tokens, built[0][2]
                else:
                    r.error = "cannot parse the query: the parser produced no program"
        return results

    def program_of(self, words: list[str], query: Abstracted, tokens: list[str], attention) -> Program:
        """The Program of one decoded (e.g. sampled) primitive sequence of an abstracted query: its slots
        bound by the decoder's ``attention`` over the query (:func:`~nsman.models.components.arg_binder.bind`).
        Raises ValueError (BindingError, ProgramParseError) when it is no program."""
        bindings = bind(tokens, query.tokens, attention)
        return build_program(tokens, words, {b.step: query.spans[b.position] for b in bindings}, self.singularise)

    def _build(self, r: ParseResult, p) -> tuple[Program | None, str | None]:
        """(program, None) of one decoding, or (None, why it is no program)."""
        if p.error is not None:
            return None, f"cannot parse the query: {p.error}"
        if not p.tokens:
            return None, "cannot parse the query: the parser produced no program"
        try:
            return build_program(p.tokens, r.words, p.spans(r.query), self.singularise), None
        except ProgramParseError as e:
            return None, f"cannot parse the query: the parser produced an invalid program ({e})"


def build_program(tokens: list[str], words: list[str], arg_spans: dict[int, tuple[int, int]],
                  singularise: bool = True) -> Program:
    """The Program of decoded primitive ``tokens`` whose slot steps take their bound word spans.

    Raises :class:`ProgramParseError` for an invalid sequence (e.g. a slot left unbound).
    """
    args = {s: " ".join(words[a:b]) for s, (a, b) in arg_spans.items()}
    if singularise:
        args = {s: singular(w, slot_tag(tokens[s])) for s, w in args.items()}
    return _program(tokens, args)


def _program(tokens: list[str], args: dict[int, str]) -> Program:
    return program_of([(tok.split("[", 1)[0], args.get(i)) for i, tok in enumerate(tokens)])
