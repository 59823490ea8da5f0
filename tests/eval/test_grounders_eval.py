"""eval.py task=grounders on the tiny synthetic dataset: tables print, numbers are consistent."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict

from nsman.pipelines.evaluate import run
from tests.models.grounding_fixture import trained_tiny

ROOT = Path(__file__).resolve().parents[2]


def test_grounders_eval_reports_perception_and_program_accuracy(capsys):
    ckpt, data, metrics = trained_tiny()
    with initialize_config_dir(str(ROOT / "configs"), version_base="1.3"):
        cfg = compose("eval", overrides=["task=grounders", f"task.grounders_ckpt={ckpt}"], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.root_dir = str(data.parent)
        cfg.paths.dataset_dir = str(data)
        cfg.paths.output_dir = str(data.parent / "eval")
        del cfg["hydra"]
    out = run(cfg)
    text = capsys.readouterr().out
    assert "| top-1 accuracy (%) |" in text and "| symbolic |" in text and "| neural |" in text
    assert out["segmentation"] == "gt" and out["split"] == "val"
    # the same numbers as the stage's validation metrics (same split, same model)
    for a in ("color", "material", "category"):
        assert abs(out["perception"][f"acc_{a}"] - metrics[f"val/acc_{a}"]) < 1e-6
    progs = out["programs"]
    assert progs["symbolic"]["all"] == 100.0  # the gold answers are the symbolic executor's
    assert 50.0 <= progs["neural"]["all"] <= 100.0
    assert set(progs) == {"symbolic", "neural", "neural (Table-1 filter, no floor)"}
