"""Issue 17: the stage checkpoint's hand-over is rank-aware (Lightning writes it on rank 0 only) and its
temporary name is unique per run (two concurrent runs of one stage used to share ``<stage>.ckpt.tmp``)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from nsman.pipelines.train import hand_over_checkpoint

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


class FakeTrainer:
    """What hand_over_checkpoint uses of a Trainer; rank 0 writes the file, as Lightning does."""

    def __init__(self, rank: int):
        self.is_global_zero = rank == 0
        self.written: list[Path] = []
        self.barriers = 0
        self.strategy = self

    def save_checkpoint(self, path):
        self.written.append(Path(path))
        if self.is_global_zero:
            Path(path).write_bytes(b"weights")

    def barrier(self, name=None):
        self.barriers += 1


def test_ddp_rank_1_does_not_rename_the_checkpoint_rank_0_writes(tmp_path):
    ckpt = tmp_path / "ck" / "toy.ckpt"
    other = FakeTrainer(rank=1)
    hand_over_checkpoint(other, ckpt)  # was: FileNotFoundError renaming a temporary it never wrote
    assert not ckpt.exists() and other.barriers == 1 and other.written
    zero = FakeTrainer(rank=0)
    hand_over_checkpoint(zero, ckpt)
    assert ckpt.read_bytes() == b"weights" and zero.barriers == 1
    assert os.listdir(ckpt.parent) == ["toy.ckpt"]  # no temporary left


def test_concurrent_runs_of_one_stage_use_distinct_temporaries(tmp_path):
    ckpt = tmp_path / "toy.ckpt"
    a, b = FakeTrainer(rank=0), FakeTrainer(rank=0)
    hand_over_checkpoint(a, ckpt)
    hand_over_checkpoint(b, ckpt)
    assert a.written[0] != b.written[0]
    assert all(p.parent == tmp_path and p.name != "toy.ckpt.tmp" and p.name.startswith(".toy.ckpt.")
               for p in a.written + b.written)


def test_failed_save_leaves_no_temporary(tmp_path):
    class Broken(FakeTrainer):
        def save_checkpoint(self, path):
            Path(path).write_bytes(b"half")
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        hand_over_checkpoint(Broken(rank=0), tmp_path / "toy.ckpt")
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_stage_under_ddp_on_two_cpu_processes_writes_its_checkpoint(tmp_path):
    """``trainer=ddp trainer.devices=2`` on CPU (gloo): both ranks finish, rank 0's checkpoint is in place."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "train.py", f"hydra.searchpath=[file://{HERE / 'configs'}]", "stage=toy",
                        "trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2", "trainer.max_epochs=2",
                        "trainer.sync_batchnorm=false", "trainer.precision=32-true", "logger=csv", "callbacks.progress=null",
                        f"hydra.run.dir={tmp_path / 'hydra'}",
                        f"paths.root_dir={tmp_path}", f"paths.output_dir={tmp_path / 'out'}"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    ckpts = list(tmp_path.rglob("toy.ckpt"))
    assert len(ckpts) == 1 and not list(ckpts[0].parent.glob(".*.tmp"))
