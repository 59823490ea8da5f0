"""Stage ``parser``: the seq2seq program generator + tag-conditioned argument binding, from GT programs.

``python train.py stage=parser datamodule.n_samples=300``: a small diverse split of training questions
(uniform over families / templates), ground-truth tags and programs. Loss: cross-entropy on the
primitive sequence plus, at each slot step, cross-entropy of the tag-restricted attention toward
the phrase the slot takes (``args[step]``), so the attention the binder reads points at arguments.
With ``answer_types`` (the default config) an :class:`~nsman.models.components.answer_type.AnswerTypeHead`
learns the type of each program's value from the same programs (cross-entropy, weight
``answer_weight``), and decoding may only end a program in a type it gives at least ``answer_floor``;
with ``answer_roots`` (the default config since 2026-12-25) its classes also tell the last primitive of a
``Bool`` / ``Action`` program (``greater`` from ``less``, ``exist``, ``grasp`` ...), so decoding may only end
in one of those it allows.
Metric: exact program accuracy (primitives and every bound argument span), ``val/acc`` and
``gen_test/acc``; ``*/acc_primitives`` counts the primitive sequence alone, ``*/acc_answer_type``
the head's most probable type.

The input vocabulary is built from the training sample at ``setup`` and written into the stored
run config (``module.in_vocab``), so the checkpoint rebuilds the module alone.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torchmetrics import MeanMetric

from nsman.models.base import NSManModule
from nsman.models.components.answer_type import AnswerTypeHead, answer_class, set_nll
from nsman.models.components.arg_binder import Binding, BindingError, bind, slot_tag
from nsman.models.components.exemplars import ExemplarPrior, extend_exemplars
from nsman.models.components.grammar import DecodeConstraint, gold_masks
from nsman.models.components.seq2seq import END, PAD, SPECIALS, START, UNK, Seq2Seq, Vocab, program_vocabulary
from nsman.models.components.tags import CONCEPT_TAGS, Abstracted, abstract

PRIOR_CANDIDATES = 4  # the nearest examples' programs scored into the beam (a checkpoint without the setting: this)
PRIOR_GATE = 0.99  # a beam whose best program is at least this probable is left as decoded (idem)


@dataclass(frozen=True)
class Example:
    query: Abstracted
    target: tuple[str, ...]  # program_abstract
    gold_positions: dict[int, int]  # program step -> abstract position of its argument


def example_of(record: dict) -> Example:
    q = abstract(record["words"], record["tags"])
    gold: dict[int, int] = {}
    for start, end, _kind, _value, step in record["args"]:
        p = q.position_of_span(start, end)
        if p is not None:
            gold[int(step)] = p
    return Example(q, tuple(record["program_abstract"]), gold)


def exemplars_of(records: list[dict], have: list | None = None) -> list[list[str]]:
    """``have`` (stored examples of the program prior) followed by those of the supervised ``records`` (their
    abstract query and program; :func:`~nsman.models.components.exemplars.extend_exemplars`), each once."""
    return extend_exemplars(have, ((example_of(r).query.tokens, r["program_abstract"]) for r in records))


@dataclass
class ParsedAbstract:
    """The parser's output for one abstract query: primitive tokens, bindings, or why binding failed."""

    tokens: list[str]
    bindings: list[Binding]
    attention: np.ndarray  # [len(tokens), len(query)]
    error: str | None = None
    score: float | None = None  # beam search: log p(tokens | query); + weight * log-prior when the beam was reordered

    def spans(self, query: Abstracted) -> dict[int, tuple[int, int]]:
        return {b.step: query.spans[b.position] for b in self.bindings}


class LitParser(NSManModule):
    def __init__(
        self,
        in_vocab: list[str] | None = None,
        hidden: int = 256,
        embed: int = 128,
        dropout: float = 0.1,
        lr: float = 2e-3,
        attn_weight: float = 1.0,
        word_dropout: float = 0.1,
        max_len: int = 40,
        constrained: bool = True,
        answer_types: bool = False,
        answer_weight: float = 1.0,
        answer_floor: float = 0.1,
        answer_roots: bool = False,
        eval_splits: tuple[str, ...] | list[str] = ("val", "gen_test"),
        num_threads: int | None = 1,
        exemplars: list | None = None,
        prior_weight: float = 2.0,
        prior_k: int = 20,
        prior_temperature: float = 0.05,
        prior_candidates: int = PRIOR_CANDIDATES,
        prior_gate: float = PRIOR_GATE,
    ):
        super().__init__()
        self.save_hyperparameters()
        if num_threads:
            torch.set_num_threads(num_threads)
        self.out_vocab = Vocab(program_vocabulary())
        self._token_of = {t.split("[", 1)[0]: t for t in self.out_vocab.tokens}  # step name -> output token
        self.eval_splits = tuple(eval_splits)
        self.acc = nn.ModuleDict({s: MeanMetric() for s in self.eval_splits})
        self.acc_prim = nn.ModuleDict({s: MeanMetric() for s in self.eval_splits})
        self.acc_type = nn.ModuleDict({s: MeanMetric() for s in self.eval_splits})
        self.in_vocab: Vocab | None = None
        self.net: Seq2Seq | None = None
        self.answer_head: AnswerTypeHead | None = None
        self._prior: ExemplarPrior | None = None
        if in_vocab is not None:
            self._build(list(in_vocab))

    # ------------------------------------------------------------------ building
    def _build(self, tokens: list[str]) -> None:
        self.in_vocab = Vocab(tokens)
        h = self.hparams
        self.net = Seq2Seq(len(self.in_vocab), len(self.out_vocab), h.hidden, h.embed, 2, h.dropout)
        if h.answer_types:
            self.answer_head = AnswerTypeHead(len(self.in_vocab), dropout=h.dropout, roots=bool(h.get("answer_roots", False)))

    def setup(self, stage: str | None = None) -> None:
        if self.net is not None:
            return
        records = self.trainer.datamodule.train_records
        words = sorted({t for r in records for t in example_of(r).query.tokens} - set(CONCEPT_TAGS))
        tokens = list(SPECIALS) + list(CONCEPT_TAGS) + words
        self._build(tokens)
        self.hparams.exemplars = []
        self.add_exemplars(records)
        if self.run_config is not None:  # the checkpoint must rebuild this vocabulary and its program prior
            self.run_config = {**self.run_config, "module": {**self.run_config["module"], "in_vocab": tokens,
                                                             "exemplars": list(self.hparams.exemplars)}}

    # ------------------------------------------------------------------ program prior
    def add_exemplars(self, records: list[dict]) -> int:
        """Append supervised records (their abstract query and program) to the examples of the program
        prior (:class:`~nsman.models.components.exemplars.ExemplarPrior`); ``hparams.exemplars`` follows.
        Returns how many were added (an example already there is not added twice)."""
        before = self.hparams.get("exemplars") or []
        have = exemplars_of(records, before)
        added = len(have) - len(before)
        self.hparams.exemplars = have
        self._prior = None
        return added

    @property
    def prior(self) -> ExemplarPrior | None:
        """The program prior the beam is reordered by, or None (``prior_weight`` 0, or no examples: a
        checkpoint written before the prior existed)."""
        h = self.hparams
        if not h.get("exemplars") or float(h.get("prior_weight") or 0.0) <= 0.0:
            return None
        if self._prior is None:
            self._prior = ExemplarPrior(h.exemplars, k=int(h.get("prior_k", 20)),
                                        temperature=float(h.get("prior_temperature", 0.05)))
        return self._prior

    def grow_vocabulary(self, words: list[str], init: str = "mean") -> list[str]:
        """Append the ``words`` the input vocabulary lacks (returned, in order): the input embedding
        tables (encoder, answer-type head) grow, the trained rows are kept and a new row starts at
        the mean of the trained ones plus a little noise (``init="mean"``) or as a copy of the ``<UNK>``
        row (``init="unk"``: the parser reads the new word exactly as before, as the unknown word it was,
        until training moves it). ``hparams.in_vocab`` follows."""
        assert self.in_vocab is not None, "the parser has no vocabulary yet"
        if init not in ("mean", "unk"):
            raise ValueError(f"grow_vocabulary: init={init!r}: choose mean or unk")
        old = list(self.in_vocab.tokens)
        known = set(old)
        new = [w for w in dict.fromkeys(words) if w not in known]
        if not new:
            return []
        tokens = old + new
        for name, mod in list(self.named_modules()):
            if isinstance(mod, nn.Embedding) and name.endswith(("embed_in", "answer_head.embed")):
                grown = nn.Embedding(len(tokens), mod.embedding_dim, padding_idx=mod.padding_idx).to(mod.weight.device)
                with torch.no_grad():
                    grown.weight[: len(old)] = mod.weight
                    if init == "unk":
                        grown.weight[len(old):] = mod.weight[UNK]
                    else:
                        grown.weight[len(old):] = mod.weight[: len(old)].mean(0) + 0.01 * torch.randn(
                            len(new), mod.embedding_dim, device=mod.weight.device)
                parent, _, attr = name.rpartition(".")
                setattr(self.get_submodule(parent) if parent else self, attr, grown)
        self.in_vocab = Vocab(tokens)
        self.hparams.in_vocab = tokens
        return new

    # ------------------------------------------------------------------ tensors
    def _src(self, queries: list[Abstracted], dropout: float = 0.0):
        """(ids [B, S], lengths [B]) of abstract queries; with ``dropout`` some plain words become ``<UNK>``."""
        assert self.in_vocab is not None
        ids = [self.in_vocab.encode(q.tokens) for q in queries]
        if dropout > 0:
            ids = [[UNK if q.spans[j] is None and random.random() < dropout else t for j, t in enumerate(row)]
                   for q, row in zip(queries, ids)]
        sizes = [max(len(r), 1) for r in ids]  # an empty query: one PAD position of length 1
        n = max(sizes)
        src = torch.tensor([r + [PAD] * (n - len(r)) for r in ids], dtype=torch.long)
        return src.to(self.device), torch.tensor(sizes)

    def _tgt(self, targets: list[tuple[str, ...]]):
        rows = [[START] + self.out_vocab.encode(t) + [END] for t in targets]
        n = max(len(r) for r in rows)
        t = torch.full((len(rows), n), PAD, dtype=torch.long)
        for b, r in enumerate(rows):
            t[b, : len(r)] = torch.tensor(r)
        t = t.to(self.device)
        return t[:, :-1], t[:, 1:]

    def supervised_loss(self, examples: list[Example], word_dropout: float = 0.0) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The parser stage's objective on programs: (weighted total, its terms by name)."""
        ce, attn, ans = self.loss(examples, word_dropout)
        total = ce + self.hparams.attn_weight * attn + self.hparams.answer_weight * ans
        return total, {"ce": ce, "attn_loss": attn, "answer_loss": ans}

    def loss(self, examples: list[Example], word_dropout: float = 0.0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(primitive cross-entropy, slot-attention cross-entropy, answer-type cross-entropy; 0 without
        the head) under teacher forcing."""
        assert self.net is not None
        src, lengths = self._src([e.query for e in examples], word_dropout)
        tgt_in, tgt_out = self._tgt([e.target for e in examples])
        logits, alpha = self.net(src, lengths, tgt_in)
        if self.hparams.constrained:
            queries = [e.query for e in examples]
            logits = logits.masked_fill(~gold_masks(self.out_vocab.tokens, queries, tgt_out), float("-inf"))
        ce = nn.functional.cross_entropy(logits.flatten(0, 1), tgt_out.flatten(), ignore_index=PAD)
        attn_terms = []
        for b, e in enumerate(examples):
            for step, pos in e.gold_positions.items():
                tag = slot_tag(e.target[step])
                cands = [p for p, a in enumerate(e.query.tokens) if a == tag]
                if pos not in cands:
                    continue
                a = alpha[b, step, cands]
                attn_terms.append(-torch.log(a[cands.index(pos)] / a.sum().clamp_min(1e-12) + 1e-9))
        attn = torch.stack(attn_terms).mean() if attn_terms else logits.new_zeros(())
        ans = logits.new_zeros(())
        if self.answer_head is not None:
            head = self.answer_head
            ans = set_nll(head(src, lengths), [frozenset({answer_class(e.target, head.roots)}) for e in examples], head.classes)
        return ce, attn, ans

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def answer_probs(self, queries: list[Abstracted]) -> torch.Tensor | None:
        """[B, len(classes)] the answer-type head's probabilities (None without the head)."""
        if self.answer_head is None or not queries:
            return None
        was = self.answer_head.training
        self.answer_head.eval()
        src, lengths = self._src(queries)
        probs = self.answer_head(src, lengths).softmax(-1).cpu()
        self.answer_head.train(was)
        return probs

    def answer_sets(self, queries: list[Abstracted]) -> list[frozenset | None]:
        """Per query, the answer classes its program may end in (value types; with ``answer_roots`` also
        terminal primitives): those the head gives ``answer_floor`` or more (None: any, without the head;
        the grammar also ignores a set no program of the query could end in)."""
        probs = self.answer_probs(queries)
        if probs is None:
            return [None] * len(queries)
        return list(self.answer_head.allowed(probs, float(self.hparams.answer_floor)))

    def constraint(self, queries: list[Abstracted], answers: list[frozenset | None] | None = None) -> DecodeConstraint | None:
        """The grammar that restricts decoding of these queries (None when ``constrained=False``);
        ``answers``: the answer classes each may end in (default: :meth:`answer_sets`)."""
        if not self.hparams.constrained:
            return None
        return DecodeConstraint(self.out_vocab.tokens, queries,
                                answers=self.answer_sets(queries) if answers is None else answers)

    @torch.no_grad()
    def parse_abstract(self, queries: list[Abstracted], batch_size: int = 512) -> list[ParsedAbstract]:
        """Greedy decoding and binding, one :class:`ParsedAbstract` per query."""
        assert self.net is not None, "the parser has no vocabulary yet (train it, or load a checkpoint)"
        out: list[ParsedAbstract] = []
        for i in range(0, len(queries), batch_size):
            chunk = queries[i:i + batch_size]
            src, lengths = self._src(chunk)
            ids, alpha = self.net.greedy(src, lengths, self.hparams.max_len, self.constraint(chunk))
            ids, alpha = ids.cpu().tolist(), alpha.cpu().numpy()
            out.extend(self._parsed(q, ids[b], alpha[b]) for b, q in enumerate(chunk))
        return out

    @torch.no_grad()
    def parse_abstract_nbest(self, queries: list[Abstracted], k: int, batch_size: int = 128) -> list[list[ParsedAbstract]]:
        """Beam search of width ``k``: per query its (at most k) distinct decodings, most probable first;
        with a program prior (:attr:`prior`) "most probable" is ``log p(program | query) + prior_weight *
        log-prior(program | query)`` (each ``ParsedAbstract.score``)."""
        assert self.net is not None, "the parser has no vocabulary yet (train it, or load a checkpoint)"
        out: list[list[ParsedAbstract]] = []
        for i in range(0, len(queries), batch_size):
            chunk = queries[i:i + batch_size]
            src, lengths = self._src(chunk)
            rep = [q for q in chunk for _ in range(k)]
            answers = self.answer_sets(chunk)
            c = self.constraint(rep, [a for a in answers for _ in range(k)])
            ids, scores, alpha = self.net.beam(src, lengths, k, self.hparams.max_len, c)
            ids, scores, alpha = ids.cpu().tolist(), scores.cpu().tolist(), alpha.cpu().numpy()
            beams: list[list[ParsedAbstract]] = []
            for b, q in enumerate(chunk):
                cands = [self._parsed(q, ids[b][j], alpha[b, j], scores[b][j]) for j in range(k)
                         if not math.isinf(scores[b][j])]
                seen, uniq = set(), []
                for p in cands:
                    if tuple(p.tokens) not in seen:
                        seen.add(tuple(p.tokens))
                        uniq.append(p)
                beams.append(uniq)
            out.extend(self._reorder(chunk, beams, k, answers))
        return out

    def _parsed(self, q: Abstracted, ids: list[int], alpha: np.ndarray, score: float | None = None) -> ParsedAbstract:
        toks = self.out_vocab.decode(ids)
        att = alpha[: len(toks), : len(q.tokens)]
        try:
            return ParsedAbstract(toks, bind(toks, q.tokens, att), att, score=score)
        except BindingError as e:
            return ParsedAbstract(toks, [], att, str(e), score=score)

    def _reorder(self, queries: list[Abstracted], beams: list[list[ParsedAbstract]], k: int | None = None,
                 answers: list[frozenset | None] | None = None) -> list[list[ParsedAbstract]]:
        """Each beam sorted by its log-probability plus ``prior_weight`` x the program prior (stable). With
        ``k`` and ``prior_candidates`` m > 0, the programs of the query's nearest training examples (at most
        m, :meth:`ExemplarPrior.programs`) join the beam first, scored by the seq2seq itself
        (:meth:`_retrieved`; ``answers``: the queries' :meth:`answer_sets`, computed when not given), and the best
        ``k`` are kept. A beam whose most probable program has a probability
        above ``prior_gate`` (the decoder is sure; 1: never) is left as decoded, without embedding its query."""
        prior = self.prior
        if prior is None:
            return beams
        h = self.hparams
        m = int(h.get("prior_candidates", PRIOR_CANDIDATES) or 0) if k else 0  # older checkpoints: the defaults
        sure = math.log(float(h.get("prior_gate", PRIOR_GATE)))
        live = [i for i, b in enumerate(beams) if b and b[0].score <= sure
                and (m > 0 or (len(b) > 1 and prior.distinguishes([p.tokens for p in b])))]
        if not live:
            return beams
        near = prior.neighbours([queries[i].tokens for i in live])
        if m > 0:
            self._retrieved(queries, beams, dict(zip(live, (prior.programs(nb, m) for nb in near))), answers)
        w = float(h.prior_weight)
        for i, nb in zip(live, near):
            for p, lp in zip(beams[i], prior.score(nb, [p.tokens for p in beams[i]])):
                p.score = p.score + w * lp
            beams[i] = sorted(beams[i], key=lambda p: -p.score)[:k]
        return beams

    def _retrieved(self, queries: list[Abstracted], beams: list[list[ParsedAbstract]],
                   programs: dict[int, list[list[str]]], answers: list[frozenset | None] | None = None) -> None:
        """Append to ``beams[i]`` each step sequence of ``programs[i]`` it lacks, as the seq2seq scores it
        under teacher forcing with the decoding grammar (log-probability and attention, as the beam would
        give it; bound by the same binder): a program the grammar or the answer-type head rules out for
        the query is not added."""
        rows: list[tuple[int, list[str]]] = []
        for i, progs in programs.items():
            have = {tuple(p.tokens) for p in beams[i]}
            for steps in progs:
                toks = [self._token_of.get(n) for n in steps]
                if None in toks or tuple(toks) in have:
                    continue
                have.add(tuple(toks))  # type: ignore[arg-type]
                rows.append((i, toks))  # type: ignore[arg-type]
        if not rows:
            return
        qs = [queries[i] for i, _ in rows]
        seqs = [self.out_vocab.encode(t) + [END] for _, t in rows]
        n = max(map(len, seqs))
        ids = torch.tensor([r + [PAD] * (n - len(r)) for r in seqs], dtype=torch.long)
        c = self.constraint(qs, None if answers is None else [answers[i] for i, _ in rows])
        allowed = None if c is None else c.masks_along(ids)
        src, lengths = self._src(qs)
        total, alpha = self.net.score(src, lengths, ids.to(self.device), None if allowed is None else allowed.to(self.device))
        alpha = alpha.cpu().numpy()
        for b, (i, _) in enumerate(rows):
            if not torch.isinf(total[b]):
                beams[i].append(self._parsed(queries[i], seqs[b], alpha[b], float(total[b])))

    # ------------------------------------------------------------------ lightning
    def training_step(self, batch: list[dict], _):
        loss, parts = self.supervised_loss([example_of(r) for r in batch], self.hparams.word_dropout)
        self.log("train/loss", loss, batch_size=len(batch), prog_bar=True)
        self.log("train/attn_loss", parts["attn_loss"], batch_size=len(batch))
        if self.answer_head is not None:
            self.log("train/answer_loss", parts["answer_loss"], batch_size=len(batch))
        return loss

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        examples = [example_of(r) for r in batch]
        parsed = self.parse_abstract([e.query for e in examples])
        probs = self.answer_probs([e.query for e in examples])
        if probs is not None:
            for e, row in zip(examples, probs.argmax(-1).tolist()):
                head = self.answer_head
                self.acc_type[split].update(float(head.classes[row] == answer_class(e.target, head.roots)))
            self.log(f"{split}/acc_answer_type", self.acc_type[split], batch_size=len(batch), add_dataloader_idx=False)
        for e, p in zip(examples, parsed):
            prim_ok = tuple(p.tokens) == e.target
            bound = {b.step: b.position for b in p.bindings}
            exact = prim_ok and p.error is None and bound == e.gold_positions
            self.acc_prim[split].update(float(prim_ok))
            self.acc[split].update(float(exact))
        self.log(f"{split}/acc", self.acc[split], batch_size=len(batch), add_dataloader_idx=False, prog_bar=True)
        self.log(f"{split}/acc_primitives", self.acc_prim[split], batch_size=len(batch), add_dataloader_idx=False)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)
