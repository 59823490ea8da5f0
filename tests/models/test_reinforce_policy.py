"""nsman.models.reinforce_policy: KeepBestParser ends a REINFORCE stage with its best val weights (the start
included); policy_parser builds the parser it fine-tunes."""

from __future__ import annotations

from types import SimpleNamespace

import torch

from nsman.models.reinforce_policy import KeepBestParser


class _Stage(KeepBestParser):
    def __init__(self, keep_best: bool):
        self.parser = torch.nn.Linear(2, 1)
        self.hparams = SimpleNamespace(keep_best=keep_best, eval_split="val")
        self.acc = SimpleNamespace(compute=lambda: torch.tensor(self.current))


def _set(stage, value: float) -> None:
    with torch.no_grad():
        stage.parser.weight.fill_(value)


def test_the_best_epoch_wins_and_the_start_counts(capsys):
    s = _Stage(keep_best=True)
    _set(s, 1.0)
    s.remember_start(0.5)
    for value, acc in ((2.0, 0.7), (3.0, 0.6)):  # epoch 1 is the best, epoch 2 worse
        _set(s, value)
        s.current = acc
        s.on_validation_epoch_end()
    s.on_fit_end()
    assert torch.all(s.parser.weight == 2.0)
    assert "best val accuracy 70.0% (before fine-tuning 50.0%)" in capsys.readouterr().out
    worse = _Stage(keep_best=True)
    _set(worse, 1.0)
    worse.remember_start(0.5)
    _set(worse, 9.0)
    worse.current = 0.4
    worse.on_validation_epoch_end()
    worse.on_fit_end()
    assert torch.all(worse.parser.weight == 1.0)  # no epoch beat the start: the start's weights


def test_keep_best_false_keeps_the_last_weights():
    s = _Stage(keep_best=False)
    _set(s, 1.0)
    s.remember_start(0.5)
    _set(s, 4.0)
    s.current = 0.9
    s.on_validation_epoch_end()
    s.on_fit_end()
    assert torch.all(s.parser.weight == 4.0)


def test_policy_parser_takes_a_module_or_its_config_and_names_what_is_missing(tmp_path):
    import pytest

    from nsman.checkpoint import MissingInput
    from nsman.models.reinforce_policy import policy_parser

    net = torch.nn.Linear(2, 1)
    assert policy_parser(net, None, "python train.py stage=parser") is net
    built = policy_parser({"_target_": "torch.nn.Linear", "in_features": 3, "out_features": 2}, None, "x")
    assert isinstance(built, torch.nn.Linear) and built.in_features == 3
    with pytest.raises(ValueError, match="stage=parser"):
        policy_parser(None, None, "python train.py stage=parser")
    with pytest.raises(MissingInput, match="model.parser_ckpt: .*parser.ckpt does not exist; train it first"):
        policy_parser(None, str(tmp_path / "parser.ckpt"), "python train.py stage=parser")
