"""``eval.py task=freeform``: the free-form dev set scored by denotation on the tiny dataset of
tests/eval/test_vqa.py. The parser is a stub returning fixed programs (an oracle that returns the
reference programs, or a wrong one), so the scoring itself is what is tested: the oracle gets 100 on
GT perception, a wrong model less, an equivalent program counts, a reference that executes nowhere is
a warning; the full pipeline runs a real (untrained) NeuralBackend over the synthetic feature cache."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from nsman.domain.words import split_words
from nsman.dsl.answers import answers_match
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.program import parse_program
from nsman.eval.freeform import evaluate
from nsman.models.nsman import NSMAN
from nsman.models.parser import ParseResult
from nsman.questions.freeform import load_dev_set
from nsman.scene.dataset import load_scenes
from tests.compose import compose_config
from tests.eval.test_vqa import _tiny_dataset


class FixedParser:
    """``parse_batch`` with the real Parser's contract: text -> the program ``answer(text)`` gives."""

    def __init__(self, answer):
        self.answer = answer

    def parse_batch(self, texts, tags=None, n_best=1):
        out = []
        for t in texts:
            r = ParseResult(t, split_words(t), ["O"] * len(split_words(t)))
            prog = self.answer(t)
            if prog is None:
                r.error = "cannot parse the query: stub"
            else:
                r.program = parse_program(prog)
            out.append(r)
        return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("ff")
    data = _tiny_dataset(root / "data" / "tiny")
    return root, data, load_scenes(data, "val")


@pytest.fixture(scope="module")
def neural(tiny):
    """A real NeuralBackend over a tiny untrained Grounders and the tiny dataset's synthetic val features."""
    from nsman.data.features import feature_cache_path, load_feature_cache
    from nsman.models.lit_grounders import LitGrounders
    from nsman.models.neural_backend import NeuralBackend

    _, data, _ = tiny
    cache = load_feature_cache(feature_cache_path(data, "synthetic", "gt", "val"))
    dim = int(next(iter(cache.scenes.values())).visual.shape[1])
    torch.manual_seed(0)
    probe = LitGrounders(text_model="hashing")
    module = LitGrounders(visual_dim=dim, text_dim=probe.memory.dim, text_model="hashing", joint_dim=16, spatial_dim=16)
    module.memory.build()  # every concept (training fills it in setup)
    return NeuralBackend(module.model, cache.scenes), cache.scenes


def _models(answer, neural):
    backend, feats = neural
    full = NSMAN(FixedParser(answer), backend, feats, n_best=1)
    return full.with_backend(SymbolicBackend.default()), full


def test_oracle_scores_100_on_gt_perception_and_a_wrong_model_less(tiny, neural):
    _, _, scenes = tiny
    items = load_dev_set()
    ref = {it.text: it.program for it in items}
    gt, full = _models(ref.get, neural)
    rows, summary = evaluate(items, scenes, gt, full, n_scenes=5)
    o = summary["overall"]
    assert o["n"] > 20 and o["n"] + len(summary["no_scene"]) == len(items)
    assert o["gt_perception"] == 100.0 and o["gt_perception_items"] == 100.0
    assert 0.0 <= o["full_pipeline"] <= 100.0 and not math.isnan(o["full_pipeline_items"])
    assert all(len(r["scenes"]) <= min(5, len(scenes)) and r["scenes"] == sorted(r["scenes"]) for r in rows)

    wrong_gt, wrong_full = _models(lambda t: "scene count", neural)  # every text: "how many objects?"
    rows_w, summary_w = evaluate(items, scenes, wrong_gt, wrong_full, n_scenes=5)
    assert summary_w["overall"]["gt_perception"] < 20.0
    by_id = {r["id"]: r for r in rows_w}
    total = next(it.id for it in items if it.program == "scene count")  # "How many items are there in total?"
    assert by_id[total]["gt_accuracy"] == 100.0  # scored by denotation: the right answer is right
    assert summary_w["tasks"]["grasp"]["gt_perception"] == 0.0


def test_equivalent_program_counts_and_no_scene_is_a_warning(tiny, neural, tmp_path):
    _, _, scenes = tiny
    dev = tmp_path / "dev.jsonl"
    lines = [
        {"id": "a", "text": "how many red things", "task": "count", "program": "scene filter_color[red] count"},
        {"id": "b", "text": "grab the mug that is a coke", "task": "grasp",
         "program": "scene filter_category[mug] filter_category[can_coke] unique grasp"},  # executes nowhere
        {"id": "c", "text": "how many things in all", "task": "count", "program": "scene count"},
    ]
    dev.write_text("".join(json.dumps(x) + "\n" for x in lines))
    answer = {"how many red things": "scene filter_color[red] filter_color[red] count",  # equivalent
              "how many things in all": None}.get  # no program: a parse failure
    gt, full = _models(answer, neural)
    rows, summary = evaluate(load_dev_set(dev), scenes, gt, full, n_scenes=2)
    assert summary["no_scene"] == ["b"] and rows[1]["scenes"] == [] and rows[1]["gt_accuracy"] is None
    assert rows[0]["gt_accuracy"] == 100.0 and len(rows[0]["scenes"]) == 2
    assert rows[2]["gt_accuracy"] == 0.0 and rows[2]["predicted"] is None and rows[2]["parse_error"]
    assert summary["overall"]["n"] == 2 and summary["overall"]["gt_perception"] == 50.0


def test_sort_targets_compare_as_a_set():
    gold = {"action": "sort", "targets": [1, 3, 4], "relation": None}
    assert answers_match({"action": "sort", "targets": [4, 1, 3], "relation": None}, gold)
    assert not answers_match({"action": "sort", "targets": [4, 1], "relation": None}, gold)
    pp = {"action": "pick_and_place", "targets": [1, 3], "relation": "left"}
    assert not answers_match({**pp, "targets": [3, 1]}, pp)  # pick and reference are ordered


def test_eval_task_prints_the_table_and_writes_per_instruction_json(tiny, neural, monkeypatch, capsys):
    from nsman.eval import vqa
    from nsman.pipelines.evaluate import run

    root, data, _ = tiny
    ref = {it.text: it.program for it in load_dev_set()}
    _, full = _models(ref.get, neural)
    monkeypatch.setattr(vqa, "build_model", lambda cfg, split: (full, "synthetic-gt"))
    cfg = compose_config("eval", root, "task=freeform", "split=val", "task.n_scenes=3", dataset=data)
    out = run(cfg)
    text = capsys.readouterr().out
    assert "| task | n | GT perception % | full pipeline % |" in text and "| **Overall** (mean over instructions) |" in text
    assert "Worst phrasings" in text and "| pick_and_place |" in text
    if out["no_scene"]:
        assert f"WARNING: {len(out['no_scene'])} instruction(s)" in text
    assert out["overall"]["gt_perception"] == 100.0
    assert "parser parser.ckpt)" in text  # task.parser_ckpt=null: the first stage present (none here)
    path = Path(out["out_json"])
    assert path == root / "outputs" / "freeform" / "mini_val.json"
    saved = json.loads(path.read_text())
    assert len(saved["instructions"]) == out["n"] and saved["overall"]["gt_perception"] == 100.0


def test_missing_checkpoint_is_a_clear_message(tmp_path, capsys):
    from nsman.pipelines.evaluate import run

    cfg = compose_config("eval", tmp_path, "task=freeform", dataset=tmp_path / "data" / "mini")
    with pytest.raises(SystemExit) as e:
        run(cfg)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err and "grounders_ckpt" in err and "python train.py stage=grounders" in err
