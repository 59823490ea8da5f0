"""Every config of every group composes, resolves and names importable targets (on tmp paths).

A group option is composed with the primary configs that list its group (``train.yaml``, ``eval.yaml``,
...), every interpolation is resolved (none needs a runtime file: the paths are tmp paths), and every
``_target_`` in the result must import. An experiment also composes each of its stages the way
``python train.py experiment=<name>`` does (:func:`nsman.pipelines.train.compose_stage`).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from hydra.utils import get_object
from omegaconf import DictConfig, OmegaConf, open_dict

from nsman.pipelines.train import compose_stage
from tests.compose import ROOT, compose_config

CONFIGS = ROOT / "configs"
# The primary configs each group is composed with (a new group directory must be added here).
PRIMARIES = {
    "stage": ["train"], "model": ["train"], "datamodule": ["train"], "trainer": ["train"], "logger": ["train"],
    "callbacks": ["train"], "debug": ["train"], "experiment": ["train", "eval"], "task": ["eval"], "parser": ["eval"], "grounder": ["eval"],
    "data": ["train", "eval", "generate", "extract_features"], "paths": ["train", "eval", "extract_features"],
    "hydra": ["train", "eval", "extract_features"],
}


def options(group: str, config_dir: Path = CONFIGS) -> list[str]:
    return sorted(p.stem for p in (config_dir / group).glob("*.yaml"))


def targets(node) -> list[str]:
    if isinstance(node, dict):
        return ([node["_target_"]] if "_target_" in node else []) + [t for v in node.values() for t in targets(v)]
    if isinstance(node, list):
        return [t for v in node for t in targets(v)]
    return []


def check(cfg: DictConfig) -> dict:
    """Resolve the whole config (its hydra run directory too) and import every ``_target_``."""
    cfg = cfg.copy()
    if "hydra" in cfg:
        assert cfg.hydra.run.dir and cfg.hydra.sweep.dir  # resolved on access
        with open_dict(cfg):
            del cfg["hydra"]  # the rest of it is filled in by a run
    out = OmegaConf.to_container(cfg, resolve=True)
    for t in targets(out):
        get_object(t)
    return out


def compose(name: str, tmp_path: Path, *overrides: str, config_dir: Path | None = None) -> dict:
    return check(compose_config(name, tmp_path, *overrides, config_dir=config_dir, keep_hydra=True))


def stage_choices() -> dict[str, dict[str, str]]:
    """stage -> the model and datamodule options it picks."""
    out = {}
    for s in options("stage"):
        cfg = compose_config("train", Path("/nonexistent"), f"stage={s}", keep_hydra=True)
        out[s] = {g: cfg.hydra.runtime.choices[g] for g in ("model", "datamodule")}
    return out


def test_every_group_is_covered():
    groups = sorted(p.name for p in CONFIGS.iterdir() if p.is_dir())
    assert groups == sorted(PRIMARIES), "add the new group to PRIMARIES"
    assert all(options(g) for g in groups)


@pytest.mark.parametrize("stage", options("stage"))
def test_every_stage_composes(stage, tmp_path):
    cfg = compose("train", tmp_path, f"stage={stage}")
    assert cfg["stage_name"] == stage  # the checkpoint is <ckpt_dir>/<stage>.ckpt
    assert cfg["model"]["_target_"].startswith("nsman.models.lit_")
    assert cfg["datamodule"]["_target_"].startswith("nsman.data.")
    assert cfg["monitor"] and cfg["monitor_mode"] in ("min", "max")


def test_every_model_and_datamodule_is_a_stage_choice_and_composes(tmp_path):
    choices = stage_choices()
    for group in ("model", "datamodule"):
        for opt in options(group):
            stages = [s for s, c in choices.items() if c[group] == opt]
            assert stages, f"configs/{group}/{opt}.yaml: no stage picks it"
            cfg = compose("train", tmp_path, f"stage={stages[0]}", f"{group}={opt}")
            assert cfg[group]["_target_"]


@pytest.mark.parametrize("group", ["trainer", "logger", "callbacks", "debug", "data"])
def test_every_train_option_composes(group, tmp_path):
    for opt in options(group):
        for stage in ("grounders", "reinforce"):
            compose("train", tmp_path, f"stage={stage}", f"{group}={opt}")


def test_trainer_options_build_trainers_of_their_kind(tmp_path):
    assert compose("train", tmp_path, "trainer=gpu")["trainer"]["accelerator"] == "gpu"
    assert compose("train", tmp_path, "trainer=ddp")["trainer"]["strategy"] == "ddp"
    assert compose("train", tmp_path, "debug=fast")["trainer"]["fast_dev_run"] is True
    assert set(compose("train", tmp_path, "logger=wandb")["logger"]) == {"csv", "wandb"}



@pytest.mark.parametrize("launcher, target", [
    ("joblib", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
    ("submitit_slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
])
def test_sweep_launchers_compose_every_job_of_a_sweep(launcher, target, tmp_path):
    """``python train.py -m hydra/launcher=<launcher> seed=0,1 datamodule.n_samples=50,100``: the sweep
    splits into its four jobs (Hydra's basic sweeper), each composes with the launcher's plugin config
    (Slurm is not run here)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.types import RunMode

    sweep = OverridesParser.create().parse_overrides(["seed=0,1", "datamodule.n_samples=50,100"])
    (jobs,) = BasicSweeper.split_arguments(sweep, None)
    seen = set()
    for job in jobs:
        cfg = compose_config("train", tmp_path, "stage=tagger", f"hydra/launcher={launcher}", "hydra.mode=MULTIRUN",
                             *job, keep_hydra=True)
        assert cfg.hydra.mode == RunMode.MULTIRUN and cfg.hydra.runtime.choices["hydra/launcher"] == launcher
        assert cfg.hydra.launcher._target_ == target and get_object(target)
        check(cfg)
        seen.add((cfg.seed, cfg.datamodule.n_samples))
    assert seen == {(0, 50), (0, 100), (1, 50), (1, 100)}
    if launcher == "submitit_slurm":  # the cluster's settings are the plugin's keys
        slurm = compose_config("train", tmp_path, "hydra/launcher=submitit_slurm", "hydra.launcher.partition=gpu",
                               "hydra.launcher.gpus_per_node=1", "hydra.launcher.timeout_min=240", keep_hydra=True)
        assert (slurm.hydra.launcher.partition, slurm.hydra.launcher.gpus_per_node) == ("gpu", 1)

@pytest.mark.parametrize("experiment", options("experiment"))
def test_every_experiment_composes_its_stages(experiment, tmp_path):
    cfg = compose_config("train", tmp_path, f"experiment={experiment}", keep_hydra=True)
    check(cfg)
    assert cfg.stages, f"experiment {experiment} lists no stages"
    for name in cfg.stages:
        stage = compose_stage(cfg, name)
        out = check(stage)
        assert out["stage_name"] == name and out["stages"] is None
        assert out["paths"]["ckpt_dir"] == str(tmp_path / "checkpoints" / cfg.data.name)  # the experiment's data
        assert out["paths"]["output_dir"] == str(tmp_path / "out" / name)
    evaluated = compose("eval", tmp_path, f"experiment={experiment}")
    assert evaluated["split"] in ("val", "gen_test")


def test_table_rows_train_the_demo_curriculum(tmp_path):
    """Table 2 and Table 4 (mini, docs/RESULTS.md): the demo's stages and settings; Table 4 on gen_test."""
    for experiment, split in (("table2_nsman", "val"), ("table4_nsman", "gen_test")):
        cfg = compose_config("train", tmp_path, f"experiment={experiment}", keep_hydra=True)
        assert list(cfg.stages) == ["grounders", "tagger", "parser", "reinforce"] and cfg.data.name == "mini"
        st = {name: compose_stage(cfg, name) for name in cfg.stages}
        assert (st["grounders"].datamodule.encoder, st["grounders"].datamodule.segmentation) == ("efficientnet_lite0", "depth")
        assert st["tagger"].datamodule.n_samples == 500 and st["parser"].datamodule.n_samples == 300
        assert st["reinforce"].datamodule.n_samples is None and st["reinforce"].model.supervised_weight == 1.0
        assert st["reinforce"].model.parser_ckpt == str(tmp_path / "checkpoints" / "mini" / "parser.ckpt")
        assert compose("eval", tmp_path, f"experiment={experiment}")["split"] == split


@pytest.mark.parametrize("task", options("task"))
def test_every_eval_task_composes(task, tmp_path):
    for split in ("val", "gen_test"):
        for data in options("data"):
            cfg = compose("eval", tmp_path, f"task={task}", f"split={split}", f"data={data}")
            assert cfg["task"]["name"] == task and callable(get_object(cfg["task"]["_target_"]))



def test_data_presets_scale_mini_in_scenes_only(tmp_path):
    """data=small (2,000 + 400 + 400) and data=scale2k are mini with more scenes: the same generator
    settings, so their first scenes are mini's (a scene depends only on (seed, split, index))."""
    def data(name):
        return {k: v for k, v in compose("generate", tmp_path, f"data={name}")["data"].items() if k != "name"}

    mini = data("mini")
    assert "small" in options("data")
    for preset, splits in (("small", {"train": 2000, "val": 400, "gen_test": 400}),
                           ("scale2k", {"train": 2000, "val": 50, "gen_test": 50})):
        d = data(preset)
        assert d.pop("splits") == splits
        assert d == {k: v for k, v in mini.items() if k != "splits"}, preset

@pytest.mark.parametrize("name", ["generate", "extract_features", "questions"])
def test_other_entry_point_configs_compose(name, tmp_path):
    for data in options("data") if name != "questions" else [None]:
        compose(name, tmp_path, *([f"data={data}"] if data else []))


def test_a_broken_config_fails(tmp_path):
    """The checks above can fail: a broken interpolation and a target that does not import."""
    bad = tmp_path / "configs"
    shutil.copytree(CONFIGS, bad)
    compose("train", tmp_path, "stage=parser", config_dir=bad)  # the copy itself is fine
    text = (bad / "stage" / "parser.yaml").read_text()
    (bad / "stage" / "parser.yaml").write_text(text.replace("max_epochs: 60", "max_epochs: ${model.epochs}"))
    with pytest.raises(Exception, match="epochs"):
        compose("train", tmp_path, "stage=parser", config_dir=bad)
    (bad / "stage" / "parser.yaml").write_text(text)
    model = (bad / "model" / "parser.yaml").read_text()
    (bad / "model" / "parser.yaml").write_text(model.replace("lit_parser.LitParser", "lit_parser.NoSuchParser"))
    with pytest.raises(Exception, match="NoSuchParser"):
        compose("train", tmp_path, "stage=parser", config_dir=bad)
