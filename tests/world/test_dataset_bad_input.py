"""Issue 17: ``python -m nsman.world.dataset validate`` names a bad meta.json in one line."""

import json

import pytest
from omegaconf import OmegaConf

from nsman.world.dataset import main, run


def test_validate_on_meta_with_empty_camera_names_the_field(tmp_path, capsys):
    meta = {"camera": {}, "workspace": {}, "catalogue": "synhots", "seed": 0, "generator_version": "x", "splits": {}}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert main(["validate", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "invalid: meta.json: camera.width: missing"


def test_validate_on_a_non_utf8_meta_json_names_the_file(tmp_path, capsys):
    (tmp_path / "meta.json").write_bytes(b"\xff\xfe{}")
    assert main(["validate", str(tmp_path)]) == 2
    assert "meta.json: not UTF-8 text" in capsys.readouterr().err


@pytest.mark.parametrize("key, value, message", [
    ("workers", "abc", "workers: expected an integer, got 'abc'"),
    ("data.seed", "abc", "data.seed: expected an integer, got 'abc'"),
    ("data.n_objects", "[2]", "data.n_objects: expected [min, max] integers, got [2]"),
    ("data.splits.test", "3", "data.splits.test: unknown split"),
    ("render.shadows", "maybe", "render.shadows: expected true or false, got 'maybe'"),
])
def test_generate_data_config_error_is_one_line_exit_2(tmp_path, capsys, key, value, message):
    from tests.compose import compose_config

    none = ["data.splits.train=0", "data.splits.val=0", "data.splits.gen_test=0", "questions=false"]  # renders nothing if unchecked
    cfg = compose_config("generate", tmp_path, f"out_dir={tmp_path / 'ds'}", *none, f"++{key}={value}")
    with pytest.raises(SystemExit) as e:
        run(OmegaConf.to_container(cfg, resolve=True))
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("error: ") and message in err
    assert not (tmp_path / "ds").exists()  # nothing was generated


def test_resume_regenerates_a_non_utf8_scene_json(tmp_path, toy_scene):
    """The generator's resume check (_complete) sees a non-UTF-8 scene.json as incomplete (was UnicodeDecodeError)."""
    from nsman.scene.io import save_scene
    from nsman.world.dataset import GenConfig, _complete

    d = tmp_path / "train_000000"
    save_scene(toy_scene, d / "scene.json")
    for f in ("rgb.png", "depth.png", "mask.png"):
        (d / f).write_bytes(b"")
    (d / "scene.json").write_bytes(b'{"objects": [\xff]}')
    assert _complete(d, GenConfig()) is False


PARENT = '''
import multiprocessing as mp, os, sys, time
sys.path.insert(0, sys.argv[1])
from nsman.world.dataset import _init_worker

if __name__ == "__main__":
    pool = mp.get_context("spawn").Pool(1, initializer=_init_worker, initargs=(os.getpid(),))
    print(pool.apply(os.getpid), flush=True)
    pool.apply_async(time.sleep, (120,))
    time.sleep(120)
'''


def test_pool_worker_dies_when_the_generator_is_sigkilled(tmp_path):
    """A SIGKILL of the generator (its process alone, not its group) takes its pool workers with it."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    proc = subprocess.Popen([sys.executable, str(script), str(Path(__file__).resolve().parents[2])],
                            stdout=subprocess.PIPE, text=True)
    try:
        import select

        assert select.select([proc.stdout], [], [], 60)[0], "the pool worker never started"
        worker = int(proc.stdout.readline())
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.time() + 10
        while time.time() < deadline and _alive(worker):
            time.sleep(0.1)
        assert not _alive(worker), f"pool worker {worker} still running after its parent was killed"
    finally:
        if proc.poll() is None:
            proc.kill()


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (dead, not yet reaped by init) counts as gone
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False
