"""The policy of a stage that fine-tunes a parser: the parser it starts from, what its checkpoint
says about it, and the best weights it ends with.

Shared by NS-MAN's REINFORCE (:class:`~nsman.models.lit_reinforce.LitReinforce`), NS-VQA's
(:class:`~nsman.models.lit_nsvqa_parser.LitNSVQAReinforce`) and the manipulation fine-tune
(:class:`~nsman.models.lit_parser_manip.LitParserManip`). :func:`policy_parser` builds the parser
to fine-tune; :class:`CarriesParserConfig` writes that parser's own config into the stage's checkpoint;
:class:`DropInParser` lets the checkpoint load wherever a parser checkpoint does; :class:`KeepBestParser` (the module has ``self.parser``, a ``val/acc`` MeanMetric
``self.acc`` and a ``keep_best`` hyper-parameter, and calls :meth:`KeepBestParser.remember_start` with
the accuracy before the first update: the start counts as a candidate) ends with the parser weights
of the best val accuracy.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from nsman.checkpoint import load_module, require_file


def policy_parser(parser_module: Any, parser_ckpt: str | None, make: str) -> nn.Module:
    """The parser to fine-tune: ``parser_module`` (a module, or its config as written into a REINFORCE
    checkpoint), else the supervised stage's checkpoint ``parser_ckpt`` (``make``: the command that
    trains it). A REINFORCE checkpoint given as ``parser_ckpt`` continues its own parser."""
    if isinstance(parser_module, nn.Module):
        return parser_module
    if parser_module is not None:
        from hydra.utils import instantiate
        from omegaconf import OmegaConf

        return instantiate(OmegaConf.create(dict(parser_module)))
    if parser_ckpt is None:
        raise ValueError(f"a REINFORCE stage needs parser_ckpt (the checkpoint of: {make}) or parser_module")
    loaded = load_module(require_file(parser_ckpt, "model.parser_ckpt", f"train it first: {make}"))
    parser = getattr(loaded, "parser", loaded)
    if parser is not loaded:  # a REINFORCE checkpoint: its parser stays self-describing
        written = ((getattr(loaded, "run_config", None) or {}).get("module") or {}).get("parser_module")
        module_cfg = written or getattr(loaded, "_parser_module", None)
        if module_cfg is not None:
            parser.attach_run_config({"module": dict(module_cfg)})
    return parser


class CarriesParserConfig:
    """The stage's checkpoint carries the fine-tuned parser's own module config (``module.parser_module``,
    set as ``self._parser_module`` in ``__init__``), so it rebuilds the parser without the checkpoint it
    started from."""

    _parser_module: dict | None = None

    def attach_run_config(self, cfg: dict[str, Any]) -> None:
        if self._parser_module is not None and "module" in cfg and "parser_module" not in (cfg["module"] or {}):
            cfg = {**cfg, "module": {**cfg["module"], "parser_module": self._parser_module}}
        super().attach_run_config(cfg)

    def grow_parser_vocabulary(self, words: list[str], init: str = "mean") -> list[str]:
        """Grow ``self.parser``'s input vocabulary by ``words`` (:meth:`~nsman.models.lit_parser.LitParser.grow_vocabulary`)
        and write the grown vocabulary into the parser config this stage's checkpoint carries; the new words."""
        new = self.parser.grow_vocabulary(words, init=init)
        if new:
            self._write_parser_config(in_vocab=list(self.parser.in_vocab.tokens))
        return new

    def add_parser_exemplars(self, records: list[dict]) -> int:
        """Add supervised ``records`` to ``self.parser``'s program prior
        (:meth:`~nsman.models.lit_parser.LitParser.add_exemplars`) and to the parser config this stage's
        checkpoint carries; how many were new."""
        added = self.parser.add_exemplars(records)
        if added:
            self._write_parser_config(exemplars=list(self.parser.hparams.exemplars))
        return added

    def _write_parser_config(self, **fields) -> None:
        if self._parser_module is not None:
            self._parser_module = {**self._parser_module, **fields}
            run = getattr(self, "run_config", None)
            if run is not None:
                self.run_config = {**run, "module": {**run["module"], "parser_module": self._parser_module}}


class DropInParser(CarriesParserConfig):
    """NS-MAN's parsing interface of ``self.parser`` (a :class:`~nsman.models.lit_parser.LitParser`), so the
    stage's checkpoint is a drop-in parser checkpoint (:meth:`nsman.models.parser.Parser.from_checkpoints`)."""

    @property
    def in_vocab(self):
        return self.parser.in_vocab

    @property
    def out_vocab(self):
        return self.parser.out_vocab

    def parse_abstract(self, queries, batch_size: int = 512):
        return self.parser.parse_abstract(queries, batch_size)

    def parse_abstract_nbest(self, queries, k: int, batch_size: int = 128):
        return self.parser.parse_abstract_nbest(queries, k, batch_size)


class KeepBestParser:
    LOG_NAME = "REINFORCE"  # how the stage names itself in the two lines it prints

    def _snapshot(self) -> dict:
        return {k: v.detach().clone() for k, v in self.parser.state_dict().items()}

    def remember_start(self, acc: float) -> None:
        self.acc_before = acc
        self._best = (acc, self._snapshot())

    def on_validation_epoch_end(self) -> None:
        acc = float(self.acc.compute())
        if getattr(self, "_best", None) is not None and acc > self._best[0]:
            self._best = (acc, self._snapshot())

    def on_fit_end(self) -> None:
        best = getattr(self, "_best", None)
        if self.hparams.keep_best and best is not None:
            self.parser.load_state_dict(best[1])
            if getattr(self, "_trainer", None) is not None:  # what the stage reports: the kept weights' accuracy (val/acc: the last epoch's)
                self.trainer.callback_metrics["val/acc_kept"] = torch.tensor(best[0])
            print(f"{self.LOG_NAME}: keeping the weights of the best {self.hparams.eval_split} accuracy "
                  f"{100 * best[0]:.1f}% (before fine-tuning {100 * self.acc_before:.1f}%)")
