"""Fig. 5 as an experiment (nsman/pipelines/figure5.py): its options, the run folders keyed by their settings,
the aggregation over seeds, the plots, the per-panel multirun configs (joblib / Slurm composed, Slurm not run),
and (slow) the left panel end to end on a tiny generated dataset, cached on the second call."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from nsman.checkpoint import ConfigError
from nsman.pipelines import figure5
from nsman.pipelines.train import compose_stage
from tests.compose import ROOT, compose_config


# ---------------------------------------------------------------------------------- options
@pytest.mark.parametrize("options, key", [
    ({"budget": "huge"}, "budget"),
    ({"panels": "left,top"}, "panels"),
    ({"panels": ""}, "panels"),
    ({"seeds": "0,abc"}, "seeds"),
    ({"seeds": "-1"}, "seeds"),
    ({"seeds": "0,0", "budget": "full"}, "seeds"),
    ({"seeds": "0,1"}, "seeds"),  # quick runs one seed
    ({"retrain": "maybe"}, "retrain"),
    ({"jobs": "0"}, "jobs"),
    ({"data": "nosuch"}, "data"),
    ({"points": "10,x"}, "points"),
    ({"panels": "left", "curves": "NS-MAN"}, "curves"),
    ({"tabel": "2"}, "tabel"),
])
def test_a_bad_option_is_one_config_error_naming_it(options, key):
    with pytest.raises(ConfigError) as e:
        figure5.parse_options(options)
    msg = str(e.value)
    assert key in msg and "\n" not in msg
    if key == "budget":
        assert "quick | standard | full" in msg
    if key == "panels":
        assert "left, middle, right" in msg
    if key == "tabel":
        assert "allowed" in msg and "budget" in msg


def test_options_default_to_the_quick_budget_and_every_panel():
    o = figure5.parse_options({"data": "mini"})
    assert (o.budget, o.panels, o.seeds, o.retrain, o.train) == ("quick", ["left", "middle", "right"], None, False, True)
    assert figure5.parse_options({"budget": "standard", "seeds": "0,1"}).seeds == [0, 1]
    o = figure5.parse_options({"budget": "full", "seeds": "2,0,1", "panels": "right,left", "retrain": "true"})
    assert o.seeds == [2, 0, 1] and o.panels == ["left", "right"] and o.retrain


def test_every_panel_has_both_budgets_within_their_limits():
    for panel in figure5.PANELS:
        spec = figure5.panel_spec(panel)
        quick, full = spec["budgets"]["quick"], spec["budgets"]["full"]
        assert len(quick["seeds"]) == 1 and len(quick["points"]) <= 3
        standard = spec["budgets"]["standard"]  # quick's points and settings with three seeds
        assert standard["seeds"] == [0, 1, 2]
        assert {k: v for k, v in standard.items() if k not in ("seeds", "eval_questions")} == \
            {k: v for k, v in quick.items() if k not in ("seeds", "eval_questions")}
        assert len(full["seeds"]) >= 3 and len(full["points"]) > len(quick["points"]) - 1
    assert figure5.panel_spec("left")["budgets"]["full"]["points"] == [50, 100, 200, 500, 1000, 2000]
    middle = figure5.panel_spec("middle")["budgets"]["full"]
    assert middle["points"] == [60, 120, 180, 300, 500] and middle["curves"] == [2000, 10000, None]
    assert figure5.panel_spec("right")["budgets"]["full"]["programs"] == 500


# ---------------------------------------------------------------------------------- run keys
def test_run_key_is_the_sorted_overrides_hash():
    a = figure5.run_key("tagger", ["data=mini", "seed=0", "datamodule.n_samples=50"])
    assert a == figure5.run_key("tagger", ["datamodule.n_samples=50", "seed=0", "data=mini"])
    assert a.startswith("tagger-") and len(a) == len("tagger-") + 10
    assert a != figure5.run_key("tagger", ["data=mini", "seed=1", "datamodule.n_samples=50"])
    assert a != figure5.run_key("tagger", ["data=mini", "seed=0", "datamodule.n_samples=100"])
    assert a != figure5.run_key("parser", ["data=mini", "seed=0", "datamodule.n_samples=50"])


def test_shared_runs_have_one_folder_and_chains_name_their_parser(tmp_path):
    """The middle panel's parser at 300 programs is the quick right panel's (one folder); REINFORCE names it."""
    ctx = figure5.Context(tmp_path, "mini", "quick")
    mid, right = figure5.panel_spec("middle"), figure5.panel_spec("right")
    p_mid = figure5._parser_run(ctx, mid, mid["budgets"]["quick"], 300, 0)
    p_right = figure5._parser_run(ctx, right, {"parser": []}, right["budgets"]["quick"]["programs"], 0)
    assert p_mid.key == p_right.key and p_mid.dir(ctx) == tmp_path / "checkpoints" / "mini" / "sweeps" / p_mid.key
    rl = figure5._nsman_chain(ctx, p_mid, 2000, 0, [], "x")
    assert f"model.parser_ckpt=${{paths.root_dir}}/checkpoints/${{data.name}}/sweeps/{p_mid.key}/parser.ckpt" in rl.overrides
    assert rl.key != figure5._nsman_chain(ctx, p_mid, None, 0, [], "x").key
    assert "datamodule.n_samples=null" in figure5._nsman_chain(ctx, p_mid, None, 0, [], "x").overrides


# ---------------------------------------------------------------------------------- aggregation and plots
def synthetic_points() -> list[dict]:
    pts = []
    for seed, (a, b) in enumerate([(60.0, 80.0), (62.0, 84.0), (64.0, 82.0)]):
        pts += [{"panel": "middle", "curve": "REINFORCE: 2,000 QA pairs", "x": 60, "seed": seed, "value": a},
                {"panel": "middle", "curve": "REINFORCE: 2,000 QA pairs", "x": 300, "seed": seed, "value": b}]
    pts += [{"panel": "left", "curve": "MiniLM (val)", "x": 50, "seed": 0, "value": 90.0},
            {"panel": "left", "curve": "MiniLM (val)", "x": 50, "seed": 1, "value": None},
            {"panel": "left", "curve": "MiniLM (gen_test)", "x": 50, "seed": 0, "value": 70.0},
            {"panel": "right", "curve": "CNN-LSTM-SAN", "x": 1000, "seed": 0, "value": None}]
    return pts


def test_aggregate_means_and_sample_std_over_seeds():
    t = figure5.aggregate(synthetic_points())
    lo, hi = t["middle"]["REINFORCE: 2,000 QA pairs"]
    assert (lo["n"], hi["n"]) == (60, 300)  # sorted by n
    assert lo["seeds"] == [0, 1, 2] and lo["mean"] == pytest.approx(62.0) and lo["std"] == pytest.approx(2.0)
    assert hi["mean"] == pytest.approx(82.0) and hi["std"] == pytest.approx(2.0)
    (one,) = t["left"]["MiniLM (val)"]
    assert one["values"] == [90.0] and one["std"] is None and one["missing_seeds"] == [1]
    (none,) = t["right"]["CNN-LSTM-SAN"]
    assert none["mean"] is None and none["missing_seeds"] == [0]


def test_outputs_write_every_point_and_non_trivial_pngs(tmp_path, capsys):
    import matplotlib.image as mpimg

    notes = {"left": ["distilBERT: not run, no weights"], "middle": [], "right": ["missing (1): CNN-LSTM-SAN at 1,000 (seed 0)"]}
    figure5.write_outputs(synthetic_points(), notes, tmp_path, "mini", "full", ["left", "middle", "right"])
    md = (tmp_path / "outputs" / "tables" / "figure5_mini.md").read_text()
    assert "| REINFORCE: 2,000 QA pairs | 300 | 3 | 82.0 | 2.0 | 0: 80.0, 1: 84.0, 2: 82.0 |" in md
    assert "missing seeds 1" in md and "distilBERT: not run" in md and "CNN-LSTM-SAN at 1,000" in md
    data = json.loads((tmp_path / "outputs" / "tables" / "figure5_mini.json").read_text())
    assert data["panels"]["middle"]["REINFORCE: 2,000 QA pairs"][0]["mean"] == pytest.approx(62.0)
    for name in ("figure5_left_mini", "figure5_middle_mini", "figure5_right_mini", "figure5_mini"):
        png = tmp_path / "outputs" / "figures" / f"{name}.png"
        assert png.stat().st_size > 10_000, name
        img = mpimg.imread(png)
        assert img.shape[0] > 300 and img[..., :3].std() > 0.05  # drawn, not blank
    wide = mpimg.imread(tmp_path / "outputs" / "figures" / "figure5_mini.png")
    assert wide.shape[1] > 2 * wide.shape[0]  # the three panels side by side


# ---------------------------------------------------------------------------------- multirun configs
def _sweep_jobs(panel: str) -> list[list[str]]:
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = OmegaConf.load(ROOT / "configs" / "experiment" / f"figure5_{panel}.yaml").hydra.sweeper.params
    sweep = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    (jobs,) = BasicSweeper.split_arguments(sweep, None)
    return jobs


@pytest.mark.parametrize("launcher, target", [
    ("joblib", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
    ("submitit_slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
])
@pytest.mark.parametrize("panel", figure5.PANELS)
def test_each_panel_is_a_multirun_whose_jobs_compose(panel, launcher, target, tmp_path):
    """``python train.py -m experiment=figure5_<panel> hydra/launcher=<launcher>``: the sweeper's jobs are the
    full budget's points x curves x seeds, each composes every stage of the experiment with its own checkpoint
    folder named by its overrides (Slurm is not run)."""
    from hydra.types import RunMode

    spec = figure5.panel_spec(panel)
    full = spec["budgets"]["full"]
    jobs = _sweep_jobs(panel)
    per_seed = len(full["points"]) * (2 if panel == "left" else len(full["curves"]) if panel == "middle" else 1)
    assert len(jobs) == per_seed * len(full["seeds"])
    dirs = set()
    for job in (jobs[0], jobs[-1]):
        cfg = compose_config("train", tmp_path, f"experiment=figure5_{panel}", f"hydra/launcher={launcher}",
                             "hydra.mode=MULTIRUN", "paths.ckpt_dir=${paths.output_dir}/checkpoints", *job, keep_hydra=True)
        assert cfg.hydra.mode == RunMode.MULTIRUN and cfg.hydra.launcher._target_ == target
        assert cfg.hydra.sweep.dir == str(tmp_path / "multirun" / f"figure5_{panel}" / "mini")
        subdir = cfg.hydra.sweep.subdir  # the job's folder: its swept values, so a rerun finds its checkpoints
        assert "seed=" in subdir and "paths." not in subdir and "experiment" not in subdir and "stage=" not in subdir
        dirs.add(subdir)
        ckpt_dir = str(tmp_path / "out" / "checkpoints")  # ${paths.output_dir}/checkpoints (output_dir: tmp/out here)
        values = dict(o.split("=", 1) for o in job if not o.startswith("paths."))
        for name in cfg.stages:
            stage = compose_stage(cfg, name)
            assert stage.paths.ckpt_dir == ckpt_dir and stage.seed == int(values["seed"])
            assert stage.stage_name == name
            if panel == "left":
                assert stage.datamodule.n_samples == int(values["datamodule.n_samples"])
                assert stage.model.arch == values["model.arch"]
            if panel == "middle" and name == "reinforce":
                assert stage.model.parser_ckpt == f"{ckpt_dir}/parser.ckpt"
                assert stage.model.tagger_ckpt == str(tmp_path / "checkpoints" / "mini" / "tagger.ckpt")
                want = values["stages.reinforce.datamodule.n_samples"]
                assert stage.datamodule.n_samples == (None if want == "null" else int(want))
            if panel == "right" and name in ("reinforce", "nsvqa_reinforce", "san", "rn", "film"):
                got = stage.datamodule.get("n_samples", stage.datamodule.get("n_questions"))
                assert got == (None if values["n_qa"] == "null" else int(values["n_qa"]))
    assert len(dirs) == 2


def test_multirun_points_are_the_full_budget():
    params = {p: OmegaConf.load(ROOT / "configs" / "experiment" / f"figure5_{p}.yaml").hydra.sweeper.params
              for p in figure5.PANELS}

    def ints(text):
        return [None if v == "null" else int(v) for v in str(text).split(",")]

    assert ints(params["left"]["datamodule.n_samples"]) == figure5.panel_spec("left")["budgets"]["full"]["points"]
    mid = figure5.panel_spec("middle")["budgets"]["full"]
    assert ints(params["middle"]["stages.parser.datamodule.n_samples"]) == mid["points"]
    assert ints(params["middle"]["stages.reinforce.datamodule.n_samples"]) == mid["curves"]
    assert ints(params["right"]["n_qa"]) == figure5.panel_spec("right")["budgets"]["full"]["points"]
    for p in figure5.PANELS:
        assert ints(params[p]["seed"]) == figure5.panel_spec(p)["budgets"]["full"]["seeds"]


# ---------------------------------------------------------------------------------- end to end, tiny
def _tiny_dataset(root: Path) -> Path:
    from nsman.questions.generate import generate_questions, sampled_scenes
    from nsman.scene.io import save_scene

    ds = root / "data" / "mini"
    for split, n in {"train": 8, "val": 3, "gen_test": 3}.items():
        for scene in sampled_scenes(n, split, seed=0):
            save_scene(scene, ds / "scenes" / split / scene.scene_id / "scene.json")
        generate_questions(ds / "scenes" / split, ds / "questions" / f"{split}.jsonl", per_scene=66, seed=0, split=split)
    return ds


def test_missing_dataset_is_named(tmp_path):
    from nsman.checkpoint import MissingInput

    with pytest.raises(MissingInput, match="generate_data.py data=mini"):
        figure5.run({"panels": "left"}, root=tmp_path)


def test_middle_panel_names_the_missing_grounders(tmp_path):
    from nsman.checkpoint import MissingInput

    _tiny_dataset(tmp_path)
    with pytest.raises(MissingInput, match="grounders.ckpt"):
        figure5.run({"panels": "middle"}, root=tmp_path)


@pytest.mark.slow
def test_left_panel_end_to_end_then_cached(tmp_path, capsys):
    """Two GRU tagger points on a tiny dataset: trained, evaluated, tabled and plotted; the second call trains
    only the new point and reuses the first; distilBERT (no local weights here) is named as skipped."""
    _tiny_dataset(tmp_path)
    opts = {"panels": "left", "curves": "GloVe GRU", "points": "20", "jobs": "2"}
    figure5.run(opts, root=tmp_path)
    out = capsys.readouterr().out
    assert "1 runs to train" in out and "GloVe GRU tagger, 20 tagged questions, seed 0" in out
    (run_dir,) = (tmp_path / "checkpoints" / "mini" / "sweeps").iterdir()
    info = json.loads((run_dir / "run.json").read_text())
    assert run_dir.name == figure5.run_key("tagger", info["overrides"]) and (run_dir / "tagger.ckpt").is_file()
    assert 0.0 <= info["metrics"]["val/f1"] <= 1.0 and "gen_test/f1" in info["metrics"]
    assert (tmp_path / "outputs" / "tables" / "logs" / "figure5_mini" / f"{run_dir.name}.log").is_file()
    table = json.loads((tmp_path / "outputs" / "tables" / "figure5_mini.json").read_text())
    (row,) = table["panels"]["left"]["GloVe GRU (val)"]
    assert row["n"] == 20 and row["mean"] == pytest.approx(100 * info["metrics"]["val/f1"])
    assert (tmp_path / "outputs" / "figures" / "figure5_left_mini.png").stat().st_size > 10_000

    no_distilbert = figure5.missing_text_model(figure5.panel_spec("left")["curves"]["distilBERT"]) is not None
    figure5.run({**opts, "points": "20,40", "curves": "GloVe GRU,distilBERT" if no_distilbert else "GloVe GRU"},
                root=tmp_path)
    out = capsys.readouterr().out
    assert "1 runs to train" in out and f"cached: GloVe GRU tagger, 20 tagged questions, seed 0 ({run_dir.name})" in out
    assert len(list((tmp_path / "checkpoints" / "mini" / "sweeps").iterdir())) == 2
    assert json.loads((run_dir / "run.json").read_text()) == info  # the first run untouched
    md = (tmp_path / "outputs" / "tables" / "figure5_mini.md").read_text()
    assert "| GloVe GRU (gen_test) | 40 | 1 |" in md and ("distilBERT: not run" in md or not no_distilbert)


def test_figure_key_of_reproduce_is_accepted():
    assert figure5.parse_options({"figure": "5", "budget": "full"}).budget == "full"
    with pytest.raises(ConfigError, match="figure must be 5"):
        figure5.parse_options({"figure": "4"})


def test_plot_only_keeps_the_other_panels_of_the_last_call(tmp_path, capsys):
    """train=false trains nothing: the left panel's points are missing (named), the middle panel's points of the
    last call at this budget stay in the table and the combined figure."""
    _tiny_dataset(tmp_path)
    tables = tmp_path / "outputs" / "tables"
    tables.mkdir(parents=True)
    old = [p for p in synthetic_points() if p["panel"] == "middle"]
    (tables / "figure5_mini.json").write_text(json.dumps({"budget": "quick", "points": old, "notes": {"middle": []}}))
    figure5.run({"panels": "left", "curves": "GloVe GRU", "points": "20", "train": "false"}, root=tmp_path)
    assert "runs to train" not in capsys.readouterr().out
    assert not (tmp_path / "checkpoints").exists()
    data = json.loads((tables / "figure5_mini.json").read_text())
    assert data["panels"]["middle"]["REINFORCE: 2,000 QA pairs"][1]["mean"] == pytest.approx(82.0)
    assert data["panels"]["left"]["GloVe GRU (val)"][0]["mean"] is None
    md = (tables / "figure5_mini.md").read_text()
    assert "missing (2): GloVe GRU (gen_test) at 20 (seed 0); GloVe GRU (val) at 20 (seed 0)" in md
    assert (tmp_path / "outputs" / "figures" / "figure5_middle_mini.png").is_file()


def test_a_run_or_evaluation_of_another_dataset_is_redone(tmp_path):
    """The dataset's manifest is part of a run's identity: regenerating the dataset with other questions makes
    every run train again and every cached evaluation stale; the same manifest bytes reuse them."""
    ctx = figure5.Context(tmp_path, "mini", "quick")
    ctx.dataset.mkdir(parents=True)
    (ctx.dataset / "manifest.json").write_text('{"sha256": {"questions/train.jsonl": "aa"}}\n')
    run = figure5.Run("tagger", ("data=mini", "seed=0"), what="a tagger")
    run.dir(ctx).mkdir(parents=True)
    (run.dir(ctx) / "tagger.ckpt").write_bytes(b"weights")
    log = tmp_path / "run.log"
    log.write_text("final metrics: val/f1=0.5\n")
    settings = {"module": {"arch": "gru"}, "datamodule": {"n_samples": 20}, "trainer": {"max_epochs": 1}, "seed": 0}
    figure5.record_run(run, ctx, log, 1.0, settings)
    assert figure5.why_train(run, ctx, settings) is None
    (ctx.dataset / "manifest.json").write_text('{"sha256": {"questions/train.jsonl": "aa"}}\n')  # same bytes
    assert figure5.why_train(run, ctx, settings) is None
    (ctx.dataset / "manifest.json").write_text('{"sha256": {"questions/train.jsonl": "bb"}}\n')  # new questions
    assert "the dataset changed" in figure5.why_train(run, ctx, settings)
    assert "manifest.json" in figure5.why_train(run, ctx, settings)
