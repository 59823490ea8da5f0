"""Stage ``reinforce``: the parser fine-tuned end to end with REINFORCE on question-answer pairs only.

``python train.py stage=reinforce``: starts from the ``parser`` stage's checkpoint (``reinforce.parser_ckpt``);
the concept tagger (``reinforce.tagger_ckpt``) tags every question once at setup, the concept grounders
(``reinforce.grounders_ckpt``) are frozen. For each question the seq2seq decoder *samples* a primitive
sequence, the tag-conditioned binder binds its slots, the program runs on the NeuralBackend over the
question's cached detections, and the reward is 1 when the executed answer matches the gold answer,
else 0 (no gold program is read). Loss, with a moving-average baseline ``b <- 0.9 b + 0.1 mean(r)``::

    L = - mean_q (r_q - b) * sum_tau log pi(y_tau | y_<tau, q)

With ``answer_weight`` > 0 and a parser with an answer-type head, every step also trains the head
toward the value types of the question's rewarded samples, or, when none was rewarded, every type
its gold answer can have (an integer: Int or Obj; a head with roots counts a yes / no as every Bool
root, which a reward cannot tell apart; see :mod:`nsman.models.components.answer_type`):
the head that restricts what decoded programs may end in then learns the phrasings of every training
question, not only those of the parser's programs. Samples are drawn from the grammar alone
(``restrict_samples=false``): restricted by the head, the policy never tries a type the head has
not learned for a phrasing (the parser stage's head calls "Count the mugs." an Action: no such
phrasing among its 300 programs), so neither the policy nor the head could learn it.

With ``supervised_weight`` > 0 (the default config: 1.0) every step also adds that weight times the
parser stage's own teacher-forced loss on a batch of the programs the parser stage was trained on
(the same ``n_samples`` / ``seed`` / ``sample_by`` sample of the same training split, read from the
parser checkpoint's run config: no labels beyond the curriculum's). It anchors the policy where the
reward cannot tell programs apart: a yes/no answer is right by chance half the time, so a program
that compares colours for "the same material?" earns reward too.

With ``grow_vocabulary`` (default) the parser's input vocabulary, the plain words of its 300 supervised
questions, grows at setup by every plain word of the training questions (as the tagger abstracts them),
each new row a copy of the trained ``<UNK>`` row: decoding starts exactly where the parser stage left it,
and REINFORCE's updates give each word its own embedding ("Count the mugs." is no longer ``<UNK> the CAT .``
for good).

Metric: ``val/acc`` (greedy decoding, answer accuracy with the full neural pipeline);
``val/acc_before`` is the same before the first update.

The checkpoint carries the parser's own module config (``module.parser_module``) and its weights, so
``load_module`` rebuilds it with no other file, and it is a drop-in parser checkpoint:
``Parser.from_checkpoints(tagger_ckpt, "checkpoints/mini/reinforce.ckpt")`` (it exposes ``in_vocab`` and
``parse_abstract``).
"""

from __future__ import annotations

from typing import Any

import torch
from torchmetrics import MeanMetric

from nsman.checkpoint import load_module, require_file
from nsman.data.features import feature_cache_path, load_feature_cache
from nsman.data.questions import sample_uniform
from nsman.dsl.primitives import Type
from nsman.models.base import NSManModule
from nsman.models.components.answer_type import answer_class, answer_type, classes_of_types, set_nll, types_of_answer
from nsman.models.components.tags import Abstracted, TagError, abstract
from nsman.models.lit_grounders import LitGrounders
from nsman.models.lit_parser import example_of
from nsman.models.neural_backend import NeuralBackend
from nsman.models.nsman import NSMAN
from nsman.models.parser import Parser
from nsman.models.reinforce_policy import DropInParser, KeepBestParser, policy_parser
from nsman.models.tag_cache import frozen_tagger
from nsman.scene.dataset import load_questions


class LitReinforce(DropInParser, KeepBestParser, NSManModule):
    def __init__(
        self,
        parser_ckpt: str | None = None,
        tagger_ckpt: str | None = None,
        grounders_ckpt: str | None = None,
        dataset_dir: str | None = None,
        parser_module: Any = None,  # the parser's module config (written into the checkpoint), or a LitParser
        lr: float = 1e-4,
        baseline_decay: float = 0.9,
        samples_per_question: int = 1,
        max_len: int = 40,
        use_gold_tags: bool = False,
        tag_cache: bool = True,
        use_floor: bool = True,
        keep_best: bool = True,
        supervised_weight: float = 0.0,
        supervised_batch: int = 16,
        answer_weight: float = 0.0,
        restrict_samples: bool = False,
        grow_vocabulary: bool = True,
        train_split: str = "train",
        eval_split: str = "val",
        num_threads: int | None = 1,
    ):
        super().__init__()
        self.save_hyperparameters(ignore=["parser_module"])
        if num_threads:
            torch.set_num_threads(num_threads)
        self.parser = policy_parser(parser_module, parser_ckpt, "python train.py stage=parser")
        self._parser_module = dict(self.parser.run_config["module"]) if self.parser.run_config else None
        self.baseline: float | None = None  # moving average of the reward (set from the first batch)
        self.acc = MeanMetric()
        self.reward = MeanMetric()
        self._queries: dict[str, Abstracted | None] = {}
        self._tags: dict[str, list[str]] = {}  # question id -> the tagger's (or gold) tags, tagged once
        self._frozen: dict[str, Any] = {}  # tagger, grounders, the NSMAN model (not parameters)

    # ------------------------------------------------------------------ frozen parts, prepared once
    def setup(self, stage: str | None = None) -> None:
        if self._frozen or self.trainer is None or stage not in ("fit", "validate", None):
            return
        h = self.hparams
        grounders = load_module(require_file(h.grounders_ckpt, "model.grounders_ckpt",
                                             "train it first: python train.py stage=grounders"),
                                expect=LitGrounders, make="model.grounders_ckpt names the grounders stage's checkpoint")
        for p in grounders.parameters():
            p.requires_grad_(False)
        enc, seg = grounders.feature_source()
        feats = {}
        for split in (h.train_split, h.eval_split):
            path = feature_cache_path(h.dataset_dir, enc, seg, split)
            require_file(path, None, f"extract it first: python scripts/extract_features.py encoder={enc} segmentation={seg}")
            feats.update(load_feature_cache(path).scenes)
        # the one inference object over the parser being trained (greedy decoding) and the frozen grounders
        backend = NeuralBackend(grounders.model, feats, use_floor=bool(h.use_floor))
        self._frozen = {"grounders": grounders, "model": NSMAN(Parser(None, self.parser), backend, feats)}
        dm = self.trainer.datamodule
        records = list(dm.train_records) + [r for rs in dm.eval_records.values() for r in rs]
        self._tag(records)
        if h.get("grow_vocabulary", False):  # the training questions' plain words get rows of their own, from <UNK>
            words = sorted({t for r in dm.train_records if (q := self._queries.get(r["id"])) is not None
                            for t, span in zip(q.tokens, q.spans) if span is None})
            self.new_words = self.grow_parser_vocabulary(words, init="unk")
        if h.supervised_weight > 0:
            self._frozen["supervised"] = self.supervised_examples()

    def supervised_examples(self) -> list:
        """The parser stage's training programs as :class:`~nsman.models.lit_parser.Example` s: the same
        sample (``n_samples``, ``seed``, ``sample_by``, train split of its run config) of this dataset."""
        dm = (self.parser.run_config or {}).get("datamodule") or {}
        if "n_samples" not in dm:
            raise ValueError(f"{self.hparams.parser_ckpt}: the parser checkpoint's run config names no training "
                             "sample (datamodule.n_samples); retrain it (python train.py stage=parser) or set "
                             "model.supervised_weight=0")
        recs = sample_uniform(load_questions(self.hparams.dataset_dir, dm.get("train_split", "train")),
                              dm["n_samples"], int(dm.get("seed", 0)), dm.get("sample_by", "template"))
        return [example_of(r) for r in recs]

    def _tag(self, records: list[dict]) -> None:
        todo = [r for r in records if r["id"] not in self._queries]
        if not todo:
            return
        if self.hparams.use_gold_tags:
            tags = [r["tags"] for r in todo]
        else:
            tagger = frozen_tagger(self._frozen, self.hparams.tagger_ckpt,
                                   "train it first: python train.py stage=tagger (or model.use_gold_tags=true)",
                                   cache=bool(self.hparams.tag_cache))  # a rerun with this tagger does not tag again
            tags = tagger.predict_tags([r["words"] for r in todo])
        for r, t in zip(todo, tags):
            self._tags[r["id"]] = list(t)
            try:
                self._queries[r["id"]] = abstract(r["words"], list(t))
            except TagError:
                self._queries[r["id"]] = None

    # ------------------------------------------------------------------ programs -> rewards
    def rewards(self, records: list[dict], queries: list[Abstracted], ids: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
        """1 per sampled program whose executed answer is the gold answer, else 0 (batched over questions)."""
        vocab, model = self.parser.out_vocab, self._frozen["model"]
        ids_l, att = ids.cpu().tolist(), alpha.detach().cpu().numpy()
        cache = self._frozen.setdefault("rewards", {})  # (question, program) -> reward: the grounders are frozen
        out = []
        for b, (rec, q) in enumerate(zip(records, queries)):
            toks = vocab.decode(ids_l[b])
            try:
                prog = model.parser.program_of(rec["words"], q, toks, att[b, : len(toks), : len(q.tokens)]) if toks else None
            except ValueError:  # BindingError, ProgramParseError: no program, no reward
                prog = None
            key = (rec["id"], str(prog))
            if key not in cache:
                cache[key] = float(model.score_program(prog, rec["scene_id"], rec["answer"]))
            out.append(cache[key])
        return torch.tensor(out)

    # ------------------------------------------------------------------ lightning
    def on_train_epoch_start(self) -> None:
        self.parser.eval()  # no dropout: the sampled policy is the one greedy decoding evaluates

    def training_step(self, batch: list[dict], _):
        k = int(self.hparams.samples_per_question)
        live = [(r, q) for r in batch if (q := self._queries.get(r["id"])) is not None]
        if not live:
            return None
        recs, queries = [r for r, _ in live for _ in range(k)], [q for _, q in live for _ in range(k)]
        src, lengths = self.parser._src([q for _, q in live])  # each question encoded once for its k samples
        answers = None if self.hparams.restrict_samples else [None] * len(queries)
        ids, logps, alpha = self.parser.net.sample(src, lengths, int(self.hparams.max_len),
                                                   self.parser.constraint(queries, answers), repeats=k)
        r = self.rewards(recs, queries, ids, alpha).to(logps.device)
        if self.baseline is None:
            self.baseline = float(r.mean())
        adv = r - self.baseline
        loss = -(adv * logps.sum(1)).mean()
        sup = self._frozen.get("supervised")
        if sup:
            picks = [sup[i] for i in torch.randint(len(sup), (int(self.hparams.supervised_batch),)).tolist()]
            sl, _ = self.parser.supervised_loss(picks, float(self.parser.hparams.word_dropout))
            loss = loss + float(self.hparams.supervised_weight) * sl
            self.log("train/supervised_loss", sl, batch_size=len(picks))
        if self.parser.answer_head is not None and self.hparams.answer_weight > 0:
            al = self.answer_loss(batch, self.rewarded_types(recs, ids, r))
            if al is not None:
                loss = loss + float(self.hparams.answer_weight) * al
                self.log("train/answer_loss", al, batch_size=len(batch))
        d = float(self.hparams.baseline_decay)
        self.baseline = d * self.baseline + (1 - d) * float(r.mean())
        self.reward.update(r.mean())
        self.log("train/loss", loss, batch_size=len(recs))
        self.log("train/reward", self.reward, batch_size=len(recs), prog_bar=True)
        self.log("train/baseline", self.baseline, batch_size=len(recs))
        return loss

    def rewarded_types(self, records: list[dict], ids: torch.Tensor, rewards: torch.Tensor) -> dict[str, frozenset]:
        """Question id -> the answer-type head's classes of its sampled programs that earned the reward: their
        value types (a head with roots: a ``Bool`` program -> every ``Bool`` root, since a yes / no reward does not
        tell a comparison from its opposite; an action's own root, which its reward checked)."""
        roots = self.parser.answer_head.roots
        out: dict[str, set] = {}
        for rec, row, r in zip(records, ids.cpu().tolist(), rewards.tolist()):
            toks = self.parser.out_vocab.decode(row)
            if r > 0 and toks:
                t = answer_type(toks)
                out.setdefault(rec["id"], set()).update(
                    classes_of_types({t}, roots) if t == Type.BOOL else {answer_class(toks, roots)})
        return {k: frozenset(v) for k, v in out.items()}

    def answer_loss(self, records: list[dict], rewarded: dict[str, frozenset] | None = None) -> torch.Tensor | None:
        """The answer-type head's loss toward, per question, the value types of its rewarded samples
        (``rewarded``), else every type its gold answer can be a value of
        (:func:`~nsman.models.components.answer_type.types_of_answer`: an integer is a count or an
        object); None when no question is taggable."""
        live = [(r, self._queries[r["id"]]) for r in records if self._queries.get(r["id"]) is not None]
        if not live:
            return None
        rewarded = rewarded or {}
        head = self.parser.answer_head
        targets = [rewarded.get(r["id"]) or types_of_answer(r["answer"], head.roots) for r, _ in live]
        src, lengths = self.parser._src([q for _, q in live], float(self.parser.hparams.word_dropout))
        return set_nll(head(src, lengths), targets, head.classes)

    @torch.no_grad()
    def accuracy(self, records: list[dict]) -> list[bool]:
        """Greedy parse (the tags of setup) + full neural execution through the NSMAN model: correct per record."""
        model = self._frozen["model"]
        live = [i for i, r in enumerate(records) if self._queries.get(r["id"]) is not None]
        ok = [False] * len(records)
        if live:
            parsed = model.parse_batch([records[i]["words"] for i in live], [self._tags[records[i]["id"]] for i in live])
            for i, p in zip(live, parsed):
                ok[i] = model.correct(model.run(p, records[i]["scene_id"], trace=False), records[i]["answer"])
        return ok

    def on_fit_start(self) -> None:
        recs = [r for rs in self.trainer.datamodule.eval_records.values() for r in rs]
        was = self.parser.training
        self.parser.eval()
        ok = self.accuracy(recs)
        self.parser.train(was)
        self.remember_start(sum(ok) / max(len(ok), 1))
        print(f"REINFORCE: {self.hparams.eval_split} accuracy before fine-tuning {100 * self.acc_before:.1f}% "
              f"({len(ok)} questions)")

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        for ok in self.accuracy(batch):
            self.acc.update(float(ok))
        self.log("val/acc", self.acc, batch_size=len(batch), prog_bar=True, add_dataloader_idx=False)
        if hasattr(self, "acc_before"):
            self.log("val/acc_before", float(self.acc_before), batch_size=len(batch), add_dataloader_idx=False)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parser.parameters(), lr=self.hparams.lr)
