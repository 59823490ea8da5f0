"""Smoke runs of the benchmarks at tiny sizes, through their dispatcher ``scripts/benchmark.py``.

Each run is a subprocess, as a user runs it; that also keeps MuJoCo's EGL context (render) and
torch / triton (executor, features) out of the test process: importing triton after an EGL context
exists segfaults in this environment.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import BENCHMARKS

ROOT = Path(__file__).resolve().parents[2]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "scripts/benchmark.py", *args], cwd=ROOT, capture_output=True, text=True)


def test_every_benchmark_module_is_listed():
    assert {p.stem for p in (ROOT / "benchmarks").glob("*.py") if p.stem != "__init__"} == set(BENCHMARKS)
    r = _run("--list")
    assert r.returncode == 0, r.stderr
    for name in BENCHMARKS:
        assert f"  {name} " in r.stdout, name
    r = _run("nope")
    assert r.returncode == 2 and "unknown benchmark 'nope'" in r.stderr


def test_executor_benchmark():
    r = _run("executor", "--programs", "60", "--scenes", "3", "--neural-programs", "10")
    assert r.returncode == 0, r.stderr
    assert "symbolic executor (with trace): 60 programs" in r.stdout and "executions/s" in r.stdout
    assert "neural executor (batched" in r.stdout and "speed-up" in r.stdout


def test_features_benchmark():
    r = _run("features", "--encoders", "cnn", "--n", "8", "--batch", "4")
    assert r.returncode == 0, r.stderr
    assert "| cnn | random | 64 |" in r.stdout


def test_render_benchmark():
    r = _run("render", "--scenes", "1", "--objects", "2")
    assert r.returncode == 0, r.stderr
    assert "320x240" in r.stdout and "640x480" in r.stdout and "scenes/s" in r.stdout


def test_end_to_end_benchmark_missing_checkpoint(tmp_path):
    r = _run("end_to_end", "--ckpt-dir", str(tmp_path), "--scenes", "1")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "error:" in r.stdout and "tagger.ckpt: missing" in r.stdout


def test_end_to_end_benchmark():
    """Perceives mini val scenes from RGB-D with the demo checkpoints (make demo writes them); skipped without."""
    need = [ROOT / "checkpoints" / "mini" / f"{s}.ckpt" for s in ("tagger", "reinforce", "grounders")]
    need += [ROOT / "data" / "mini" / "meta.json", ROOT / "data" / "mini" / "questions" / "val.jsonl"]
    missing = [str(p.relative_to(ROOT)) for p in need if not p.is_file()]
    if missing:
        pytest.skip(f"needs the mini demo data and checkpoints (make demo); missing {', '.join(missing)}")
    r = _run("end_to_end", "--scenes", "2", "--queries", "2")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 mini/val scenes perceived from RGB-D" in r.stdout and "beam 4, NeuralBackend" in r.stdout
    assert "| scene + 1 query | 2 |" in r.stdout and "| scene + 2 queries | 4 |" in r.stdout
    assert "where the time goes:" in r.stdout and "segmentation" in r.stdout and "execute" in r.stdout


def test_prior_benchmark_missing_checkpoint(tmp_path):
    r = _run("prior", "--ckpt-dir", str(tmp_path), "--n", "2")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "error:" in r.stdout and "tagger.ckpt does not exist" in r.stdout


def test_prior_benchmark():
    """Times the program prior's settings on mini val with the demo checkpoints; skipped without them."""
    need = [ROOT / "checkpoints" / "mini" / f"{s}.ckpt" for s in ("tagger", "reinforce")]
    need += [ROOT / "data" / "mini" / "questions" / "val.jsonl"]
    missing = [str(p.relative_to(ROOT)) for p in need if not p.is_file()]
    if missing:
        pytest.skip(f"needs the mini demo data and checkpoints (make demo); missing {', '.join(missing)}")
    r = _run("prior", "--n", "3")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 mini/val questions one at a time" in r.stdout
    rows = {line.split("|")[1].strip(): line for line in r.stdout.splitlines() if line.startswith("| ") and "ms" not in line}
    assert set(rows) == {"no prior", "prior", "prior + candidates", "prior + candidates + gate"}
    assert rows["no prior"].rstrip().endswith("| 0 / 3 |")  # no prior: nothing embedded
    assert rows["prior + candidates"].rstrip().endswith("| 3 / 3 |")  # gate 1 with candidates: every beam
