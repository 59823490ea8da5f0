"""scripts/seed_summary.py: mean / spread over the seeds' evaluation files, missing seeds named."""

from __future__ import annotations

import importlib.util
import json
import sys

import pytest

from nsman.checkpoint import ConfigError, MissingInput
from tests.compose import ROOT

spec = importlib.util.spec_from_file_location("seed_summary_script", ROOT / "scripts" / "seed_summary.py")
seed_summary = importlib.util.module_from_spec(spec)
sys.modules["seed_summary_script"] = seed_summary
spec.loader.exec_module(seed_summary)


def _write(root, seed, split, d):
    p = seed_summary.result_path(seed, split, root)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps({"data": "mini", **d}))


def _val(overall, gt):
    return {"table2": {"REF": overall + 1, "Overall": overall}, "gt_perception": {"table2": {"Overall": gt}}}


def _gen(overall, colour):
    return {"table2": {"Overall": overall}, "table4": {"Color": colour, "Overall": overall},
            "gt_perception": {"table4": {"Overall": 90.0}}, "gt_perception_gt_tags": {"table4": {"Overall": 98.0}}}


def test_mean_and_spread_over_the_seeds_found(tmp_path):
    _write(tmp_path, 0, "val", _val(94.0, 99.0))
    _write(tmp_path, 0, "gen_test", _gen(70.0, 40.0))
    _write(tmp_path, 1, "val", _val(92.0, 99.0))
    _write(tmp_path, 1, "gen_test", {**_gen(60.0, 50.0), "tagger_f1": 91.5})
    _write(tmp_path, 0, "freeform", {"overall": {"gt_perception": 40.0, "full_pipeline": 50.0}})
    _write(tmp_path, 1, "holdout", {"overall": {"gt_perception": 45.0, "full_pipeline": 55.0}})  # optional file
    (tmp_path / "outputs" / "demo" / "tagger.log").write_text(
        "noise\nfinal metrics: gen_test/f1=0.9455, train/loss=0.07, val/f1=0.9962\n")
    rows = seed_summary.run(["data=mini", "seeds=0,1,2"], root=tmp_path)
    # seed 0: from its tagger.log (its eval file predates tagger_f1); seed 1: the evaluation's own F1
    assert rows["tagger F1 gen_test"]["per_seed"] == {0: pytest.approx(94.55), 1: 91.5}
    assert rows["tagger F1 val"]["per_seed"] == {0: pytest.approx(99.62), 1: None}
    assert rows["free-form Overall, full pipeline"]["per_seed"] == {0: 50.0, 1: None}
    assert rows["free-form hold-out Overall, full pipeline"]["per_seed"] == {0: None, 1: 55.0}
    assert rows["val Overall"]["mean"] == pytest.approx(93.0)
    assert rows["val Overall"]["std"] == pytest.approx(2 ** 0.5)  # sample std of 94, 92
    assert rows["gen_test Color"]["min"] == 40.0 and rows["gen_test Color"]["max"] == 50.0
    assert rows["free-form Overall, full pipeline"]["std"] is None  # one seed: no sample std, printed as -
    assert rows["gen_test Overall, GT perception + GT tags"]["mean"] == 98.0
    md = (tmp_path / "outputs" / "tables" / "seeds_mini.md").read_text()
    assert "python scripts/demo.py --seed 2" in md  # the missing seed, with the command that makes it
    assert "| free-form Overall, full pipeline | 50.0 | - | 50.0 | - | 50.0 | 50.0 |" in md
    out = json.loads((tmp_path / "outputs" / "tables" / "seeds_mini.json").read_text())
    assert out["seeds"] == [0, 1]


def test_no_seed_found_and_bad_arguments_are_named(tmp_path):
    with pytest.raises(MissingInput, match="no seed's evaluation found"):
        seed_summary.run(["seeds=3"], root=tmp_path)
    with pytest.raises(ConfigError, match="seeds='a,b'"):
        seed_summary.run(["seeds=a,b"], root=tmp_path)
    with pytest.raises(ConfigError, match="usage"):
        seed_summary.run(["split=val"], root=tmp_path)


def test_a_corrupt_file_names_itself_and_the_rerun(tmp_path):
    p = seed_summary.result_path(0, "val", tmp_path)
    p.parent.mkdir(parents=True)
    p.write_text("{not json")
    with pytest.raises(MissingInput, match="eval_val.json: not JSON.*--rerun 'eval val'"):
        seed_summary.run(["seeds=0"], root=tmp_path)


def test_another_results_folder_and_table_name(tmp_path):
    p = seed_summary.result_path(1, "val", tmp_path, "outputs/eval/setting")
    p.parent.mkdir(parents=True)
    p.write_text(json.dumps({"data": "mini", **_val(91.0, 97.0)}))
    rows = seed_summary.run(["seeds=0,1", "results=outputs/eval/setting", "name=seeds_setting"], root=tmp_path)
    assert rows["val Overall"]["per_seed"] == {1: 91.0}
    md = (tmp_path / "outputs" / "tables" / "seeds_setting.md").read_text()
    assert "(outputs/eval/setting)" in md and "outputs/eval/setting/eval_val.json" in md  # seed 0 missing, named
    assert not (tmp_path / "outputs" / "tables" / "seeds_mini.md").exists()
    with pytest.raises(MissingInput, match="results=nowhere"):
        seed_summary.run(["results=nowhere"], root=tmp_path)
