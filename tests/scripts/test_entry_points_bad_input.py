"""Issue 17: every entry point ends a user error with one line naming the culprit and exit 2, no traceback.

One bad input each, run as the user runs it (a subprocess). argparse scripts print their usage line
before the error line, as argparse does.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.compose import ROOT

CASES = {
    "train.py": (["train.py", "trainer.max_epochs=abc", "paths.root_dir={t}", "hydra.run.dir={t}/h"],
                 "trainer.max_epochs expects an integer"),
    "eval.py": (["eval.py", "task=vqa", "paths.root_dir={t}", "hydra.run.dir={t}/h"],
                "grounders_ckpt: {t}/checkpoints/mini/grounders.ckpt does not exist"),
    "extract_features": (["scripts/extract_features.py", "paths.dataset_dir={t}/nods", "hydra.run.dir={t}/h"],
                         "{t}/nods/meta.json: no such file"),
    "generate_data": (["scripts/generate_data.py", "workers=abc", "out_dir={t}/ds", "hydra.run.dir={t}/h"],
                      "workers: expected an integer, got 'abc'"),
    "generate_questions": (["scripts/generate_questions.py", "scenes=sampled:-3", "out={t}/q.jsonl"],
                           "scenes: 'sampled:-3'"),
    "dataset_stats": (["scripts/dataset_stats.py", "{t}/none"], "{t}/none: no questions/*.jsonl"),
    "grounder_errors": (["scripts/grounder_errors.py", "--ckpt", "{t}/none.ckpt"], "{t}/none.ckpt: no such checkpoint"),
    "fit_box_correction": (["scripts/fit_box_correction.py", "--dataset", "{t}/nods"], "{t}/nods: no such dataset folder"),
    "relation_stats": (["scripts/relation_stats.py", "--scenes", "-3"], "--scenes: expected a positive integer"),
    "benchmark": (["scripts/benchmark.py", "nope"], "unknown benchmark 'nope'"),
    "python -m nsman.dsl": (["-m", "nsman.dsl", "--scene", "{t}/none.json", "--program", "scene count"],
                            "{t}/none.json: no such file"),
    "python -m nsman.world.dataset validate": (["-m", "nsman.world.dataset", "validate", "{t}"],
                                               "invalid: {t}/meta.json: no such file"),
    "relation_stats --n-objects 1": (["scripts/relation_stats.py", "--n-objects", "1"],
                                     "--n-objects: expected an integer >= 2 (relations hold between pairs), got '1'"),
    "robot_trials task=fly": (["scripts/robot_trials.py", "task=fly"],
                              "task='fly' is not one of grasp, pick_and_place, sort"),
    "robot_trials trials=abc": (["scripts/robot_trials.py", "trials=abc"], "trials='abc': expected a positive integer"),
    "robot_trials missing checkpoint": (["scripts/robot_trials.py", "ckpt_dir={t}/ck", "trials=1"],
                                        "{t}/ck/tagger.ckpt: missing; train the stages first"),
    "interact scene=moon": (["scripts/interact.py", "scene=moon"], "scene='moon' is not one of scattered, crowded"),
    "interact missing checkpoint": (["scripts/interact.py", "ckpt_dir={t}/ck", "parser={t}/none.ckpt"],
                                           "{t}/ck/tagger.ckpt: missing; train the stages first"),
    "manip_pairs scenes=abc": (["scripts/manip_pairs.py", "scenes=abc", "out_dir={t}/manip"],
                               "scenes='abc': expected a positive integer"),
    "reproduce table=1": (["scripts/reproduce.py", "table=1"], "table='1': expected one of 2, 3, 4, 5, 6, 7, 8, 9"),
    "nsvqa_programs missing checkpoint": (["scripts/nsvqa_programs.py", "ckpt={t}/none.ckpt"],
                                          "ckpt: {t}/none.ckpt does not exist; train it first"),
    "baseline_image_ablation no checkpoint": (["scripts/baseline_image_ablation.py", "data=issue17_no_such_data"],
                                              "checkpoints/issue17_no_such_data/{{san,rn,film}}.ckpt; train one first: "
                                              "python train.py stage=san data=issue17_no_such_data"),
    "build_templates unknown argument": (["scripts/build_templates.py", "--check"],
                                         "build_templates.py takes no arguments, got '--check'"),
    "check_layers unknown argument": (["scripts/check_layers.py", "nsman/dsl"],
                                      "check_layers.py takes no arguments, got 'nsman/dsl'"),
    "demo --rerun bogus": (["scripts/demo.py", "--rerun", "bogus"], "--rerun: unknown step(s) bogus"),
    "python -m nsman.scene.sample too many objects": (["-m", "nsman.scene.sample", "--n-objects", "1000", "--out",
                                                       "{t}/s.json"], "n_objects: 1000 exceeds the 58 instances"),
    "python -m nsman.robot.freeform missing checkpoint": (["-m", "nsman.robot.freeform", "ckpt_dir={t}/ck"],
                                                          "{t}/ck/tagger.ckpt: missing; train the stages first"),
    "python -m nsman.robot.freeform unknown argument": (["-m", "nsman.robot.freeform", "seed=3"],
                                                        "unknown argument 'seed=3'"),
    "python -m nsman.data.image_features no dataset": (["-m", "nsman.data.image_features", "{t}/nodata"],
                                                       "{t}/nodata/scenes/train: no such split folder"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_entry_point_bad_input_is_one_line_exit_2(name, tmp_path):
    argv, message = CASES[name]
    argv = [a.format(t=tmp_path) for a in argv]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, *argv], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    err = r.stderr.strip()
    assert r.returncode == 2, err[-2000:]
    assert "Traceback" not in err, err[-2000:]
    last = err.splitlines()[-1]
    assert message.format(t=tmp_path) in last, err[-2000:]
    lines = [ln for ln in err.splitlines() if not ln.startswith(("usage:", " "))]
    assert len(lines) == 1, err  # the error line (and, from argparse, its usage lines)
