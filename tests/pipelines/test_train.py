"""The stage pipeline end to end on a toy stage: compose -> fit -> self-describing checkpoint -> reload."""

from pathlib import Path

import pytest
import torch

from nsman.checkpoint import CONFIG_KEY, CheckpointError, load_module, load_weights_into, read_checkpoint
from nsman.pipelines.train import run, settings_changed
from tests.compose import compose_config

HERE = Path(__file__).resolve().parent


def compose_train(tmp_path, *overrides):
    return compose_config("train", tmp_path, f"hydra.searchpath=[file://{HERE / 'configs'}]", "stage=toy", *overrides)


def run_experiment(tmp_path, *overrides):
    """configs/experiment/toy_curriculum.yaml (tests/pipelines/configs): stage toy, then toy_tuned from its checkpoint."""
    return run(compose_config("train", tmp_path, f"hydra.searchpath=[file://{HERE / 'configs'}]",
                              "experiment=toy_curriculum", *overrides))


def test_stage_trains_and_writes_a_self_describing_checkpoint(tmp_path):
    cfg = compose_train(tmp_path, "model.hidden=6", "callbacks.progress=null")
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


def test_experiment_trains_its_stages_in_order_and_skips_what_exists(tmp_path, capsys):
    ck = tmp_path / "checkpoints" / "mini"
    out = run_experiment(tmp_path)["stages"]
    assert list(out) == ["toy", "toy_tuned"] and not any(r.get("skipped") for r in out.values())
    toy, tuned = load_module(ck / "toy.ckpt"), load_module(ck / "toy_tuned.ckpt")
    assert toy.net[0].out_features == tuned.net[0].out_features == 6  # the experiment's value for each stage
    cfg = read_checkpoint(ck / "toy_tuned.ckpt")[CONFIG_KEY]
    assert cfg["stage_name"] == "toy_tuned" and cfg["trainer"]["max_epochs"] == 5 and cfg["init_from"] == str(ck / "toy.ckpt")
    assert (tmp_path / "out" / "toy_tuned" / "csv").is_dir()  # each stage logs under <output_dir>/<stage>
    capsys.readouterr()

    again = run_experiment(tmp_path)["stages"]  # same settings: nothing to train
    assert all(r.get("skipped") for r in again.values())
    assert "stage toy: skipped" in capsys.readouterr().out

    (ck / "toy.ckpt").unlink()  # a missing stage trains, and so does the stage that reads its checkpoint
    third = run_experiment(tmp_path)["stages"]
    assert not third["toy"].get("skipped") and not third["toy_tuned"].get("skipped")
    assert "it reads" in capsys.readouterr().out

    assert not any(r.get("skipped") for r in run_experiment(tmp_path, "rerun=true")["stages"].values())


def test_experiment_stops_on_a_checkpoint_trained_otherwise(tmp_path, capsys):
    run_experiment(tmp_path)
    with pytest.raises(SystemExit) as e:  # the same stage asked with another learning rate
        run_experiment(tmp_path, "+stages.toy.model.lr=0.01")
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "toy.ckpt was trained with other settings (model.lr: 0.05 -> 0.01)" in err and "rerun=true" in err


def test_experiment_names_an_unknown_stage_setting(tmp_path):
    with pytest.raises(ValueError, match="stages.toy: .*nope"):
        run_experiment(tmp_path, "+stages.toy.model.nope=1")


def test_settings_changed_ignores_paths_and_what_a_module_adds():
    new = {"module": {"lr": 0.1, "parser_ckpt": "/a/p.ckpt"}, "datamodule": {"dataset_dir": "/a", "n": 3},
           "trainer": {"max_epochs": 2, "default_root_dir": "/a/out"}, "seed": 0}
    old = {"module": {"lr": 0.1, "parser_ckpt": "/b/p.ckpt", "in_vocab": ["x"]}, "datamodule": {"dataset_dir": "/b", "n": 3},
           "trainer": {"max_epochs": 2, "default_root_dir": "/b/out"}, "seed": 0}
    assert settings_changed(new, old) == []
    old["trainer"]["max_epochs"], old["seed"] = 3, 1
    del old["datamodule"]["n"]
    assert settings_changed(new, old) == ["datamodule.n: '(absent)' -> 3", "trainer.max_epochs: 3 -> 2", "seed: 1 -> 0"]



def wandb_records(run_dir: Path) -> list:
    """The records of an offline wandb run (``run-<id>.wandb``: wandb's LevelDB-log framing of protobuf
    Records, 32 KiB blocks of ``crc32 | length | type`` chunks after a 7-byte ``:W&B`` header)."""
    import struct

    from wandb.proto import wandb_internal_pb2

    data = next(run_dir.glob("run-*.wandb")).read_bytes()
    assert data[:4] == b":W&B"
    pos, buf, out = 7, b"", []
    while pos + 7 <= len(data):
        left = 32768 - pos % 32768
        _, n, kind = struct.unpack("<IHB", data[pos:pos + 7]) if left >= 7 else (0, 0, 0)
        if left < 7 or (n, kind) == (0, 0):  # block padding
            pos += left
            continue
        buf, pos = buf + data[pos + 7:pos + 7 + n], pos + 7 + n
        if kind in (1, 4):  # a full record, or the last chunk of one
            out.append(wandb_internal_pb2.Record.FromString(buf))
            buf = b""
    return out


def finished_wandb_records(run_dir: Path, wait_s: float = 20.0) -> list:
    """The run's records once its file ends in the exit record (wandb-core, a process of its own, writes
    the file; it may land a moment after ``finish()`` returns)."""
    import time

    from google.protobuf.message import DecodeError

    deadline = time.monotonic() + wait_s
    while True:
        try:
            records = wandb_records(run_dir)
            if records and records[-1].HasField("exit"):
                return records
        except DecodeError:  # a record half written
            pass
        if time.monotonic() > deadline:
            raise AssertionError(f"{run_dir}: no exit record after {wait_s} s (run not finished)")
        time.sleep(0.2)


def test_wandb_offline_writes_one_finished_run_per_stage_with_its_metrics(tmp_path, monkeypatch):
    """logger=wandb with WANDB_MODE=offline: each stage of an experiment is its own offline run under
    <output_dir>/<stage>/wandb (Lightning would log the second stage into the first stage's open run),
    finished when the stage ends, with the stage's metrics per epoch; the CSV log beside it."""
    import json

    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path / "wandb_dir"))
    monkeypatch.setenv("WANDB_SILENT", "true")
    (tmp_path / "wandb_dir").mkdir()
    out = run_experiment(tmp_path, "logger=wandb")["stages"]
    for name, epochs in (("toy", 30), ("toy_tuned", 5)):
        runs = sorted((tmp_path / "out" / name / "wandb").glob("offline-run-*"))
        assert len(runs) == 1, f"{name}: {runs}"
        records = finished_wandb_records(runs[0])  # finished, not left open for the next stage
        assert next(r.run for r in records if r.HasField("run")).display_name == f"{name}-mini"
        history = [{i.key or "/".join(i.nested_key): json.loads(i.value_json) for i in r.history.item} for r in records if r.HasField("history")]
        val = [h["val/loss"] for h in history if "val/loss" in h]
        assert len(val) == epochs and any("train/loss" in h for h in history)
        assert val[-1] == pytest.approx(out[name]["metrics"]["val/loss"])
        assert (tmp_path / "out" / name / "csv").is_dir()


def test_joblib_multirun_of_two_seeds_trains_each_job_in_its_own_folder(tmp_path):
    """``python train.py -m hydra/launcher=joblib ... seed=0,1``: the joblib launcher runs both jobs, each in
    <sweep dir>/<job num> with its checkpoint there (``paths.ckpt_dir=${paths.output_dir}/checkpoints``, the
    setting a sweep needs: by default every job of a stage writes the same <ckpt_dir>/<stage>.ckpt)."""
    import os
    import subprocess
    import sys

    root = HERE.parents[1]
    r = subprocess.run([sys.executable, "train.py", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                        f"hydra.searchpath=[file://{HERE / 'configs'}]", "stage=toy", "seed=0,1", "trainer.max_epochs=3",
                        "logger=csv", "callbacks.progress=null", f"paths.root_dir={tmp_path}",
                        f"hydra.sweep.dir={tmp_path / 'multirun'}", "paths.ckpt_dir=${paths.output_dir}/checkpoints"],
                       cwd=root, env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Joblib.Parallel(n_jobs=2" in r.stdout + r.stderr  # the joblib launcher, not the basic one
    for job in (0, 1):
        cfg = read_checkpoint(tmp_path / "multirun" / str(job) / "checkpoints" / "toy.ckpt")[CONFIG_KEY]
        assert cfg["seed"] == job and cfg["paths"]["output_dir"] == str(tmp_path / "multirun" / str(job))
        assert (tmp_path / "multirun" / str(job) / "csv").is_dir()
    assert not (tmp_path / "checkpoints").exists()


def test_experiment_retrains_a_stage_when_its_dataset_was_regenerated(tmp_path, capsys):
    cfg = compose_config("train", tmp_path, f"hydra.searchpath=[file://{HERE / 'configs'}]", "experiment=toy_curriculum")
    data = Path(cfg.paths.dataset_dir)
    data.mkdir(parents=True, exist_ok=True)
    (data / "manifest.json").write_text('{"sha256": {"questions/train.jsonl": "aa"}}\n')
    run_experiment(tmp_path)
    stored = read_checkpoint(tmp_path / "checkpoints" / "mini" / "toy.ckpt")[CONFIG_KEY]
    assert len(stored["dataset_sha256"]) == 64
    capsys.readouterr()
    assert all(r.get("skipped") for r in run_experiment(tmp_path)["stages"].values())  # same dataset
    (data / "manifest.json").write_text('{"sha256": {"questions/train.jsonl": "bb"}}\n')  # other questions
    again = run_experiment(tmp_path)["stages"]
    assert not again["toy"].get("skipped") and not again["toy_tuned"].get("skipped")
    assert f"the dataset changed since it was trained ({data / 'manifest.json'})" in capsys.readouterr().out


def test_a_tagger_checkpoint_is_reused_with_what_it_stored_at_setup(tmp_path):
    """The tagger writes its type_words / seen_words into the checkpoint's config at setup: those filled values
    are what the module added, not other settings (train.py experiment=table2_nsman stopped on its own
    tagger.ckpt when configs/model/tagger.yaml listed them as null)."""
    import copy

    from nsman.pipelines.train import saved_config

    cfg = compose_config("train", tmp_path, "stage=tagger", "data=mini")
    new = saved_config(cfg)
    stored = copy.deepcopy(new)
    stored["module"].update(type_words={"CAT": ["apple"], "COL": ["red"]}, seen_words=["how", "many"])
    assert settings_changed(new, stored) == []
    stored["module"]["augment"] = 0.9  # a setting the run asks otherwise still counts
    assert settings_changed(new, stored) == [f"model.augment: 0.9 -> {new['module']['augment']}"]


def test_a_tagger_checkpoint_from_before_a_decoding_setting_is_reused_at_its_default(tmp_path):
    """``model.compound_gate`` (a decoding setting, LitTagger.DECODING_DEFAULTS) came after taggers were trained: a
    checkpoint without it runs with the default, so it counts as trained with the default and with nothing else."""
    import copy

    from nsman.models.lit_tagger import LitTagger
    from nsman.pipelines.train import saved_config

    cfg = compose_config("train", tmp_path, "stage=tagger", "data=mini")
    new = saved_config(cfg)
    assert new["module"]["compound_gate"] == LitTagger.DECODING_DEFAULTS["compound_gate"]
    stored = copy.deepcopy(new)
    del stored["module"]["compound_gate"]
    assert settings_changed(new, stored) == []
    new["module"]["compound_gate"] = 0.0  # asking for another value than the one it runs with
    assert settings_changed(new, stored) == ["model.compound_gate: '(absent)' -> 0.0"]
