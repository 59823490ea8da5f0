"""The web app's tests share the tiny run (``tests/conftest.py``) and one question it answers."""

from __future__ import annotations

import json

import pytest


@pytest.fixture(scope="session")
def app_question(tiny_run) -> dict:
    """A val question the tiny model executes through at least 3 steps (its dataset record)."""
    from nsman.app.reasoning import Reasoner

    data, ckpts, _ = tiny_run
    reasoner = Reasoner(ckpts, data)
    recs = [json.loads(line) for line in (data / "questions" / "val.jsonl").read_text().splitlines() if line.strip()]
    for r in recs:
        if r["task"] in ("ref", "grasp", "count", "exist"):
            view = reasoner.ask(reasoner.dataset_scene("val", r["scene_id"]), r["question"])
            if view.ok and len(view.steps) >= 3:
                return r
    pytest.fail("the tiny model executed no val question through 3 steps (fixture too small?)")
