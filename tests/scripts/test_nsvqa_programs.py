"""scripts/nsvqa_programs.py: per-column exact-program share and commonest program tails."""

import importlib.util
from pathlib import Path

import pytest

from nsman.checkpoint import ConfigError

spec = importlib.util.spec_from_file_location("nsvqa_programs", Path(__file__).parents[2] / "scripts" / "nsvqa_programs.py")
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)


def test_a_shortcut_shows_as_one_tail_for_a_whole_column():
    gold = ["scene", "filter_color[red]", "exist"]
    records = [{"task": "exist", "program_tokens": gold}] * 3 + [{"task": "count", "program_tokens": ["scene", "count"]}]
    predicted = [["scene", "exist"], ["scene", "exist"], gold, ["scene", "count"]]
    rows = {r["column"]: r for r in mod.summarise(records, predicted, top=2)}
    assert rows["Exist"]["n"] == 3 and rows["Exist"]["exact"] == pytest.approx(100 / 3)
    assert rows["Exist"]["tails"][0] == ("scene exist", pytest.approx(200 / 3))
    assert rows["Count"]["exact"] == 100.0 and rows["Overall"]["n"] == 4
    text = mod.markdown(list(rows.values()), "t")
    assert "| Exist | 3 | 33.3 | `scene exist` 66.7; `scene filter_color[red] exist` 33.3 |" in text


def test_unknown_option_is_refused():
    with pytest.raises(ConfigError, match="got 'split_name=val'"):
        mod.parse_args(["split_name=val"])
