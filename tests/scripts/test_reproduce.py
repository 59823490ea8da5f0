"""scripts/reproduce.py's table logic (no training): the closed Overall, the Markdown rows, the options."""

from __future__ import annotations

import importlib.util
import json
import math

import pytest

from nsman.checkpoint import ConfigError
from tests.compose import ROOT

spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts" / "reproduce.py")
reproduce = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reproduce)
FIXTURE = ROOT / "tests" / "fixtures" / "hots" / "HOTS_v1"  # the released layout (tests/data/test_hots.py)


def test_closed_overall_weights_columns_by_their_questions():
    t2 = {"Count": 50.0, "Exist": 100.0, "Compare Number": 0.0, "Compare Attribute": 0.0, "Query": 0.0, "REF": 10.0}
    counts = {"Count": 2, "Exist": 1, "Compare Number": 1, "Compare Attribute": 0, "Query": 0, "REF": 5}
    assert reproduce.closed_overall(t2, counts) == pytest.approx(100 * 2 / 4)
    assert reproduce.closed_overall({**t2, "Count": float("nan")}, counts) is None


def test_markdown_rows_name_checkpoints_and_dash_missing_columns():
    row = {"name": "CNN-LSTM-SAN", "checkpoint": "checkpoints/mini/san.ckpt", "overall_closed": 40.0,
           "table2": {"Count": 32.9, "Exist": 58.4, "Compare Number": 52.7, "Compare Attribute": 55.0, "Query": 25.7,
                      "REF": None, "Overall": 40.0},
           "table4": {}, "train_seconds": 1126.4, "train_note": ""}
    md = reproduce.markdown(2, "mini", [row])
    assert "| CNN-LSTM-SAN | 32.9 | 58.4 | 52.7 | 55.0 | 25.7 | - | 40.0 | 40.0 | 18.8 min | checkpoints/mini/san.ckpt |" in md
    assert "| CNN-LSTM-RN | 86.3 | 93.7 | 87.05 |" in md  # the paper block, as printed in the paper
    assert math.isclose(reproduce.PAPER_TABLE2["NS-MAN (ours)"][-1], 96.9)


def test_table8_markdown_fills_the_ocid_cells_a_row_computed():
    rows = [{"name": "NS-MAN (full pipeline)", "checkpoint": "c", "train_seconds": None, "values": {"val": 90.0, "gen_test": 80.0}},
            {"name": "- / CLIP (GT masks)", "checkpoint": "w", "train_seconds": None,
             "values": {"val": 30.0, "gen_test": 31.0, "ocid_val": 25.0, "ocid_test": 20.5}}]
    md = reproduce.ref_markdown(8, "mini", rows, {"val": 10, "gen_test": 9}, ["a note"])
    assert "| NS-MAN (full pipeline) | 90.0 | 80.0 | n/c | n/c |" in md
    assert "| - / CLIP (GT masks) | 30.0 | 31.0 | 25.0 | 20.5 |" in md and "OCID-VLG: the rows that need no model" in md
    assert "OCID-VLG is not used" in reproduce.ref_markdown(8, "mini", rows[:1], {"val": 10, "gen_test": 9}, [])


def test_table3_markdown_over_seeds_and_the_seed_list():
    from nsman.pipelines.table3 import over_seeds
    from tests.pipelines.test_table3 import _result

    res = over_seeds([_result(s, [100.0, 80 + 4 * s, 60, 70, 80, 90, 90], [90.0] * 7) for s in (0, 1, 2)])
    md = reproduce.table3_markdown("hots_sim", res)
    assert "seeds 0, 1, 2: mean ± sample std" in md and "| VG-no-pretrain | - | 84.0 ± 4.0 | 50.0 ± 0.0 |" in md
    for bad in ("0,0", "0,x", "-1"):
        with pytest.raises(ConfigError, match=f"seed='{bad}': expected a non-negative integer or a comma list"):
            reproduce.run_table3({**reproduce.COMMON, **reproduce.OPTIONS["3"], "table": "3", "data": "hots_sim", "seed": bad})


def test_unknown_option_is_refused():
    with pytest.raises(ConfigError, match="usage"):
        reproduce.parse_args(["tabel=2"])
    assert reproduce.parse_args(["table=4", "retrain=nsvqa_reinforce"])["retrain"] == "nsvqa_reinforce"


# ---------------------------------------------------------------------- every table / figure a target (issue 15)
@pytest.mark.parametrize("argv, message", [
    (["table=1"], "table='1': expected one of 2, 3, 4, 5, 6, 7, 8, 9"),
    (["figure=4"], "figure='4': expected 5"),
    (["table=2", "figure=5"], "give one target"),
    (["data=bogus"], "data='bogus': expected one of hots, hots_sim, mini, "),
    (["table=5", "trials=0"], "trials='0': expected a positive integer"),
    (["table=6", "seed=-1"], "seed='-1': expected a non-negative integer"),
    (["table=6", "oracle=gt"], "oracle='gt': expected one of none, parse, grounding"),
    (["table=5", "grasp=best"], "grasp='best': expected one of clearance, single"),
    (["table=5", "rerun=yes"], "rerun='yes': expected one of true, false"),
    (["table=2", "trials=3"], "table=2 takes data, out_dir, retrain, n_questions, models"),
    (["table=5", "models=nsman"], "table=5 takes data, out_dir, trials, seed, oracle, grasp, rerun"),
    (["table=3", "ocid_vlg_root=/x"], "table=3 takes data, out_dir, hots_root"),
    (["table=7", "models=san"], "models: unknown san for table=7 (known: nsvqa, nsman)"),
    (["table=8", "n_questions=0"], "n_questions='0': expected a positive integer"),
])
def test_bad_option_of_a_target_is_one_line(argv, message):
    with pytest.raises(ConfigError) as e:
        reproduce.parse_args(argv)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_targets_take_their_options_and_defaults():
    a = reproduce.parse_args(["table=6", "trials=8", "oracle=grounding"])
    assert (a["table"], a["trials"], a["oracle"], a["seed"], a["data"]) == ("6", "8", "grounding", "0", "mini")
    assert reproduce.parse_args(["table=5"])["trials"] == "20"
    assert reproduce.parse_args(["table=9", "ocid_vlg_root=/d"])["ocid_vlg_root"] == "/d"
    f = reproduce.parse_args(["figure=5", "data=mini", "budget=quick"])
    assert f == {"figure": "5", "options": {"data": "mini", "budget": "quick"}}  # passed on as they are


def test_figure5_dispatches_to_its_pipeline_module(monkeypatch):
    import sys
    import types

    seen = []
    monkeypatch.setitem(sys.modules, "nsman.pipelines.figure5", types.SimpleNamespace(run=seen.append))
    reproduce.main(["figure=5", "data=mini", "budget=quick"])
    assert seen == [{"data": "mini", "budget": "quick"}]


def test_figure5_without_its_module_is_one_line_exit_2(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "nsman.pipelines.figure5", None)  # import fails as for a missing file
    with pytest.raises(SystemExit) as e:
        reproduce.main(["figure=5"])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip() == "error: figure=5: nsman/pipelines/figure5.py is not there yet; nothing to run"


def _run_exit_2(argv, capsys) -> tuple[str, str]:
    with pytest.raises(SystemExit) as e:
        reproduce.main(argv)
    assert e.value.code == 2
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1, err
    return out, err


def test_table3_names_what_is_missing(tmp_path, capsys):
    out, err = _run_exit_2(["table=3"], capsys)  # data=mini is not HOTS-like, and no hots_root
    assert "table 3: nothing can be computed here" in err and "hots_root=/path/to/HOTS_v1" in err
    assert "hots_root=/path/to/HOTS_v1 (real HOTS" in out and "SegmentationObject" in out and "HOTS-Reas." in out
    assert "| VG-pretrain (20) | 20 | 90.5 |" in out  # the paper block, reference only
    _, err = _run_exit_2(["table=3", f"hots_root={tmp_path}"], capsys)  # a root without HOTS's layout
    assert f"{tmp_path}: no HOTS tree here" in err
    _, err = _run_exit_2(["table=3", f"hots_root={FIXTURE}", "segmentation=depth"], capsys)
    assert "segmentation='depth' with hots_root: only gt" in err


def test_table3_on_a_bad_hots_root_names_every_bad_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "ROOT", tmp_path / "repo")
    scene = tmp_path / "scene"
    for sub in ("RGB", "InstanceSegmentation/SegmentationObject", "SemanticSegmentation/SegmentationClass"):
        (scene / sub).mkdir(parents=True)
    (scene / "RGB" / "kitchen_5_top_raw_0.png").write_bytes(b"")
    with pytest.raises(SystemExit) as e:
        reproduce.main(["table=3", f"hots_root={tmp_path}"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "class_names.txt: file: missing" in err and "kitchen_5_top_raw_0.png: image: cannot decode" in err
    assert not (tmp_path / "repo" / "data" / "hots").exists()  # checked before anything is written


def _train_in_process(root, calls: list):
    """A run_logged that runs ``train.py stage=grounders ...`` in this process (no interpreter start per row)."""
    from nsman.pipelines.train import run as train
    from tests.compose import compose_config

    def run(cmd, log):
        assert cmd[0] == "train.py", cmd
        calls.append(cmd)
        overrides = [a for a in cmd[1:] if not a.startswith(("paths.output_dir=", "logger=", "callbacks.progress="))]
        train(compose_config("train", root, "logger=none", *overrides))
        return 0.0

    return run


def test_table3_on_a_hots_root_imports_it_and_scores_cat_col_mat(tmp_path, monkeypatch, capsys):
    """table=3 hots_root=<the HOTS fixture>: imported into data/hots through nsman.data.hots, five fine-tune runs, seven
    rows with Cat / Col / Mat and no REF / VQA (HOTS has no questions). The "SynHOTS" grounders are trained here on the
    import itself (the fixture's objects, one epoch): the protocol is under test, not the numbers."""
    from nsman.data.hots_import import import_hots
    from nsman.pipelines.train import run as train
    from tests.compose import compose_config

    monkeypatch.setattr(reproduce, "ROOT", tmp_path)
    import_hots(FIXTURE, tmp_path / "pre" / "hots")
    train(compose_config("train", tmp_path, "logger=none", "stage=grounders", "data=hots", "trainer.max_epochs=1",
                         "datamodule.encoder=efficientnet_lite0", "datamodule.segmentation=gt", "datamodule.positives=labels",
                         "model.text_model=hashing", f"paths.ckpt_dir={tmp_path}/synhots", dataset=tmp_path / "pre" / "hots"))
    calls: list = []
    monkeypatch.setattr(reproduce, "run_logged", _train_in_process(tmp_path, calls))
    argv = ["table=3", f"hots_root={FIXTURE}", f"ckpt_dir={tmp_path}/synhots", "epochs=1"]
    reproduce.main(argv)
    out = capsys.readouterr().out
    js = json.loads((tmp_path / "outputs" / "tables" / "table3_hots.json").read_text())
    names = [r["name"] for r in js["rows"]]
    assert names == ["GT", "VG-no-pretrain", *(f"VG-pretrain ({k})" for k in ("0", "1", "5", "20", "full"))]
    assert js["n_questions"] == 0 and js["n_objects"] == 6 and js["n_scenes"] == 2  # the fixture's two test scenes
    for r in js["rows"]:
        assert r["REF"] is None and r["VQA"] is None and all(0.0 <= r[c] <= 100.0 for c in ("Cat", "Col", "Mat")), r
    assert len(list((tmp_path / "checkpoints" / "hots" / "table3").glob("grounders-*/grounders.ckpt"))) == 5
    md = (tmp_path / "outputs" / "tables" / "table3_hots.md").read_text()
    assert "| GT | - | 100.0 | 100.0 | 100.0 | - | - |" in md and "No questions (HOTS publishes none)" in md
    assert "importing " in out and "HOTS-Reas." in out
    assert len(calls) == 5 and "val (test): 2 scenes, 6 objects" in out
    reproduce.main(argv)  # imported and trained once: a rerun reuses both
    assert len(calls) == 5 and "val (test)" not in capsys.readouterr().out


OCID_RECORD = json.loads((ROOT / "tests" / "fixtures" / "ocid_vlg" / "refer" / "multiple" / "train_expressions.json")
                         .read_text())["data"][0]  # a record in the released format


def _ocid_root(tmp_path):
    base = tmp_path / "refer" / "novel-classes"
    base.mkdir(parents=True)
    for split, n in (("train", 3), ("val", 2), ("test", 1)):
        (base / f"{split}_expressions.json").write_text(json.dumps({"data": [{**OCID_RECORD, "question_index": i} for i in range(n)]}))
    return tmp_path


def test_table9_names_what_is_missing(tmp_path, monkeypatch, capsys):
    _, err = _run_exit_2(["table=9", "ocid_vlg_root=/nowhere"], capsys)
    assert "ocid_vlg_root=/nowhere: no /nowhere/refer/novel-classes/train_expressions.json" in err
    with monkeypatch.context() as m:  # data=mini (the default) without its dataset: the SynHOTS analogue generates it
        m.setattr(reproduce, "ROOT", tmp_path / "empty")
        cmds = _record_commands(m)
        with pytest.raises(_Stop):
            reproduce.main(["table=9"])
    assert cmds[0] == ["scripts/generate_data.py", "data=mini"] and cmds[-1][0] == "train.py"
    out = capsys.readouterr().out
    assert "set ocid_vlg_root=/path/to/OCID_VLG/OCID_Grasp" in out and "J@1 on OCID-VLG" in out
    _, err = _run_exit_2(["table=9", f"ocid_vlg_root={tmp_path}"], capsys)
    assert f"no {tmp_path}/refer/novel-classes/train_expressions.json" in err
    out, _ = _run_exit_2(["table=9", f"ocid_vlg_root={_ocid_root(tmp_path)}"], capsys)
    assert "(3 train, 2 val, 1 test expressions, read by nsman.data.ocid_vlg)" in out
    assert "NS-MAN / NS-VQA trained on OCID-VLG" in out and "program converter" in out


class _Stop(Exception):
    """Raised by the recording run_logged at the first training run: what came before is the preparation."""


def _record_commands(monkeypatch, stop_at: str = "train.py") -> list[list[str]]:
    """Replace reproduce.run_logged by a recorder that makes the files each command would write (a question
    file per split, an empty feature cache per split, the robot pairs) and stops at the first ``stop_at``."""
    cmds: list[list[str]] = []

    def fake(cmd, log):
        cmds.append(list(cmd))
        if cmd[0] == stop_at:
            raise _Stop(" ".join(cmd))
        opts = dict(a.split("=", 1) for a in cmd[1:] if "=" in a)
        ds = reproduce.ROOT / "data" / opts["data"]
        if cmd[0] == "scripts/generate_data.py":
            for split in reproduce.SPLITS:
                (ds / "questions").mkdir(parents=True, exist_ok=True)
                (ds / "questions" / f"{split}.jsonl").write_text("")
        elif cmd[0] == "scripts/extract_features.py":
            for split in opts["splits"].strip("[]").split(","):
                f = ds / "features" / f"{opts['encoder']}-{opts['segmentation']}" / f"{split}.pt"
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_bytes(b"")
        elif cmd[0] == "scripts/manip_pairs.py":
            (ds / "manip").mkdir(parents=True, exist_ok=True)
            (ds / "manip" / "train.jsonl").write_text("")
        return 0.0

    monkeypatch.setattr(reproduce, "run_logged", fake)
    return cmds


@pytest.mark.parametrize("table", ["7", "8"])
def test_tables_7_8_without_a_dataset_make_it_first(table, tmp_path, monkeypatch, capsys):
    """On a fresh clone (no data/, no checkpoints/) a table generates the dataset, extracts the detections the
    models train on, writes the robot pairs, then trains: each with the command a user would run."""
    monkeypatch.setattr(reproduce, "ROOT", tmp_path)
    cmds = _record_commands(monkeypatch)
    with pytest.raises(_Stop):
        reproduce.main([f"table={table}", *(["models=nsman"] if table == "7" else [])])
    assert cmds == [["scripts/generate_data.py", "data=mini"],
                    ["scripts/extract_features.py", "data=mini", "encoder=efficientnet_lite0", "segmentation=depth",
                     "splits=[train,val,gen_test]", "progress=false"],
                    ["scripts/manip_pairs.py", "data=mini"],
                    ["train.py", "experiment=table2_nsman", "data=mini", "callbacks.progress=null"]]
    out = capsys.readouterr().out
    assert "set ocid_vlg_root=/path/to/OCID_VLG/OCID_Grasp" in out
    assert ("gpt-4o" if table == "7" else "CLIP + SAM") in out
    assert "data/mini: not generated yet; generating it (configs/data/mini.yaml)" in out


def test_what_exists_is_not_made_again(tmp_path, monkeypatch):
    """A generated dataset with one feature cache missing: only that split is extracted, nothing generated."""
    monkeypatch.setattr(reproduce, "ROOT", tmp_path)
    cmds = _record_commands(monkeypatch)
    reproduce.ensure_dataset("mini", tmp_path / "logs", reproduce.DETECTIONS)
    cmds.clear()
    (tmp_path / "data" / "mini" / "features" / "efficientnet_lite0-depth" / "val.pt").unlink()
    reproduce.ensure_dataset("mini", tmp_path / "logs", reproduce.DETECTIONS)
    assert cmds == [["scripts/extract_features.py", "data=mini", "encoder=efficientnet_lite0", "segmentation=depth",
                     "splits=[val]", "progress=false"]]
    cmds.clear()
    reproduce.ensure_dataset("mini", tmp_path / "logs")  # no features asked for: nothing to do
    assert cmds == []


def test_table3_on_a_fresh_clone_makes_its_inputs(tmp_path, monkeypatch, capsys):
    """table=3 data=hots_sim from nothing: hots_sim generated and its GT-mask features extracted (fine-tune and test
    splits), then the SynHOTS models of ckpt_dir=checkpoints/mini trained on data=mini as Table 2 trains them."""
    monkeypatch.setattr(reproduce, "ROOT", tmp_path)
    cmds = _record_commands(monkeypatch)
    with pytest.raises(_Stop):
        reproduce.main(["table=3", "data=hots_sim"])
    assert cmds == [["scripts/generate_data.py", "data=hots_sim"],
                    ["scripts/extract_features.py", "data=hots_sim", "encoder=efficientnet_lite0", "segmentation=gt",
                     "splits=[train,val]", "progress=false"],
                    ["scripts/generate_data.py", "data=mini"],
                    ["scripts/extract_features.py", "data=mini", "encoder=efficientnet_lite0", "segmentation=depth",
                     "splits=[train,val,gen_test]", "progress=false"],
                    ["scripts/manip_pairs.py", "data=mini"],
                    ["train.py", "experiment=table2_nsman", "data=mini", "callbacks.progress=null"]]
    assert "checkpoints/mini: no SynHOTS grounders / tagger / reinforce checkpoints yet; training them on data=mini" \
        in capsys.readouterr().out
    cmds.clear()  # a ckpt_dir outside checkpoints/<preset>/ is not trained: its missing file is named
    _, err = _run_exit_2(["table=3", "data=hots_sim", f"ckpt_dir={tmp_path}/mine"], capsys)
    assert cmds == [] and f"{tmp_path}/mine/grounders.ckpt" in err


# ---------------------------------------------------------------------- Tables 5 / 6: the robot trials, tiny
def test_table6_runs_both_tasks_and_resumes(tmp_path, monkeypatch, capsys):
    """oracle=grounding (no model: the gold action on the robot's own detections), 2 trials per task."""
    import json

    monkeypatch.setattr(reproduce, "ROOT", tmp_path)
    out = tmp_path / "tables"
    reproduce.main(["table=6", "trials=2", "oracle=grounding", f"out_dir={out}"])
    text = capsys.readouterr().out
    assert text.count("table 6: 2 ") == 2 and "[2/2]" in text
    md = (out / "table6_mini.md").read_text()
    assert "pick_and_place #Trials" in md and "sort Succ.Rate" in md and "2 requested per task" in md
    assert "| total |  | 100 | 98.0 | 85.0 | 96.0 | 82.0 |" in md  # the paper block
    js = json.loads((out / "table6_mini.json").read_text())
    assert set(js["tasks"]) == {"pick_and_place", "sort"} and js["trials_requested_per_task"] == 2
    for task in js["tasks"].values():
        total = task["splits"][-1]
        assert total["query"] == "total" and total["trials"] + task["meta"]["skipped (no valid instruction)"] == 2
        assert total["parsed"] == total["trials"]  # the oracle's program is the gold one
    # resumable: the same command runs no trial again
    reproduce.main(["table=6", "trials=2", "oracle=grounding", f"out_dir={out}"])
    text = capsys.readouterr().out
    assert "resume: 2 trials" in text and "[1/2]" not in text
    # other settings than the recorded ones are refused, rerun=true starts over
    _, err = _run_exit_2(["table=6", "trials=2", "oracle=grounding", "seed=3", f"out_dir={out}"], capsys)
    assert "recorded with seed=0 (now 3); rerun=true starts over" in err


def test_table5_without_checkpoints_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "ROOT", tmp_path)
    _, err = _run_exit_2(["table=5", "trials=1", f"out_dir={tmp_path}/t"], capsys)
    assert "checkpoints/mini/tagger.ckpt: missing; train the stages first: python scripts/demo.py data=mini" in err


# ---------------------------------------------------------------------- Tables 7 / 8 on the tiny curriculum
from tests.eval.test_vqa import curriculum  # noqa: E402, F401  (the module-scoped fixture: trains the tiny stages)


@pytest.mark.slow
def test_tables_7_8_compute_the_synhots_ref_rows(curriculum, monkeypatch, capsys):  # noqa: F811
    import json

    root, data, _ = curriculum
    (root / "data" / "mini").symlink_to(data, target_is_directory=True)  # data=mini reads data/mini
    monkeypatch.setattr(reproduce, "ROOT", root)
    for table in (7, 8):
        reproduce.main([f"table={table}", "models=nsman"] if table == 7 else ["table=8"])
        text = capsys.readouterr().out
        js = json.loads((root / "outputs" / "tables" / f"table{table}_mini.json").read_text())
        (row,) = js["rows"]
        assert row["name"] == ("NS-MAN (parser, GT perception)" if table == 7 else "NS-MAN (full pipeline)")
        assert set(row["values"]) == {"val", "gen_test"} and js["ref_questions"]["val"] > 0
        assert all(v is None or 0.0 <= v <= 100.0 for v in row["values"].values())
        md = (root / "outputs" / "tables" / f"table{table}_mini.md").read_text()
        assert "SynHOTS-REF val (mini" in md and "OCID-VLG is not used" in md and "| n/c | n/c |" in md
        assert "ocid_vlg_root=" in text


@pytest.mark.slow
def test_table3_on_a_hots_like_dataset_trains_and_scores_seven_rows(curriculum, monkeypatch, capsys):  # noqa: F811
    """Table 3's protocol end to end on the tiny curriculum's dataset standing in for hots_sim (its train split the
    fine-tune scenes, val the test scenes; the curriculum's checkpoints the SynHOTS ones): five grounder runs, keyed
    and reused, seven rows, and fine-tuning changes the grounders."""
    import json

    import torch

    root, data, _ = curriculum
    (root / "data" / "hots_sim").symlink_to(data, target_is_directory=True)
    monkeypatch.setattr(reproduce, "ROOT", root)
    argv = ["table=3", "data=hots_sim", "ckpt_dir=checkpoints/mini", "epochs=3", "encoder=synthetic", "n_questions=60"]
    reproduce.main(argv)
    out = capsys.readouterr().out
    js = json.loads((root / "outputs" / "tables" / "table3_hots_sim.json").read_text())
    names = [r["name"] for r in js["rows"]]
    assert names == ["GT", "VG-no-pretrain", *(f"VG-pretrain ({k})" for k in ("0", "1", "5", "20", "full"))]
    by = {r["name"]: r for r in js["rows"]}
    for r in js["rows"]:
        assert all(r[c] is None or 0.0 <= r[c] <= 100.0 for c in ("Cat", "Col", "Mat", "REF", "VQA")), r
    assert by["GT"]["Cat"] == 100.0 and by["VG-pretrain (0)"]["checkpoint"] == "checkpoints/mini/grounders.ckpt"
    runs = sorted((root / "checkpoints" / "hots_sim" / "table3").glob("grounders-*/grounders.ckpt"))
    assert len(runs) == 5 and all(by[n]["checkpoint"].startswith("checkpoints/hots_sim/table3/grounders-")
                                  for n in names[1:] if n != "VG-pretrain (0)")

    def visual_weights(path):
        sd = torch.load(root / path, map_location="cpu", weights_only=False)["state_dict"]
        return torch.cat([v.flatten().float() for k, v in sorted(sd.items()) if ".visual." in k])

    w0, wf = visual_weights(by["VG-pretrain (0)"]["checkpoint"]), visual_weights(by["VG-pretrain (full)"]["checkpoint"])
    assert w0.shape == wf.shape and not torch.allclose(w0, wf)  # fine-tuning moved the visual grounders
    md = (root / "outputs" / "tables" / "table3_hots_sim.md").read_text()
    assert md.index("| VG-pretrain (full) | full |") < md.index("Paper (Table 3") and "| VG-pretrain (20) | 20 | 90.5 |" in md
    assert "| GT | - | 100.0 |" in out
    reproduce.main(argv)  # the runs are keyed by their settings: a rerun trains nothing
    assert "$ train.py" not in capsys.readouterr().out


def test_table8_clip_rows_on_the_ground_truth_masks(curriculum, tmp_path, monkeypatch, capsys):  # noqa: F811
    """With clip_weights, Table 8 computes '- / CLIP' (parser-free) and 'NS-MAN / CLIP' on GT masks."""
    import numpy as np
    from PIL import Image

    from nsman.data.scene_images import split_of
    from nsman.scene.dataset import load_scenes, scene_dir
    from tests.models.test_clip_grounder import MODEL, TINY  # the tiny random open_clip model's config

    open_clip = pytest.importorskip("open_clip", reason="the CLIP grounder needs open_clip_torch")
    import torch

    cfg = tmp_path / f"{MODEL}.json"
    cfg.write_text(json.dumps(TINY))
    open_clip.add_model_config(cfg)
    torch.manual_seed(0)
    weights = tmp_path / "tiny_clip.pt"
    torch.save(open_clip.create_model(MODEL, pretrained=None, pretrained_text=False).state_dict(), weights)
    root, data, _ = curriculum
    if not (root / "data" / "mini").exists():
        (root / "data" / "mini").symlink_to(data, target_is_directory=True)
    for split in ("val", "gen_test"):  # the tiny dataset has features only: paint an image and its masks
        for sid, scene in load_scenes(data, split).items():
            rgb = np.full((48, 16 * max(len(scene), 1), 3), 128, np.uint8)
            mask = np.zeros(rgb.shape[:2], np.uint8)
            for k, o in enumerate(scene.objects):
                rgb[8:40, 16 * k + 2: 16 * k + 14] = (37 * o.id % 255, 91 * o.id % 255, 53 * o.id % 255)
                mask[8:40, 16 * k + 2: 16 * k + 14] = o.id
            d = scene_dir(data, split_of(sid), sid)  # where the grounder's image reader looks
            d.mkdir(parents=True, exist_ok=True)
            Image.fromarray(rgb).save(d / "rgb.png")
            Image.fromarray(mask).save(d / "mask.png")
    monkeypatch.setattr(reproduce, "ROOT", root)
    ocid = ROOT / "tests" / "fixtures" / "ocid_vlg"  # the released layout: the parser-free row runs on it too
    reproduce.main(["table=8", f"clip_weights={weights}", f"clip_model={MODEL}", f"clip_config={cfg}", "n_questions=60",
                    f"ocid_vlg_root={ocid}", "ocid_version=multiple"])
    text = capsys.readouterr().out
    js = json.loads((root / "outputs" / "tables" / "table8_mini.json").read_text())
    names = [r["name"] for r in js["rows"]]
    assert names == ["NS-MAN (full pipeline)", "- / CLIP (GT masks)", "NS-MAN / CLIP (GT masks)"]
    for r in js["rows"]:
        assert {"val", "gen_test"} <= set(r["values"]) and all(v is None or 0.0 <= v <= 100.0 for v in r["values"].values())
    md = (root / "outputs" / "tables" / "table8_mini.md").read_text().split("Paper (Table 8")[0]  # ours, not the paper's
    assert "| - / CLIP (GT masks) |" in md and "| - / CLIP + SAM |" not in md and "| - / SoM-GPT + SAM | n/c" in md
    clip = next(r for r in js["rows"] if r["name"] == "- / CLIP (GT masks)")
    assert set(clip["values"]) == {"val", "gen_test", "ocid_val", "ocid_test"}  # OCID-VLG's val / test: 1 each
    assert all(clip["values"][k] in (0.0, 100.0) for k in ("ocid_val", "ocid_test"))
    row = next(line for line in md.splitlines() if line.startswith("| - / CLIP (GT masks) |")).split(" | ")
    assert "n/c" not in row[3:5] and "| NS-MAN (full pipeline) |" in md and "NS-MAN / NS-VQA trained on OCID-VLG" in md
    assert "ground-truth instance masks" in text
