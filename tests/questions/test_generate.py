from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from nsman.questions.generate import generate_questions, sampled_scenes
from nsman.questions.stats import stats_markdown
from nsman.scene.dataset import read_jsonl
from nsman.scene.io import save_scene

ROOT = Path(__file__).resolve().parents[2]
FIELDS = {"id", "scene_id", "split", "family", "template", "task", "question", "words", "tags", "abstract", "program",
          "program_tokens", "program_abstract", "answer", "args", "split_kind"}


def test_generate_from_scene_dir_infers_split(tmp_path):
    d = tmp_path / "scenes" / "val"
    for s in sampled_scenes(2, "val", 1):
        save_scene(s, d / s.scene_id / "scene.json")
    out = tmp_path / "questions" / "val.jsonl"
    summary = generate_questions(d, out, per_scene=22, seed=3, progress=False)
    recs = read_jsonl(out)
    assert summary["questions"] == len(recs) == 44 and summary["split"] == "val"
    assert all(set(r) == FIELDS and r["split"] == "val" for r in recs)
    assert not list(out.parent.glob(".*.tmp"))
    md = stats_markdown(tmp_path)
    assert "| **total** | | 295 |" in md and "## Vocabulary coverage" in md


def test_hydra_script_and_stats_script(tmp_path):
    out = tmp_path / "ds" / "questions" / "gen_test.jsonl"
    r = subprocess.run([sys.executable, "scripts/generate_questions.py", "scenes=sampled:2", "split=gen_test",
                        f"out={out}", "progress=false", "per_scene=11"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    recs = read_jsonl(out)
    assert len(recs) == 22 and all(r["split_kind"] for r in recs)
    r = subprocess.run([sys.executable, "scripts/dataset_stats.py", str(tmp_path / "ds")], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Template families" in r.stdout and "gen_test" in r.stdout


def test_bad_scene_dir_is_an_error(tmp_path):
    r = subprocess.run([sys.executable, "scripts/generate_questions.py", f"scenes={tmp_path / 'none'}",
                        f"out={tmp_path / 'q.jsonl'}"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and "not a directory" in r.stderr


def test_benchmark_runs():
    r = subprocess.run([sys.executable, "scripts/benchmark.py", "questions", "--scenes", "2"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0 and "questions/s" in r.stdout, r.stderr


def test_default_out_beside_the_dataset(tmp_path):
    from nsman.questions.generate import default_out

    assert default_out(str(tmp_path / "ds" / "scenes" / "val"), "val") == tmp_path / "ds" / "questions" / "val.jsonl"
    assert default_out("sampled:3", "train").as_posix() == "data/questions/train.jsonl"
