"""Stages ``nsvqa_parser`` and ``nsvqa_reinforce``: NS-VQA's program generator, and NS-VQA answering.

``python train.py stage=nsvqa_parser data=mini``: the word-level seq2seq
(:class:`~nsman.models.components.baselines.nsvqa_seq2seq.WordSeq2Seq`) on the raw question words,
supervised (teacher forcing, NLL) on the same 300 training programs as NS-MAN's parser stage. Its
vocabularies, as NS-VQA's ``preprocess_questions.py`` builds them, are every word of the training
questions and every program token (primitive with its argument) of the training programs: a word met
only in gen_test (a held-out synonym) is ``<UNK>``. Metric: exact program accuracy ``val/acc``,
``gen_test/acc``.

``python train.py stage=nsvqa_reinforce data=mini``: REINFORCE on question-answer pairs: a sampled
program runs on the question's ground-truth training scene (NS-VQA trains its rewards on the GT train
scenes) through :meth:`nsman.models.nsman.NSMAN.score_program` with the SymbolicBackend; reward 1 for
the gold answer, advantage over a moving-average baseline ``b <- 0.9 b + 0.1 mean(r)`` (per-sample
rewards, not NS-VQA's one batch-mean reward). ``val/acc``: greedy programs on the GT val scenes.

Evaluation (``eval.py task=vqa model=nsvqa_reinforce|nsvqa_parser``, :class:`NSVQAPredictor`): the
parsed programs run on the scene graph the ``nsvqa_scene`` attribute classifiers predict from the
cached detections (row "NS-VQA"), and on the ground-truth scene graph ("NS-VQA w/ GT perception").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn
from torchmetrics import MeanMetric

from nsman.checkpoint import load_module, require_file
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.program import Program, ProgramParseError
from nsman.models.base import NSManModule
from nsman.models.components.baselines.nsvqa_seq2seq import END, PAD, SPECIALS, START, UNK, WordSeq2Seq
from nsman.models.fit_timer import FitTimer
from nsman.models.nsman import NSMAN
from nsman.models.parser import ParseResult
from nsman.models.reinforce_policy import CarriesParserConfig, KeepBestParser, policy_parser
from nsman.scene.dataset import load_questions, load_scenes


def _words(r) -> list[str]:
    return [w.lower() for w in (r["words"] if isinstance(r, dict) else r)]


class LitNSVQAParser(FitTimer, NSManModule):
    stage = "nsvqa_parser"

    def __init__(self, in_vocab: list[str] | None = None, out_vocab: list[str] | None = None, embed: int = 64,
                 hidden: int = 128, layers: int = 1, lr: float = 7e-4, max_len: int = 30, vocab_split: str = "train",
                 eval_splits=("val", "gen_test"), num_threads: int | None = 1):
        super().__init__()
        self.save_hyperparameters()
        if num_threads:
            torch.set_num_threads(num_threads)
        self.eval_splits = tuple(eval_splits)
        self.acc = nn.ModuleDict({s: MeanMetric() for s in self.eval_splits})
        self.net: WordSeq2Seq | None = None
        if in_vocab is not None and out_vocab is not None:
            self._build(list(in_vocab), list(out_vocab))

    def _build(self, in_vocab: list[str], out_vocab: list[str]) -> None:
        self.in_vocab, self.out_vocab = in_vocab, out_vocab
        self.in_index = {w: i for i, w in enumerate(in_vocab)}
        self.out_index = {t: i for i, t in enumerate(out_vocab)}
        h = self.hparams
        self.net = WordSeq2Seq(len(in_vocab), len(out_vocab), h.embed, h.hidden, h.layers)

    def setup(self, stage: str | None = None) -> None:
        if self.net is not None:
            return
        recs = load_questions(self.trainer.datamodule.dataset_dir, self.hparams.vocab_split)
        words = sorted({w for r in recs for w in _words(r)} - set(SPECIALS))
        tokens = sorted({t for r in recs for t in r["program_tokens"]} - set(SPECIALS))
        self._build(list(SPECIALS) + words, list(SPECIALS) + tokens)
        if self.run_config is not None:
            self.run_config = {**self.run_config, "module": {**self.run_config["module"], "in_vocab": self.in_vocab,
                                                             "out_vocab": self.out_vocab}}

    # ------------------------------------------------------------------ tensors
    def src(self, word_lists: list[list[str]]):
        rows = [[self.in_index.get(w, UNK) for w in ws] or [UNK] for ws in word_lists]
        lengths = torch.tensor([len(r) for r in rows])
        out = torch.full((len(rows), int(lengths.max())), PAD, dtype=torch.long)
        for b, r in enumerate(rows):
            out[b, : len(r)] = torch.tensor(r)
        return out.to(self.device), lengths

    def tgt(self, programs: list[list[str]]):
        rows = [[START] + [self.out_index.get(t, UNK) for t in p] + [END] for p in programs]
        t = torch.full((len(rows), max(len(r) for r in rows)), PAD, dtype=torch.long)
        for b, r in enumerate(rows):
            t[b, : len(r)] = torch.tensor(r)
        t = t.to(self.device)
        return t[:, :-1], t[:, 1:]

    def decode(self, ids: list[int]) -> list[str]:
        out = []
        for i in ids:
            if i == END:
                break
            if i not in (PAD, START):
                out.append(self.out_vocab[i])
        return out

    def loss(self, records: list[dict]) -> torch.Tensor:
        src, lengths = self.src([_words(r) for r in records])
        tgt_in, tgt_out = self.tgt([r["program_tokens"] for r in records])
        logits = self.net(src, lengths, tgt_in)
        return nn.functional.cross_entropy(logits.flatten(0, 1), tgt_out.flatten(), ignore_index=PAD)

    @torch.no_grad()
    def parse_tokens(self, word_lists: list[list[str]], batch_size: int = 512) -> list[list[str]]:
        was = self.training
        self.eval()
        out = []
        for i in range(0, len(word_lists), batch_size):
            src, lengths = self.src([[w.lower() for w in ws] for ws in word_lists[i:i + batch_size]])
            out.extend(self.decode(row) for row in self.net.greedy(src, lengths, self.hparams.max_len).tolist())
        self.train(was)
        return out

    # ------------------------------------------------------------------ lightning
    def training_step(self, batch: list[dict], _):
        loss = self.loss(batch)
        self.log("train/loss", loss, batch_size=len(batch), prog_bar=True)
        return loss

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        for r, toks in zip(batch, self.parse_tokens([r["words"] for r in batch])):
            self.acc[split].update(float(toks == list(r["program_tokens"])))
        self.log(f"{split}/acc", self.acc[split], batch_size=len(batch), add_dataloader_idx=False, prog_bar=True)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)

    @classmethod
    def vqa_predictor(cls, cfg) -> NSVQAPredictor:
        return NSVQAPredictor.from_config(cfg, cls.stage)


class NSVQAParser:
    """The NS-VQA program generator behind the parser interface :class:`~nsman.models.nsman.NSMAN` reads."""

    def __init__(self, module: LitNSVQAParser):
        self.module = module

    def parse_batch(self, texts, tags=None, n_best: int = 1) -> list[ParseResult]:
        from nsman.domain.words import split_words

        words = [split_words(t) if isinstance(t, str) else list(t) for t in texts]
        out = []
        for t, ws, toks in zip(texts, words, self.module.parse_tokens(words)):
            r = ParseResult(t if isinstance(t, str) else " ".join(t), ws, tokens=toks)
            r.program, r.error = program_or_error(toks)
            out.append(r)
        return out


def program_or_error(tokens: list[str]) -> tuple[Program | None, str | None]:
    if not tokens:
        return None, "cannot parse the query: the parser produced no program"
    if any(t in SPECIALS for t in tokens):
        return None, f"cannot parse the query: the program has a special token ({' '.join(tokens)})"
    try:
        return Program.from_tokens(tokens), None
    except (ProgramParseError, ValueError) as e:
        return None, f"cannot parse the query: invalid program ({e})"


class LitNSVQAReinforce(CarriesParserConfig, KeepBestParser, FitTimer, NSManModule):
    LOG_NAME = "NS-VQA REINFORCE"

    stage = "nsvqa_reinforce"

    def __init__(self, parser_ckpt: str | None = None, dataset_dir: str | None = None, parser_module: Any = None,
                 lr: float = 1e-4, baseline_decay: float = 0.9, samples_per_question: int = 1, max_len: int = 30,
                 keep_best: bool = True, train_split: str = "train", eval_split: str = "val",
                 num_threads: int | None = 1):
        super().__init__()
        self.save_hyperparameters(ignore=["parser_module"])
        if num_threads:
            torch.set_num_threads(num_threads)
        self.parser = policy_parser(parser_module, parser_ckpt, "python train.py stage=nsvqa_parser")
        self._parser_module = dict(self.parser.run_config["module"]) if self.parser.run_config else None
        self.baseline: float | None = None
        self.acc, self.reward = MeanMetric(), MeanMetric()
        self._scenes: dict[str, Any] = {}
        self._cache: dict[tuple[str, str], float] = {}
        self.nsvqa = NSMAN(NSVQAParser(self.parser), SymbolicBackend.default())

    def setup(self, stage: str | None = None) -> None:
        if self._scenes or self.trainer is None:
            return
        h = self.hparams
        for split in (h.train_split, h.eval_split):
            self._scenes.update(load_scenes(h.dataset_dir, split))

    def score(self, rec: dict, tokens: list[str]) -> float:
        key = (rec["id"], " ".join(tokens))
        if key not in self._cache:
            program, _ = program_or_error(tokens)
            self._cache[key] = float(self.nsvqa.score_program(program, self._scenes[rec["scene_id"]], rec["answer"]))
        return self._cache[key]

    def training_step(self, batch: list[dict], _):
        k = int(self.hparams.samples_per_question)
        recs = [r for r in batch for _ in range(k)]
        src, lengths = self.parser.src([_words(r) for r in recs])
        ids, logps = self.parser.net.sample(src, lengths, int(self.hparams.max_len))
        r = torch.tensor([self.score(rec, self.parser.decode(row)) for rec, row in zip(recs, ids.tolist())])
        if self.baseline is None:
            self.baseline = float(r.mean())
        loss = -((r - self.baseline) * logps.sum(1)).mean()
        d = float(self.hparams.baseline_decay)
        self.baseline = d * self.baseline + (1 - d) * float(r.mean())
        self.reward.update(r.mean())
        self.log("train/loss", loss, batch_size=len(recs))
        self.log("train/reward", self.reward, batch_size=len(recs), prog_bar=True)
        return loss

    def on_train_epoch_start(self) -> None:
        self.parser.train()

    @torch.no_grad()
    def accuracy(self, records: list[dict]) -> list[bool]:
        parsed = self.nsvqa.parse_batch([r["words"] for r in records])
        return [self.nsvqa.correct(self.nsvqa.run(p, self._scenes[r["scene_id"]], trace=False), r["answer"])
                for r, p in zip(records, parsed)]

    def on_fit_start(self) -> None:
        recs = [r for rs in self.trainer.datamodule.eval_records.values() for r in rs]
        ok = self.accuracy(recs)
        self.remember_start(sum(ok) / max(len(ok), 1))
        print(f"NS-VQA REINFORCE: {self.hparams.eval_split} accuracy (GT scenes) before {100 * self.acc_before:.1f}% "
              f"({len(ok)} questions)")

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        for ok in self.accuracy(batch):
            self.acc.update(float(ok))
        self.log("val/acc", self.acc, batch_size=len(batch), prog_bar=True, add_dataloader_idx=False)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parser.parameters(), lr=self.hparams.lr)

    @classmethod
    def vqa_predictor(cls, cfg) -> NSVQAPredictor:
        return NSVQAPredictor.from_config(cfg, cls.stage)


class NSVQAPredictor:
    """NS-VQA answering question records: parsed programs on the predicted (and on the GT) scene graphs."""

    answers_ref = True

    def __init__(self, parser: LitNSVQAParser, scene_module, dataset_dir: str, parser_ckpt: str, scene_ckpt: str,
                 title: str = "NS-VQA"):
        self.parser, self.scene_module, self.dataset_dir = parser, scene_module, dataset_dir
        self.parser_ckpt, self.scene_ckpt, self.title = parser_ckpt, scene_ckpt, title
        self.model = NSMAN(NSVQAParser(parser), SymbolicBackend.default())
        self.name, self.checkpoint = title, f"{parser_ckpt} + {scene_ckpt}"

    @classmethod
    def from_config(cls, cfg, stage: str) -> NSVQAPredictor:
        ckpt_dir = Path(cfg.paths.ckpt_dir)
        data = cfg.data.name
        pc = cfg.task.get("model_ckpt") or str(ckpt_dir / f"{stage}.ckpt")
        sc = cfg.task.get("scene_ckpt") or str(ckpt_dir / "nsvqa_scene.ckpt")
        module = load_module(require_file(pc, "task.model_ckpt", f"train it first: python train.py stage={stage} data={data}"))
        scene = load_module(require_file(sc, "task.scene_ckpt", f"train it first: python train.py stage=nsvqa_scene data={data}"))
        parser = module.parser if isinstance(module, LitNSVQAReinforce) else module
        title = "NS-VQA" if stage == "nsvqa_reinforce" else "NS-VQA (supervised parser only)"
        return cls(parser, scene, cfg.paths.dataset_dir, pc, sc, title)

    def predicted_scenes(self, split: str, scene_ids) -> dict[str, Any]:
        from nsman.data.features import feature_cache_path, load_feature_cache

        enc, seg = self.scene_module.feature_source()
        path = feature_cache_path(self.dataset_dir, enc, seg, split)
        require_file(path, None, f"extract it first: python scripts/extract_features.py encoder={enc} segmentation={seg}")
        cache = load_feature_cache(path)
        return {sid: self.scene_module.scene_graph(cache[sid]) for sid in scene_ids}

    def answers(self, records: list[dict], parsed, scenes) -> list[Any]:
        out = []
        for r, p in zip(records, parsed):
            res = self.model.run(p, scenes[r["scene_id"]], trace=False)
            out.append(res.answer if res.ok else None)
        return out

    def rows(self, records: list[dict], split: str):
        """(name, checkpoint, answers, answers REF): on predicted, then on ground-truth scene graphs."""
        sids = {r["scene_id"] for r in records}
        parsed = self.model.parse_batch([r["words"] for r in records])
        yield self.title, self.checkpoint, self.answers(records, parsed, self.predicted_scenes(split, sids)), True
        yield (f"{self.title} w/ GT perception", self.parser_ckpt,
               self.answers(records, parsed, load_scenes(self.dataset_dir, split, sids)), True)
