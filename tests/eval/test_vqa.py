"""``eval.py task=vqa``: accuracy by Table-2 column / Table-4 kind, clear errors for missing inputs, and
(slow) the whole curriculum on a tiny generated dataset: grounders, tagger, parser, REINFORCE, then
the full-pipeline evaluation with both gen-test ablations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from nsman.eval.question_types import TABLE2_COLUMNS, TABLE4_COLUMNS
from nsman.eval.vqa import tally
from tests.compose import compose_config

ROOT = Path(__file__).resolve().parents[2]


def _compose(name: str, root: Path, dataset: Path, *overrides: str):
    return compose_config(name, root, *(["logger=none"] if name == "train" else []), *overrides, dataset=dataset)


def test_tally_counts_columns_and_heldout_kinds():
    recs = [
        {"task": "count", "split_kind": []},
        {"task": "count", "split_kind": ["color"]},
        {"task": "grasp", "split_kind": ["color", "open"]},
        {"task": "ref", "split_kind": []},
    ]
    t = tally(recs, [True, False, True, False])
    assert t["table2"]["Count"] == 50.0 and t["table2"]["REF"] == 50.0 and t["table2"]["Overall"] == 50.0
    assert np.isnan(t["table2"]["Exist"])
    assert t["table4"]["color"] == 50.0 and t["table4"]["open"] == 100.0 and np.isnan(t["table4"]["material"])
    assert set(t["table2"]) == {*TABLE2_COLUMNS, "Overall"} and set(t["table4"]) == {*TABLE4_COLUMNS, "Overall"}


def test_missing_checkpoint_is_a_clear_message(tmp_path, capsys):
    from nsman.pipelines.evaluate import run

    cfg = _compose("eval", tmp_path, tmp_path / "data" / "mini", "task=vqa")
    with pytest.raises(SystemExit) as e:
        run(cfg)
    assert e.value.code == 2
    out = capsys.readouterr().err
    assert "grounders_ckpt" in out and "python train.py stage=grounders" in out


# ---------------------------------------------------------------------- the whole curriculum, tiny
def _tiny_dataset(root: Path) -> Path:
    from nsman.questions.generate import sampled_scenes
    from nsman.scene.io import save_scene
    from tests.models.grounding_fixture import write_synthetic_split

    rng = np.random.default_rng(0)
    for split, n in {"train": 10, "val": 3, "gen_test": 3}.items():
        scenes = list(sampled_scenes(n, split, seed=0))
        for scene in scenes:
            save_scene(scene, root / "scenes" / split / scene.scene_id / "scene.json")
        write_synthetic_split(root, split, scenes, rng)
    return root


@pytest.fixture(scope="module")
def curriculum(tmp_path_factory):
    from nsman.pipelines.train import run as train

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("run")
    data = _tiny_dataset(root / "data" / "tiny")
    out = {}
    out["grounders"] = train(_compose("train", root, data, "stage=grounders", "datamodule.encoder=synthetic", "datamodule.segmentation=gt",
                                      "model.text_model=hashing", "trainer.max_epochs=10"))
    out["tagger"] = train(_compose("train", root, data, "stage=tagger", "model.arch=gru", "datamodule.n_samples=200",
                                   "trainer.max_epochs=8", "datamodule.manip_pairs=0"))
    out["parser"] = train(_compose("train", root, data, "stage=parser", "datamodule.n_samples=300", "trainer.max_epochs=15",
                                   "model.hidden=96", "model.embed=48"))
    out["reinforce"] = train(_compose("train", root, data, "stage=reinforce", "datamodule.n_samples=64",
                                      "datamodule.n_eval=40", "trainer.max_epochs=1", "datamodule.batch_size=16"))
    return root, data, out


@pytest.mark.slow
def test_reinforce_stage_writes_a_drop_in_parser_checkpoint(curriculum):
    from nsman.checkpoint import load_module
    from nsman.models.lit_reinforce import LitReinforce
    from nsman.models.parser import Parser

    root, _, out = curriculum
    m = out["reinforce"]["metrics"]
    assert 0.0 <= m["val/acc"] <= 1.0 and "val/acc_before" in m
    # keep_best: the kept weights' accuracy is the best of the start and every epoch (val/acc is the last epoch's)
    assert m["val/acc_kept"] >= max(m["val/acc_before"], m["val/acc"])
    ckpt = Path(out["reinforce"]["checkpoint"])
    assert ckpt == root / "checkpoints" / "mini" / "reinforce.ckpt"
    module = load_module(ckpt)  # rebuilt alone: the parser's config travels inside
    assert isinstance(module, LitReinforce) and "parser_module" in module.run_config["module"]
    # the program prior travels too: the parser stage's examples, the reinforce stage adds none
    parser_ckpt = load_module(root / "checkpoints" / "mini" / "parser.ckpt")
    assert module.run_config["module"]["parser_module"]["exemplars"] == parser_ckpt.hparams.exemplars
    assert module.parser.prior is not None and len(module.parser.prior) == len(parser_ckpt.hparams.exemplars)
    parsed = Parser(None, module).parse("How many red things are there?", tags=["O", "O", "B-COL", "O", "O", "O", "O"])
    assert parsed.program is not None or parsed.error


@pytest.mark.slow
def test_eval_vqa_full_pipeline_and_ablations(curriculum, capsys):
    from nsman.pipelines.evaluate import run

    root, data, _ = curriculum
    val = run(_compose("eval", root, data, "task=vqa", "split=val"))
    text = capsys.readouterr().out
    assert "| NS-MAN (full neural) |" in text and "| GT perception |" in text and "Compare Attribute" in text
    assert 0.0 <= val["table2"]["Overall"] <= 100.0 and val["n"] > 0
    assert 0.0 < val["tagger_f1"] <= 100.0 and "tagger entity F1" in text
    gen = run(_compose("eval", root, data, "task=vqa", "split=gen_test"))
    text = capsys.readouterr().out
    assert "Table 4" in text and "| GT perception + GT tags |" in text
    assert set(gen["table4"]) == {*TABLE4_COLUMNS, "Overall"}
    assert 0.0 <= gen["gt_perception_gt_tags"]["table4"]["Overall"] <= 100.0
    # GT perception runs the same parsed programs on ground truth: on synthetic one-hot features the
    # grounders cannot beat the symbolic backend
    assert gen["gt_perception"]["table2"]["Overall"] >= gen["table2"]["Overall"] - 10.0
    # a reading setting out of range: one line naming it, no traceback
    with pytest.raises(SystemExit) as e:
        run(_compose("eval", root, data, "task=vqa", "split=val", "task.unseen=guess"))
    assert e.value.code == 2 and "task.unseen must be one of snap, embed, got 'guess'" in capsys.readouterr().err
