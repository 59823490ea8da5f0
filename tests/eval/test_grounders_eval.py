"""eval.py task=grounders on the tiny synthetic dataset: tables print, numbers are consistent."""

from __future__ import annotations

from pathlib import Path

from nsman.pipelines.evaluate import run
from tests.compose import compose_config
from tests.models.grounding_fixture import trained_tiny

ROOT = Path(__file__).resolve().parents[2]


def test_grounders_eval_reports_perception_and_program_accuracy(capsys):
    ckpt, data, metrics = trained_tiny()
    cfg = compose_config("eval", data.parent, "task=grounders", f"task.grounders_ckpt={ckpt}", dataset=data,
                         output_dir=data.parent / "eval")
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
    assert set(progs) == {"symbolic", "neural", "neural (margin filter + floor)", "neural (Table-1 filter, no floor)"}
    # the default competitive filter is at least as good as the margin rule with its floor on this data
    assert progs["neural"]["all"] >= progs["neural (margin filter + floor)"]["all"] - 2.0
