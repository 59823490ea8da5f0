"""scripts/manip_pairs.py: tagged pairs on settled robot scenes, deterministic, read back by the stage's datamodule."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("manip_pairs", ROOT / "scripts" / "manip_pairs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_pairs_are_written_deterministically_and_load(tmp_path):
    from nsman.data.manip import load_pairs
    from nsman.models.lit_parser import example_of

    mod = _script()
    args = ["scenes=2", "per_scene=4", "held_out=1", f"out_dir={tmp_path / 'd' / 'manip'}"]
    assert mod.main(args) == 0
    first = (tmp_path / "d" / "manip" / "train.jsonl").read_text()
    assert mod.main(args) == 0
    assert (tmp_path / "d" / "manip" / "train.jsonl").read_text() == first
    train, held = load_pairs(tmp_path / "d", "train"), load_pairs(tmp_path / "d", "manip")
    assert 2 <= len(train) <= 8 and 1 <= len(held) <= 4
    assert len({r["id"] for r in train + held}) == len(train) + len(held)
    assert {r["task"] for r in train} <= {"pick_and_place", "sort"}
    for r in train + held:
        assert tuple(r["program_abstract"]) == example_of(r).target


def test_paraphrase_share_is_checked():
    from nsman.checkpoint import ConfigError

    mod = _script()
    assert mod.parse_args(["paraphrase=0.25"])["paraphrase"] == "0.25"
    for bad in ("paraphrase=2", "paraphrase=lots"):
        with pytest.raises(ConfigError, match="paraphrase=.*expected a share in \\[0, 1\\]"):
            mod.parse_args([bad])
