"""scripts/scale_estimate.py: the demo's step times scaled by the counts that drive them."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys

import pytest

from tests.compose import ROOT

spec = importlib.util.spec_from_file_location("scale_estimate_script", ROOT / "scripts" / "scale_estimate.py")
se = importlib.util.module_from_spec(spec)
sys.modules["scale_estimate_script"] = se
spec.loader.exec_module(se)

STEPS = {"generate": 60.0, "features": 30.0, "tagger": 80.0, "grounders": 200.0, "parser": 150.0,
         "reinforce": 600.0, "eval val": 50.0, "eval gen_test": 60.0, "manip pairs": 20.0,
         "parser_manip": 40.0, "eval freeform": 30.0}


def _checkout(tmp_path, steps=STEPS):
    shutil.copytree(ROOT / "configs" / "data", tmp_path / "configs" / "data")
    ds = tmp_path / "data" / "mini"
    (ds / "questions").mkdir(parents=True)
    (ds / "meta.json").write_text(json.dumps({"splits": {"train": 200, "val": 50, "gen_test": 50}}))
    for split, n in (("train", 13000), ("val", 3300), ("gen_test", 3300)):
        (ds / "questions" / f"{split}.jsonl").write_text("{}\n" * n)
    t = tmp_path / "outputs" / "demo" / "times.json"
    t.parent.mkdir(parents=True)
    t.write_text(json.dumps({"data": "mini", "seed": 0, "jobs": 2, "steps": steps, "total": 1000.0}))
    return tmp_path


def test_steps_scale_by_their_driver(tmp_path):
    r = se.run(["to=small,synhots"], root=_checkout(tmp_path))
    small, full = r["targets"]["small"], r["targets"]["synhots"]
    assert small["sizes"]["scenes"] == {"train": 2000, "val": 400, "gen_test": 400}
    assert small["sizes"]["questions"]["train"] == 130000  # 65 per scene, as measured
    assert small["steps"]["generate"] == pytest.approx(60.0 * 2800 / 300)
    assert small["steps"]["grounders"] == pytest.approx(200.0 * 2400 / 250)
    assert small["steps"]["reinforce"] == pytest.approx(600.0 * 10)
    assert small["steps"]["eval val"] == pytest.approx(50.0 * 8)
    assert full["steps"]["reinforce"] == pytest.approx(600.0 * 40)
    assert full["steps"]["parser_manip"] == 40.0  # fixed-size stages do not grow
    assert full["sum"] == pytest.approx(sum(full["steps"].values()))
    # the demo's graph: generate -> features -> grounders -> reinforce -> parser_manip -> eval freeform
    cp = r["measured"]["critical_path"]
    assert cp == pytest.approx(60 + 30 + 200 + 600 + 40 + 30)
    assert cp < r["measured"]["sum"]
    md = (tmp_path / "outputs" / "tables" / "scale_estimate_mini.md").read_text()
    assert "| reinforce | 10.0 min | 10.0 | 1.7 h | 40.0 | 6.7 h |" in md


def test_reads_the_demo_printed_table_and_names_skipped_steps(tmp_path):
    root = _checkout(tmp_path)
    log = root / "demo.log"
    names = list(STEPS)
    vals = [0 if n == "generate" else int(v) for n, v in STEPS.items()]
    log.write_text("NS-MAN demo on data=mini, seed 1 (checkpoints checkpoints/mini/seed1): ...\n\n"
                   "## Wall time per step (s; 0 = skipped)\n\n"
                   "| " + " | ".join(names) + " | total |\n|" + "---:|" * (len(names) + 1) + "\n"
                   "| " + " | ".join(map(str, vals)) + " | 999 |\n")
    r = se.run([f"times={log}", "to=small"], root=root)
    assert r["skipped"] == ["generate"] and "generate" not in r["targets"]["small"]["steps"]
    assert r["measured"]["total"] == 999.0
    assert "Skipped in the measured run" in (root / "outputs" / "tables" / "scale_estimate_mini.md").read_text()


def test_bad_inputs_are_named(tmp_path):
    root = _checkout(tmp_path)
    with pytest.raises(se.ConfigError, match="to=huge"):
        se.run(["to=huge"], root=root)
    with pytest.raises(se.ConfigError, match="usage"):
        se.run(["data=mini"], root=root)
    with pytest.raises(se.MissingInput, match="no such file"):
        se.run(["times=nope.json"], root=root)
    (root / "bad.json").write_text("{}")
    with pytest.raises(se.MissingInput, match="'data' and 'steps'"):
        se.run([f"times={root / 'bad.json'}"], root=root)
    (root / "data" / "mini" / "questions" / "val.jsonl").unlink()
    with pytest.raises(se.MissingInput, match="split 'val' missing"):
        se.run([], root=root)
