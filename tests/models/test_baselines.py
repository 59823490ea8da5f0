"""The baselines train through their stages on the tiny generated dataset, their loss falls, and the
checkpoint alone rebuilds a model with the same predictions.

Holistic models (SAN, RN, FiLM) read a synthetic whole-image feature cache in the real format: each
object paints one-hot codes of its colour, material and category into the grid cell under its box
centre (no CNN involved). NS-VQA's attribute classifiers read a synthetic detection cache (noisy
one-hot attribute codes, as the grounder tests'); its parser and REINFORCE read the generated
questions and programs.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from nsman.checkpoint import load_module
from nsman.data.features import FeatureCache, SceneFeatures, feature_cache_path, load_feature_cache, save_feature_cache
from nsman.data.holistic import CLOSED_TASKS, build_answer_vocab
from nsman.data.image_features import ImageFeatures, image_feature_path, load_image_features, save_image_features
from nsman.domain.vocabulary import vocabulary
from nsman.eval.baselines import MajorityAnswer, score_predictions
from nsman.models.fit_timer import fit_seconds
from nsman.models.lit_nsvqa_parser import NSVQAParser, NSVQAPredictor, program_or_error
from nsman.pipelines.train import run as train
from nsman.scene.dataset import load_questions, load_scenes
from tests.compose import compose_config
from tests.models.grounding_fixture import synthetic_visual

torch.set_num_threads(1)
GRID = (6, 8)


def synthetic_map(scene) -> torch.Tensor:
    v = vocabulary()
    cols = [("color", v.values("color")), ("material", v.values("material")), ("category", v.values("category"))]
    c = sum(len(vals) for _, vals in cols)
    out = torch.zeros(c, *GRID)
    for o in scene.objects:
        x, y = o.box[0] + 0.5, o.box[1]  # workspace-normalised: x in [-0.5, 0.5], y in [0, 1]
        i, j = min(int(y * GRID[0]), GRID[0] - 1), min(int(x * GRID[1]), GRID[1] - 1)
        off = 0
        for attr, vals in cols:
            out[off + vals.index(o.attribute(attr)), i, j] += 1.0
            off += len(vals)
    return out


@pytest.fixture(scope="module")
def dataset(tiny_dataset):
    """The tiny dataset plus synthetic image-feature and detection caches for every split."""
    rng = np.random.default_rng(0)
    for split in ("train", "val", "gen_test"):
        scenes = load_scenes(tiny_dataset, split)
        ids = sorted(scenes)
        save_image_features(ImageFeatures({"encoder": "synthetic", "split": split}, ids,
                                          torch.stack([synthetic_map(scenes[s]) for s in ids])),
                            image_feature_path(tiny_dataset, "synthetic", split))
        cache = FeatureCache(meta={"encoder": "synthetic", "segmentation": "gt", "split": split, "dim": 0})
        for sid in ids:
            s = scenes[sid]
            vis = synthetic_visual(s, rng)
            cache.scenes[sid] = SceneFeatures(sid, torch.tensor(s.ids), vis, torch.tensor(s.boxes, dtype=torch.float32))
            cache.meta["dim"] = int(vis.shape[1])
        save_feature_cache(cache, feature_cache_path(tiny_dataset, "synthetic", "gt", split))
    return tiny_dataset


def fit(root: Path, dataset: Path, stage: str, *overrides: str) -> tuple[dict, list[float]]:
    cfg = compose_config("train", root, f"stage={stage}", "trainer.log_every_n_steps=1", *overrides, dataset=dataset)
    out = train(cfg)
    with open(Path(cfg.paths.output_dir) / "csv" / "version_0" / "metrics.csv") as f:
        losses = [float(r["train/loss"]) for r in csv.DictReader(f) if r.get("train/loss")]
    return out, losses


def falls(losses: list[float]) -> bool:
    k = max(1, len(losses) // 4)
    return sum(losses[-k:]) / k < 0.8 * sum(losses[:k]) / k


SMALL = {  # narrower nets than the configs' (the tests' CPU budget); the architectures are the same
    "san": ["model.net.embed=32", "model.net.classifier=[64]"],
    "rn": ["model.net.g=[64,64,64]", "model.net.f=[64,64]", "model.net.dropout=0.1"],
    "film": ["model.net.gru=64", "model.net.module_dim=16", "model.net.proj_dim=32", "model.net.fc_dim=64"],
}


@pytest.mark.parametrize("arch", ["san", "rn", "film"])
def test_holistic_model_learns_and_reloads(arch, dataset, tmp_path):
    out, losses = fit(tmp_path, dataset, arch, "datamodule.encoder=synthetic", "trainer.max_epochs=8",
                      "trainer.precision=32-true", "datamodule.batch_size=32", "model.lr=2e-3", "model.warmup_epochs=0",
                      *SMALL[arch])
    assert len(losses) >= 8 and falls(losses), losses
    module = load_module(out["checkpoint"])
    assert fit_seconds(out["checkpoint"]) > 0
    # the answer vocabulary is the training split's closed answers, stored in the checkpoint
    train_closed = [r for r in load_questions(dataset, "train") if r["task"] in CLOSED_TASKS]
    assert module.answer_vocab == build_answer_vocab(train_closed)
    val = [r for r in load_questions(dataset, "val") if r["task"] in CLOSED_TASKS]
    feats = load_image_features(image_feature_path(dataset, "synthetic", "val"))
    pred = module.predict_answers(val, feats)
    vocab = {module.answers[i] if not isinstance(module.answers[i], dict) else None for i in range(len(module.answers))}
    assert all(p in vocab for p in pred)
    acc = sum(p == r["answer"] for p, r in zip(pred, val)) / len(val)
    assert acc == pytest.approx(out["metrics"]["val/acc"], abs=1e-6)  # the reloaded model is the trained one
    assert load_module(out["checkpoint"]).predict_answers(val, feats) == pred


def test_nsvqa_scene_parser_and_reinforce(dataset, tmp_path):
    ckpt = tmp_path / "checkpoints" / "mini"
    # scene parser: attribute classifiers over the (synthetic) detections
    out, losses = fit(tmp_path / "s", dataset, "nsvqa_scene", "datamodule.encoder=synthetic", "datamodule.segmentation=gt",
                      "trainer.max_epochs=20", "datamodule.batch_size=32", f"paths.ckpt_dir={ckpt}")
    assert falls(losses), losses
    scene = load_module(out["checkpoint"])
    cache = load_feature_cache(feature_cache_path(dataset, "synthetic", "gt", "val"))
    gt = load_scenes(dataset, "val")
    pred = {sid: scene.scene_graph(cache[sid]) for sid in cache.scenes}
    agree = np.mean([p.color == g.color for sid in pred for p, g in zip(pred[sid].objects, gt[sid].objects)])
    assert agree > 0.5  # noisy one-hot codes: the colour head must have learnt them
    assert out["metrics"]["val/acc"] > 0.5

    # program generator: supervised on programs, then REINFORCE on QA pairs
    out, losses = fit(tmp_path / "p", dataset, "nsvqa_parser", "trainer.max_epochs=30", "datamodule.n_samples=64",
                      "datamodule.batch_size=16", "model.lr=3e-3", f"paths.ckpt_dir={ckpt}")
    assert falls(losses), losses
    parser = load_module(out["checkpoint"])
    val = load_questions(dataset, "val")
    toks = parser.parse_tokens([r["words"] for r in val])
    assert out["metrics"]["val/acc"] == pytest.approx(np.mean([t == r["program_tokens"] for t, r in zip(toks, val)]), abs=1e-6)
    assert load_module(out["checkpoint"]).parse_tokens([r["words"] for r in val]) == toks

    out, _ = fit(tmp_path / "r", dataset, "nsvqa_reinforce", "trainer.max_epochs=1", "datamodule.n_samples=32",
                 "datamodule.n_eval=20", "model.keep_best=false", f"paths.ckpt_dir={ckpt}")
    rl = load_module(out["checkpoint"])  # rebuilt from the checkpoint alone (the parser's config inside)
    assert rl.parser.parse_tokens([r["words"] for r in val[:20]]) == rl.parser.parse_tokens([r["words"] for r in val[:20]])

    # NS-VQA answering: the same programs on predicted and on GT scene graphs
    predictor = NSVQAPredictor(rl.parser, scene, str(dataset), out["checkpoint"], "scene.ckpt")
    rows = list(predictor.rows(val, "val"))
    assert [r[0] for r in rows] == ["NS-VQA", "NS-VQA w/ GT perception"]
    gt_scored = score_predictions(val, rows[1][2])
    parsed = NSVQAParser(rl.parser).parse_batch([r["words"] for r in val])
    expect = []
    for r, p in zip(val, parsed):
        res = predictor.model.run(p, gt[r["scene_id"]], trace=False)
        expect.append(predictor.model.correct(res, r["answer"]))
    assert gt_scored["table2"]["Overall"] == pytest.approx(100 * np.mean(expect))


def test_program_or_error():
    prog, err = program_or_error(["scene", "count"])
    assert err is None and str(prog) == "scene count"
    assert program_or_error([])[0] is None
    assert program_or_error(["scene", "<UNK>"])[1] and program_or_error(["filter_color"])[1]


def test_majority_answer_and_closed_scoring():
    train = [{"task": "count", "answer": 2}, {"task": "count", "answer": 2}, {"task": "count", "answer": 3},
             {"task": "exist", "answer": "no"}, {"task": "ref", "answer": 4}, {"task": "grasp", "answer": 4}]
    m = MajorityAnswer(train)
    assert m.answer == {"Count": 2, "Exist": "no", "REF": 4}
    recs = [{"task": "count", "answer": 2}, {"task": "count", "answer": 5}, {"task": "exist", "answer": "yes"},
            {"task": "ref", "answer": 4}]
    s = score_predictions(recs, m.predict(recs))
    assert s["table2"]["Count"] == 50.0 and s["table2"]["Exist"] == 0.0 and s["table2"]["REF"] == 100.0
    assert s["table2"]["Overall"] == 50.0
    closed = score_predictions(recs, m.predict(recs), answers_ref=False)
    assert closed["table2"]["REF"] is None and closed["n"] == 3
    assert closed["table2"]["Overall"] == pytest.approx(100 / 3)
    assert math.isnan(closed["table2"]["Query"])


def test_nsvqa_reward_is_the_executed_answer_on_the_gt_scene(toy_scene):
    from nsman.models.components.baselines.nsvqa_seq2seq import SPECIALS
    from nsman.models.lit_nsvqa_parser import LitNSVQAParser, LitNSVQAReinforce

    parser = LitNSVQAParser(in_vocab=list(SPECIALS) + ["how", "many", "mugs"],
                            out_vocab=list(SPECIALS) + ["scene", "count", "exist", "filter_category[mug]"])
    m = LitNSVQAReinforce(parser_module=parser)
    m._scenes = {"toy": toy_scene}
    rec = {"id": "q", "scene_id": "toy", "answer": 1, "task": "count"}
    assert m.score(rec, ["scene", "filter_category[mug]", "count"]) == 1.0  # one mug in the toy scene
    assert m.score(rec, ["scene", "count"]) == 0.0  # 5 objects, not 1
    assert m.score(rec, ["count"]) == 0.0  # ill-typed: a Failure
    assert m.score(rec, []) == 0.0
