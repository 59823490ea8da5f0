"""Dataset generation: Hydra config, validation, determinism, and resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from nsman.scene.io import SceneValidationError
from nsman.world.dataset import GenConfig, run, scene_id, validate_dataset, validate_scene_dir

ROOT = Path(__file__).resolve().parents[2]


def compose_cfg(out_dir: Path, train: int, val: int = 0, gen_test: int = 0, **extra) -> dict:
    overrides = [
        "data=mini", f"out_dir={out_dir}", f"data.splits.train={train}", f"data.splits.val={val}",
        f"data.splits.gen_test={gen_test}", "progress=false", "questions=false",
    ] + [f"{k}={v}" for k, v in extra.items()]
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = compose(config_name="generate", overrides=overrides)
    return OmegaConf.to_container(cfg, resolve=True)


def test_configs_compose_with_the_required_fields():
    for name, n_train in (("mini", 200), ("synhots", 8000)):
        with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
            cfg = OmegaConf.to_container(compose(config_name="generate", overrides=[f"data={name}"]), resolve=True)
        g = GenConfig.from_cfg(cfg)
        assert dict(g.splits)["train"] == n_train and g.per_scene == 66 and g.workers == 2
        assert g.out_dir == f"data/{name}"


def test_bad_config_names_the_field(tmp_path):
    cfg = compose_cfg(tmp_path, 1)
    cfg["data"]["n_objects"] = [5, 2]
    with pytest.raises(ValueError, match="data.n_objects"):
        GenConfig.from_cfg(cfg)
    cfg = compose_cfg(tmp_path, 1)
    cfg["data"]["splits"]["test"] = 3
    with pytest.raises(ValueError, match="data.splits.test"):
        GenConfig.from_cfg(cfg)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    info = run(compose_cfg(out, 3, 1, 1, workers=1))
    return out, info


def test_tiny_dataset_is_complete_and_valid(tiny):
    out, info = tiny
    assert info["rendered"] == 5
    meta = json.loads((out / "meta.json").read_text())
    for k in ("catalogue", "camera", "workspace", "generator_version", "seed"):
        assert k in meta
    assert len(meta["catalogue"]) == 58 and meta["camera"]["width"] == 320
    for split, n in (("train", 3), ("val", 1), ("gen_test", 1)):
        dirs = sorted(p.name for p in (out / "scenes" / split).iterdir())
        assert dirs == [scene_id(split, i) for i in range(n)]
        for d in dirs:
            validate_scene_dir(out / "scenes" / split / d, 320, 240)
    assert (out / "README.md").is_file() and (out / "contact_sheet.png").is_file()
    assert validate_dataset(out) == {"train": 3, "val": 1, "gen_test": 1}


def test_rerun_skips_finished_scenes_and_reproduces_files(tiny, tmp_path):
    out, _ = tiny
    again = run(compose_cfg(out, 3, 1, 1, workers=1))
    assert again["rendered"] == 0
    # a fresh run in another folder with the same seed writes identical scene files
    fresh = tmp_path / "fresh"
    run(compose_cfg(fresh, 2, 0, 1, workers=1))
    for rel in ("scenes/train/train_000000", "scenes/train/train_000001", "scenes/gen_test/gen_test_000000"):
        for f in ("scene.json", "mask.png", "depth.png"):
            assert (fresh / rel / f).read_bytes() == (out / rel / f).read_bytes(), (rel, f)


def test_resume_refuses_a_different_config(tiny, capsys):
    out, _ = tiny
    with pytest.raises(SystemExit) as e:  # one line naming meta.json, exit 2 (was a ValueError traceback)
        run(compose_cfg(out, 3, 1, 1, workers=1, **{"data.seed": 5}))
    assert e.value.code == 2 and "meta.json: an existing dataset with a different config" in capsys.readouterr().err


def test_validation_names_the_bad_file(tiny, tmp_path):
    import shutil

    out, _ = tiny
    d = tmp_path / "broken"
    shutil.copytree(out / "scenes" / "train" / "train_000000", d)
    (d / "scene.json").write_text('{"objects": [{"id": 0}]}')
    with pytest.raises(SceneValidationError, match=r"scene.json.*objects\[0\].id"):
        validate_scene_dir(d)
    (d / "mask.png").unlink()
    with pytest.raises(SceneValidationError, match="mask.png: missing"):
        validate_scene_dir(d)
    shutil.copytree(out, tmp_path / "ds", ignore=shutil.ignore_patterns("questions"))
    shutil.rmtree(tmp_path / "ds" / "scenes" / "train" / "train_000001")
    with pytest.raises(SceneValidationError, match=r"missing \['train_000001'\]"):
        validate_dataset(tmp_path / "ds")


def test_corrupt_scene_is_regenerated(tiny):
    out, _ = tiny
    d = out / "scenes" / "val" / "val_000000"
    good = (d / "scene.json").read_bytes()
    (d / "scene.json").write_text("{ truncated")
    (out / "scenes" / "val" / ".val_000001.tmp-123").mkdir()  # a stale temporary of a killed worker
    info = run(compose_cfg(out, 3, 1, 1, workers=1))
    assert info["rendered"] == 1
    assert (d / "scene.json").read_bytes() == good
    assert not list((out / "scenes" / "val").glob(".*"))


def test_killed_run_resumes_to_a_complete_identical_dataset(tmp_path):
    """Kill a 2-worker run midway (SIGKILL to its process group), rerun it, and compare with an
    uninterrupted run: same scene folders, no temporaries, identical files."""
    n = 12
    out = tmp_path / "killed"
    args = [sys.executable, str(ROOT / "scripts" / "generate_data.py"), "data=mini", f"out_dir={out}",
            f"data.splits.train={n}", "data.splits.val=0", "data.splits.gen_test=0", "progress=false",
            "questions=false", "workers=2", f"hydra.run.dir={tmp_path / 'hydra'}"]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.Popen(args, cwd=ROOT, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    split = out / "scenes" / "train"
    t0 = time.time()
    while time.time() - t0 < 120:
        done = [p for p in split.glob("train_*")] if split.exists() else []
        if len(done) >= 3:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = len(list(split.glob("train_*")))
    assert 3 <= finished < n, f"the kill did not land midway ({finished} of {n} scenes)"
    subprocess.run(args, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    names = sorted(p.name for p in split.iterdir())
    assert names == [scene_id("train", i) for i in range(n)]  # complete, no duplicates, no temporaries
    ref = tmp_path / "ref"
    run(compose_cfg(ref, n, workers=1))
    for name in names:
        validate_scene_dir(split / name, 320, 240)
        for f in ("scene.json", "rgb.png", "depth.png", "mask.png"):
            assert (split / name / f).read_bytes() == (ref / "scenes" / "train" / name / f).read_bytes(), (name, f)


# ---------------------------------------------------------------------- issue 17: content checksums, resume
def _copy_with_questions(tiny, tmp_path) -> Path:
    import shutil

    from nsman.questions.generate import generate_questions
    from nsman.scene.dataset import questions_path, split_dir
    from nsman.world.dataset import write_manifest

    ds = tmp_path / "ds"
    shutil.copytree(tiny[0], ds)
    generate_questions(split_dir(ds, "train"), questions_path(ds, "train"), per_scene=4, seed=0, split="train",
                       progress=False)
    write_manifest(ds)
    assert validate_dataset(ds) == {"train": 3, "val": 1, "gen_test": 1}
    return ds


def test_tiny_dataset_has_a_manifest_of_its_files(tiny):
    out, _ = tiny
    manifest = json.loads((out / "manifest.json").read_text())["sha256"]
    assert "scenes/train/train_000000/scene.json" in manifest and len(manifest) == 5 * 4


def test_validate_fails_with_a_questions_file_deleted(tiny, tmp_path):
    ds = _copy_with_questions(tiny, tmp_path)
    (ds / "questions" / "train.jsonl").unlink()
    with pytest.raises(SceneValidationError, match=r"questions/train.jsonl: listed in manifest.json but missing"):
        validate_dataset(ds)


def test_validate_fails_with_a_questions_file_truncated(tiny, tmp_path):
    from nsman.scene.dataset import QuestionDataError

    ds = _copy_with_questions(tiny, tmp_path)
    q = ds / "questions" / "train.jsonl"
    q.write_bytes(q.read_bytes()[:-40])
    with pytest.raises(QuestionDataError, match=r"train.jsonl:\d+: malformed JSON"):
        validate_dataset(ds)


def test_validate_fails_with_a_scene_json_edited_by_hand(tiny, tmp_path):
    ds = _copy_with_questions(tiny, tmp_path)
    sj = ds / "scenes" / "val" / "val_000000" / "scene.json"
    d = json.loads(sj.read_text())
    d["objects"][0]["material"] = "glass" if d["objects"][0]["material"] != "glass" else "paper"
    sj.write_text(json.dumps(d))  # still a valid scene
    with pytest.raises(SceneValidationError, match=r"val_000000/scene.json: content differs from manifest.json"):
        validate_dataset(ds)


def test_resume_removes_an_extra_scene_dir(tiny, tmp_path):
    import shutil

    ds = tmp_path / "ds"
    shutil.copytree(tiny[0], ds)
    shutil.copytree(ds / "scenes" / "train" / "train_000002", ds / "scenes" / "train" / "train_000003")
    info = run(compose_cfg(ds, 3, 1, 1, workers=1))
    assert info["rendered"] == 0 and not (ds / "scenes" / "train" / "train_000003").exists()
    assert validate_dataset(ds) == {"train": 3, "val": 1, "gen_test": 1}


def test_shards_resume_and_their_union_is_the_unsharded_run_byte_for_byte(tmp_path):
    """shard=0/2 then shard=1/2 into one folder: each renders only its indices (index mod 2), a rerun renders
    nothing, the first leaves questions / manifest to the shard that finds every scene present, and the
    scene, question and meta files equal the unsharded run's."""
    from nsman.world.dataset import dataset_files

    whole = tmp_path / "whole"
    run(compose_cfg(whole, 3, 1, 1, workers=1, questions="true"))
    out = tmp_path / "sharded"
    first = run(compose_cfg(out, 3, 1, 1, workers=1, questions="true", shard="0/2"))
    assert first["rendered"] == 4 and first["missing"] == 1  # train 0, 2; val 0; gen_test 0
    assert sorted(p.name for p in (out / "scenes" / "train").iterdir()) == ["train_000000", "train_000002"]
    assert not (out / "questions").exists() and not (out / "manifest.json").exists()
    assert run(compose_cfg(out, 3, 1, 1, workers=1, questions="true", shard="0/2"))["rendered"] == 0  # resumes
    last = run(compose_cfg(out, 3, 1, 1, workers=1, questions="true", shard="1/2"))
    assert last["rendered"] == 1 and last["missing"] == 0 and len(last["questions"]) == 3
    files = [p.relative_to(whole) for p in dataset_files(whole)]
    assert files == [p.relative_to(out) for p in dataset_files(out)] and any(f.parts[0] == "questions" for f in files)
    for rel in [*files, Path("meta.json"), Path("manifest.json")]:
        assert (out / rel).read_bytes() == (whole / rel).read_bytes(), rel
    assert validate_dataset(out) == {"train": 3, "val": 1, "gen_test": 1}


@pytest.mark.parametrize("shard", ["3/2", "2/2", "1/0", "abc", "-1/2", "1"])
def test_a_bad_shard_is_one_line_exit_2(shard, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        run(compose_cfg(tmp_path / "ds", 1, workers=1, shard=shard))
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and "\n" not in err and "shard: expected i/n with 0 <= i < n" in err
    assert not (tmp_path / "ds").exists()


def test_overwrite_with_a_shard_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        run(compose_cfg(tmp_path / "ds", 1, workers=1, shard="1/2", overwrite="true"))
    assert e.value.code == 2 and "overwrite=true with shard=1/2" in capsys.readouterr().err


def test_an_imported_preset_is_not_generated(tmp_path, capsys):
    """data=hots (configs/data/hots.yaml) is real HOTS, read from its release by reproduce.py table=3 hots_root=...:
    generate_data.py says so, one line, exit 2, and writes nothing."""
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = compose(config_name="generate", overrides=["data=hots", f"out_dir={tmp_path / 'ds'}"])
    with pytest.raises(SystemExit) as e:
        run(OmegaConf.to_container(cfg, resolve=True))
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and "\n" not in err and "data=hots: imported, not generated" in err and "hots_root=" in err
    assert not (tmp_path / "ds").exists()
