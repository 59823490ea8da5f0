"""Stage ``parser_manip``: the language parser fine-tuned on manipulation instructions.

The paper ("Extending to More Manipulation Tasks"): "10 instruction-program pairs for 50 novel
synthetic scenes ... we fine-tune our language parser in the new instructions while keeping the
rest of the system fixed". ``python train.py stage=parser_manip data=mini``:

- the pairs: ``data/<name>/manip/train.jsonl`` written by ``python scripts/manip_pairs.py data=<name>``
  (tagged pick_and_place / sort instructions of :mod:`nsman.questions.manipulation` on novel robot
  scenes), plus replayed training questions of the dataset (:class:`~nsman.data.manip.ManipPairsDataModule`);
- the parser: the first of ``parser_ckpts`` that exists (the config: ``reinforce.ckpt``, else
  ``parser.ckpt``; a REINFORCE checkpoint gives its parser), its input vocabulary grown by the
  pairs' new words (:meth:`~nsman.models.lit_parser.LitParser.grow_vocabulary`), trained with the
  parser stage's own teacher-forced objective (:meth:`~nsman.models.lit_parser.LitParser.supervised_loss`);
  tagger and grounders are untouched;
- the metric: exact programs up to argument wording (:func:`~nsman.dsl.program.canonical_program`)
  parsed with the trained tagger's tags (``tagger_ckpt``; null: the records' gold tags), on the
  held-out pairs (``manip/acc``) and on dataset val questions (``val/acc``); ``*/acc_before`` is the
  same before fine-tuning (measured before the vocabulary grows).

The checkpoint carries the parser's module config with the grown vocabulary (``module.parser_module``),
so :func:`~nsman.checkpoint.load_module` rebuilds it with no other file, and, like a REINFORCE
checkpoint, it is a drop-in parser checkpoint (``in_vocab``, ``parse_abstract``):
``Parser.from_checkpoints("checkpoints/mini/tagger.ckpt", "checkpoints/mini/parser_manip.ckpt")``.
``nsman_config.finetune`` records the source and the accuracies before / after.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torchmetrics import MeanMetric

from nsman.checkpoint import CONFIG_KEY, MissingInput
from nsman.dsl.program import canonical_program
from nsman.models.base import NSManModule
from nsman.models.lit_parser import example_of
from nsman.models.parser import Parser
from nsman.models.reinforce_policy import DropInParser, policy_parser
from nsman.models.tag_cache import frozen_tagger

MAKE_SOURCE = "python train.py stage=parser (or stage=reinforce)"


def source_parser(parser_ckpts: list[str] | tuple[str, ...] | str) -> str:
    """The first existing checkpoint of ``parser_ckpts`` (MissingInput naming them all when none does)."""
    paths = [parser_ckpts] if isinstance(parser_ckpts, str) else list(parser_ckpts)
    for p in paths:
        if p and Path(p).is_file():
            return str(p)
    raise MissingInput(f"model.parser_ckpts: none of {', '.join(map(str, paths))} exists; train it first: {MAKE_SOURCE}")


class LitParserManip(DropInParser, NSManModule):
    def __init__(
        self,
        parser_ckpts: list[str] | tuple[str, ...] | str | None = None,
        tagger_ckpt: str | None = None,
        parser_module: Any = None,  # the parser's module config (written into the checkpoint), or a LitParser
        lr: float = 1e-3,
        word_dropout: float | None = None,  # null: the parser's own
        eval_splits: tuple[str, ...] | list[str] = ("manip", "val"),
        num_threads: int | None = 1,
    ):
        super().__init__()
        self.save_hyperparameters(ignore=["parser_module"])
        if num_threads:
            torch.set_num_threads(num_threads)
        self.source = None
        if parser_module is None:
            if parser_ckpts is None:
                raise ValueError("parser_manip needs parser_ckpts (the parser to fine-tune) or parser_module")
            self.source = source_parser(parser_ckpts)
        self.parser = policy_parser(parser_module, self.source, MAKE_SOURCE)
        cfg = getattr(self.parser, "run_config", None) or {}
        self._parser_module = dict(cfg["module"]) if cfg.get("module") else None
        self.eval_splits = tuple(eval_splits)
        self.acc = torch.nn.ModuleDict({s: MeanMetric() for s in self.eval_splits})
        self.acc_before: dict[str, float] = {}
        self.acc_after: dict[str, float] = {}
        self.new_words: list[str] = []
        self._tags: dict[str, list[str]] = {}
        self._frozen: dict[str, Any] = {}  # the tagger (not a parameter)

    # ------------------------------------------------------------------ accuracy with the tagger's tags
    def _tag(self, records: list[dict]) -> None:
        todo = [r for r in records if r["id"] not in self._tags]
        if not todo:
            return
        if self.hparams.tagger_ckpt is None:
            tags = [r["tags"] for r in todo]
        else:
            tagger = frozen_tagger(self._frozen, self.hparams.tagger_ckpt, "train it first: python train.py stage=tagger")
            tags = tagger.predict_tags([r["words"] for r in todo])
        for r, t in zip(todo, tags):
            self._tags[r["id"]] = list(t)

    @torch.no_grad()
    def correct(self, records: list[dict]) -> list[bool]:
        """Per record: the greedy parse (tagger's tags) is its program up to argument wording."""
        self._tag(records)
        was = self.parser.training
        self.parser.eval()
        lang = Parser(None, self.parser)
        res = lang.parse_batch([r["words"] for r in records], [self._tags[r["id"]] for r in records])
        self.parser.train(was)
        return [p.program is not None and canonical_program(p.program) == canonical_program(r["program"])
                for p, r in zip(res, records)]

    # ------------------------------------------------------------------ lightning
    def setup(self, stage: str | None = None) -> None:
        if stage not in ("fit", None) or self.trainer is None or self.acc_before:
            return
        dm = self.trainer.datamodule
        for split in self.eval_splits:  # before fine-tuning, before the vocabulary grows
            ok = self.correct(dm.eval_records[split])
            self.acc_before[split] = sum(ok) / max(len(ok), 1)
        words = sorted({t for r in dm.train_records for t in example_of(r).query.tokens})
        self.new_words = self.grow_parser_vocabulary(words)
        added = self.add_parser_exemplars(dm.train_records)  # the program prior knows what the parser is taught
        print(f"parser_manip: from {self.source}; {len(dm.pairs)} pairs + {len(dm.replayed)} replayed questions; "
              f"vocabulary +{len(self.new_words)} words ({', '.join(self.new_words[:12])}"
              f"{' ...' if len(self.new_words) > 12 else ''}); program prior +{added} examples; before: "
              + ", ".join(f"{s} {100 * a:.1f}% ({len(dm.eval_records[s])})" for s, a in self.acc_before.items()), flush=True)

    def on_train_epoch_start(self) -> None:
        self.parser.train()  # dropout on, as in the parser stage (a loaded checkpoint comes in eval mode)

    def training_step(self, batch: list[dict], _):
        wd = self.hparams.word_dropout
        wd = float(self.parser.hparams.word_dropout if wd is None else wd)
        loss, parts = self.parser.supervised_loss([example_of(r) for r in batch], wd)
        self.log("train/loss", loss, batch_size=len(batch), prog_bar=True)
        self.log("train/attn_loss", parts["attn_loss"], batch_size=len(batch))
        return loss

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        for ok in self.correct(batch):
            self.acc[split].update(float(ok))
        self.log(f"{split}/acc", self.acc[split], batch_size=len(batch), add_dataloader_idx=False, prog_bar=True)
        if split in self.acc_before:
            self.log(f"{split}/acc_before", self.acc_before[split], batch_size=len(batch), add_dataloader_idx=False)

    def on_validation_epoch_end(self) -> None:
        self.acc_after = {s: float(self.acc[s].compute()) for s in self.eval_splits if self.acc[s].update_count}

    def on_fit_end(self) -> None:
        if self.acc_after:
            print("parser_manip: " + ", ".join(f"{s} {100 * self.acc_before.get(s, float('nan')):.1f}% -> "
                                               f"{100 * a:.1f}%" for s, a in self.acc_after.items()), flush=True)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        super().on_save_checkpoint(checkpoint)
        if CONFIG_KEY in checkpoint and self.acc_before:
            dm = getattr(self.trainer, "datamodule", None)
            checkpoint[CONFIG_KEY] = {**checkpoint[CONFIG_KEY], "finetune": {
                "source": self.source, "new_words": list(self.new_words),
                "pairs": len(getattr(dm, "pairs", [])), "replay": len(getattr(dm, "replayed", [])),
                **{f"{s}_acc": [self.acc_before.get(s), self.acc_after.get(s)] for s in self.eval_splits}}}

    def configure_optimizers(self):
        return torch.optim.Adam(self.parser.parameters(), lr=self.hparams.lr)
