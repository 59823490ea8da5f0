"""Issue 17: the demo reruns generation when meta.json and the question files exist but a scene folder is gone."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys

import pytest

from tests.compose import ROOT

spec = importlib.util.spec_from_file_location("demo_script", ROOT / "scripts" / "demo.py")
demo = importlib.util.module_from_spec(spec)
sys.modules["demo_script"] = demo  # its dataclasses look their module up
spec.loader.exec_module(demo)


def _dataset(ds, n=2):
    (ds / "questions").mkdir(parents=True)
    (ds / "meta.json").write_text(json.dumps({"splits": {"train": n}}))
    (ds / "questions" / "train.jsonl").write_text("")
    for i in range(n):
        (ds / "scenes" / "train" / f"train_{i:06d}").mkdir(parents=True)
    return ds


def test_demo_generate_step_with_a_scene_dir_missing_is_not_done(tmp_path):
    ds = _dataset(tmp_path / "ds")
    step = demo.Step("generate", [], [ds / "meta.json", ds / "questions" / "train.jsonl"],
                     incomplete=lambda: demo.dataset_incomplete(ds))
    assert step.missing() is None
    shutil.rmtree(ds / "scenes" / "train" / "train_000001")
    assert "missing ['train_000001']" in step.missing()


def test_demo_generate_step_checks_its_dataset():
    gen = next(s for s in demo.steps("mini", gen_test=False) if s.name == "generate")
    assert gen.incomplete is not None  # the step the demo skips is checked beyond its files existing


def test_demo_seed_trains_into_its_own_folders():
    assert demo.ckpt_dir("mini", 0) == ROOT / "checkpoints" / "mini"
    assert demo.ckpt_dir("mini", 2) == ROOT / "checkpoints" / "mini" / "seed2"
    assert demo.out_dir(2) == ROOT / "outputs" / "demo" / "seed2"
    by_name = {s.name: s for s in demo.steps("mini", gen_test=True, seed=2)}
    for name in ("tagger", "parser", "grounders", "reinforce", "eval val", "eval gen_test"):
        cmd = " ".join(map(str, by_name[name].argv))
        assert "seed=2" in cmd and f"paths.ckpt_dir={ROOT / 'checkpoints' / 'mini' / 'seed2'}" in cmd, name
    assert "seed=" not in " ".join(map(str, by_name["generate"].argv))  # one dataset for every seed
    assert str(ROOT / "outputs" / "demo" / "seed2" / "eval_val.json") in " ".join(map(str, by_name["eval val"].argv))
    seed0 = " ".join(map(str, next(s for s in demo.steps("mini", gen_test=False) if s.name == "tagger").argv))
    assert "seed=" not in seed0 and "paths.ckpt_dir" not in seed0


def test_demo_rejects_a_negative_seed():
    from nsman.checkpoint import ConfigError

    with pytest.raises((ConfigError, SystemExit)):
        demo.main(["--seed", "-1"])


def test_demo_schedules_a_step_freed_by_a_skipped_one_with_one_job(tmp_path, monkeypatch):
    """With --jobs 1, a step whose dependency comes later in the list and is skipped (its outputs exist) runs
    in the same scan; it used to end the demo with 'cannot schedule' (seen with --rerun tagger parser)."""
    monkeypatch.setattr(demo, "ROOT", tmp_path)  # logs and outputs are shown relative to it
    done_file = tmp_path / "c.out"
    done_file.write_text("")
    py = [sys.executable, "-c", "pass"]
    todo = [demo.Step("b", py, [], deps=["c"]), demo.Step("a", py, []), demo.Step("c", py, [done_file])]
    times = demo.run_steps(todo, jobs=1, force=False, log_dir=tmp_path / "logs")
    assert set(times) == {"a", "b", "c"} and times["c"] == 0.0


def test_demo_a_failed_step_stops_with_its_log_tail_and_command(tmp_path, monkeypatch):
    monkeypatch.setattr(demo, "ROOT", tmp_path)
    bad = [sys.executable, "-c", "print('the reason'); raise SystemExit(3)"]
    todo = [demo.Step("a", [sys.executable, "-c", "pass"], []), demo.Step("b", bad, [], deps=["a"]),
            demo.Step("c", [sys.executable, "-c", "pass"], [], deps=["b"])]
    with pytest.raises(SystemExit) as e:
        demo.run_steps(todo, jobs=2, force=False, log_dir=tmp_path / "logs")
    msg = str(e.value)
    assert "step 'b' failed (exit 3)" in msg and "the reason" in msg and "rerun it alone" in msg
