"""Issue 17: a checkpoint of the wrong stage, a plain tensor or mismatched weights is one CheckpointError
naming the file (and, through eval.py, one line with exit 2)."""

from pathlib import Path

import pytest
import torch

from nsman.checkpoint import CONFIG_KEY, CheckpointError, load_module
from tests.compose import compose_config

TOY = {"_target_": "tests.pipelines.toy_stage.ToyModule", "hidden": 4}


def _toy_ckpt(path: Path, hidden_saved: int = 4) -> Path:
    from tests.pipelines.toy_stage import ToyModule

    torch.save({"state_dict": ToyModule(hidden=hidden_saved).state_dict(),
                CONFIG_KEY: {"module": TOY, "stage_name": "toy"}}, path)
    return path


def test_plain_tensor_as_a_checkpoint_names_the_file(tmp_path):
    p = tmp_path / "t.ckpt"
    torch.save(torch.zeros(3), p)
    with pytest.raises(CheckpointError, match=r"t.ckpt: not a training checkpoint \(a Tensor without a 'state_dict'\)"):
        load_module(p)


def test_checkpoint_with_mismatched_shapes_names_the_file(tmp_path):
    p = _toy_ckpt(tmp_path / "toy.ckpt", hidden_saved=6)
    with pytest.raises(CheckpointError, match=r"toy.ckpt: weights do not fit ToyModule .*size mismatch"):
        load_module(p)


def test_checkpoint_of_the_wrong_stage_names_both(tmp_path):
    from nsman.models.lit_grounders import LitGrounders

    p = _toy_ckpt(tmp_path / "toy.ckpt")
    assert type(load_module(p)).__name__ == "ToyModule"
    with pytest.raises(CheckpointError, match=r"toy.ckpt: a toy checkpoint \(ToyModule\), expected LitGrounders; stage"):
        load_module(p, expect=LitGrounders, make="stage=grounders")


@pytest.mark.parametrize("bad", ["toy", "tensor"])
def test_wrong_stage_or_tensor_as_task_grounders_ckpt_exits_2_in_one_line(tmp_path, capsys, bad):
    from nsman.pipelines.evaluate import run

    p = tmp_path / f"{bad}.ckpt"
    _toy_ckpt(p) if bad == "toy" else torch.save(torch.zeros(3), p)
    cfg = compose_config("eval", tmp_path, "task=vqa", f"task.grounders_ckpt={p}")
    with pytest.raises(SystemExit) as e:
        run(cfg)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"error: {p}: ")
    assert ("expected LitGrounders" if bad == "toy" else "not a training checkpoint") in err
