"""The stage pipeline end to end on a toy stage: compose -> fit -> self-describing checkpoint -> reload."""

from pathlib import Path

import torch

from nsman.models.base import CheckpointError, load_module, load_weights_into
from nsman.pipelines.train import run
from tests.compose import compose_config

HERE = Path(__file__).resolve().parent


def compose_train(tmp_path, *overrides):
    return compose_config("train", tmp_path, f"hydra.searchpath=[file://{HERE / 'configs'}]", "stage=toy", *overrides)


def test_stage_trains_and_writes_a_self_describing_checkpoint(tmp_path):
    cfg = compose_train(tmp_path, "toy.hidden=6", "callbacks.progress=null")
    out = run(cfg)
    assert out["metrics"]["val/loss"] < 0.5
    ckpt = Path(out["checkpoint"])
    assert ckpt == tmp_path / "checkpoints" / "mini" / "toy.ckpt" and ckpt.exists()
    module = load_module(ckpt)  # no config needed: it is inside the checkpoint
    assert module.net[0].out_features == 6
    x = torch.tensor([[1.0, 0.5]])
    assert abs(module.net(x).item() - 0.0) < 0.6  # learned y = x0 - 2 x1 = 0
    fresh = type(module)(hidden=6)
    load_weights_into(fresh, ckpt)
    assert torch.equal(fresh.net[0].weight, module.net[0].weight)


def test_missing_or_corrupt_checkpoint_is_named(tmp_path):
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(b"not a checkpoint")
    for p, msg in ((tmp_path / "none.ckpt", "no such checkpoint"), (bad, "cannot read checkpoint")):
        try:
            load_module(p)
        except CheckpointError as e:
            assert str(p) in str(e) and msg in str(e)
        else:
            raise AssertionError("no error")
