"""scripts/reproduce.py's table logic (no training): the closed Overall, the Markdown rows, the options."""

from __future__ import annotations

import importlib.util
import math

import pytest

from nsman.checkpoint import ConfigError
from tests.compose import ROOT

spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts" / "reproduce.py")
reproduce = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reproduce)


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


def test_unknown_option_is_refused():
    with pytest.raises(ConfigError, match="usage"):
        reproduce.parse_args(["tabel=2"])
    assert reproduce.parse_args(["table=4", "retrain=nsvqa_reinforce"])["retrain"] == "nsvqa_reinforce"
