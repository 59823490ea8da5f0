"""The web app's logic without a browser (nsman.app.reasoning): a query gives the tags, the program and
one image per executed step, the same as NSMAN gives; bad input (an empty query, unknown words, a
missing checkpoint, bad PNGs, a missing scene) gives a message, never an exception. The model is the
tiny run of ``tests/conftest.py`` (trained by code in seconds)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from nsman.app.reasoning import Reasoner, Scene, draw_objects  # noqa: E402
from nsman.eval.trace_figure import MASK_COLOUR  # noqa: E402


@pytest.fixture(scope="module")
def reasoner(tiny_run):
    data, ckpts, _ = tiny_run
    return Reasoner(ckpts, data)


def test_loads_the_tiny_run(reasoner, tiny_run):
    assert reasoner.parser_error is None and reasoner.grounders_error is None
    assert reasoner.parser_ckpt.name == "parser.ckpt"  # no reinforce.ckpt in the tiny run: the next one
    assert reasoner.feature_source == ("synthetic", "gt")
    assert reasoner.splits() == ["val"]  # only the val scenes are rendered (rgb.png)
    assert len(reasoner.scene_ids("val")) == 2 and all(s.startswith("sampled_val_") for s in reasoner.scene_ids("val"))
    assert "parser.ckpt" in reasoner.status and "synthetic-gt" in reasoner.status
    assert reasoner.questions("val", reasoner.scene_ids("val")[0]), "the scene's dataset questions are offered as examples"


def test_a_query_gives_tags_program_and_one_image_per_step(reasoner, tiny_run, app_question):
    from nsman.data.features import load_feature_cache
    from nsman.models.nsman import NSMAN

    data, ckpts, features = tiny_run
    rec = app_question
    scene = reasoner.dataset_scene("val", rec["scene_id"])
    assert scene.rgb.shape == (240, 320, 3) and scene.mask.shape == (240, 320) and scene.neural is not None
    view = reasoner.ask(scene, rec["question"])

    # the one inference path: the same program, steps and answer as NSMAN over the same checkpoints
    cache = load_feature_cache(features)
    expected = NSMAN.from_checkpoints(ckpts / "tagger.ckpt", ckpts / "parser.ckpt", ckpts / "grounders.ckpt",
                                      features=cache.scenes)
    expected.n_best = reasoner.n_best
    want = expected.answer(cache[rec["scene_id"]], rec["question"])
    assert view.ok and view.program == str(want.program)
    assert view.words == list(want.words) and view.tags == list(want.tags)
    assert len(view.steps) == len(want.trace)
    assert [c.split(" → ")[0] for _, c in view.steps] == [f"{t.index}. {t.step}" for t in want.trace]
    assert "program:" in view.trace and view.backend == "neural grounders"
    assert all(k in (None, "CAT", "COL", "MAT", "REL", "LOC", "HREL") for _, k in view.highlighted)
    for img, _ in view.steps:  # a titled panel: the step above the image, its value below
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[1] == 480 and img.shape[0] > 360
    # the first step (scene) outputs every object: its panel is tinted where the objects are
    first = next(t for t in want.trace if t.step.name == "scene")
    assert first.output and any(int(i) in np.unique(scene.mask) for i in first.output)

    gt = reasoner.ask(scene, rec["question"], gt_perception=True)
    assert gt.program and gt.steps and gt.backend.startswith("GT perception")
    # an answer, or a failure explained (the dialogue's question back) and drawn as a last panel
    assert gt.message and not gt.message.startswith("⚠")
    assert gt.ok or gt.steps[-1][1].startswith("FAILED")


def test_objects_are_masked_and_boxed(reasoner):
    import cv2

    scene = reasoner.dataset_scene("val", reasoner.scene_ids("val")[0])
    oid = int(next(i for i in np.unique(scene.mask) if i))
    img = draw_objects(scene, [oid])
    plain = draw_objects(scene, [])
    assert img.shape == plain.shape == (360, 480, 3)
    ys, xs = np.nonzero(cv2.resize(scene.mask, (480, 360), interpolation=cv2.INTER_NEAREST) == oid)
    changed = np.abs(img.astype(int) - plain.astype(int)).sum(-1) > 30
    assert changed[ys, xs].mean() > 0.5, "the object's pixels are tinted"
    blue = np.asarray(MASK_COLOUR) * 255
    assert (np.abs(img.astype(float) - blue).sum(-1) < 60).sum() > 20, "outline and box in the step colour"


@pytest.mark.parametrize("text, says", [
    ("", "type a question"),
    ("   ", "type a question"),
    ("florp zindle wug?", "don't know the word"),
])
def test_bad_queries_give_a_message(reasoner, text, says):
    scene = reasoner.dataset_scene("val", reasoner.scene_ids("val")[0])
    for gt in (False, True):
        view = reasoner.ask(scene, text, gt_perception=gt)
        assert not view.ok and says in view.message
        assert "Traceback" not in view.message


def test_no_scene_and_missing_scene_give_a_message(reasoner):
    assert "pick a scene" in reasoner.ask(None, "how many mugs are there?").message
    with pytest.raises(Exception, match="no such scene folder"):  # the page catches it and shows the message
        reasoner.dataset_scene("val", "val_999999")


def test_a_missing_checkpoint_is_a_message(tmp_path, tiny_run):
    data, ckpts, _ = tiny_run
    r = Reasoner(tmp_path / "nowhere", data)
    assert "missing" in r.status and "make demo" in r.status
    scene = r.dataset_scene("val", r.scene_ids("val")[0])  # the scene still shows
    view = r.ask(scene, "How many mugs are there?")
    assert not view.ok and "tagger.ckpt: missing" in view.message
    # grounders missing only: GT perception still answers, the neural backend says why not
    only_parser = tmp_path / "parser_only"
    only_parser.mkdir()
    for name in ("tagger.ckpt", "parser.ckpt"):
        (only_parser / name).symlink_to(ckpts / name)
    r = Reasoner(only_parser, data)
    assert r.parser_error is None and "grounders.ckpt: missing" in r.grounders_error
    scene = r.dataset_scene("val", r.scene_ids("val")[0])
    assert "grounders.ckpt: missing" in r.ask(scene, "How many mugs are there?").message
    assert r.ask(scene, "How many mugs are there?", gt_perception=True).program.startswith("scene")


def test_an_unreadable_checkpoint_is_a_message(tmp_path, tiny_run):
    data, ckpts, _ = tiny_run
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "tagger.ckpt").write_bytes(b"not a checkpoint")
    (bad / "parser.ckpt").symlink_to(ckpts / "parser.ckpt")
    (bad / "grounders.ckpt").write_text("nor this")
    r = Reasoner(bad, data)
    assert r.parser_error and "tagger.ckpt" in r.parser_error and "Traceback" not in r.parser_error
    assert r.grounders_error and "grounders.ckpt" in r.grounders_error
    assert not r.ask(r.dataset_scene("val", r.scene_ids("val")[0]), "how many mugs?").ok


def test_bad_pngs_give_a_message(reasoner, tiny_run, tmp_path):
    import cv2

    data, _, _ = tiny_run
    d = data / "scenes" / "val" / reasoner.scene_ids("val")[0]
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((10, 12), np.uint16))
    for rgb, depth, says in [
        (None, d / "depth.png", "drop in both images"),
        (text, d / "depth.png", "^notes.png: cannot decode"),  # named as dropped in, not by the server's copy
        (d / "rgb.png", d / "rgb.png", "uint16 depth"),  # an RGB image as the depth
        (d / "rgb.png", small, "meta.json"),  # the tiny dataset has no camera (meta.json) to perceive with
    ]:
        with pytest.raises(Exception, match=says):  # the page catches these and shows the message
            reasoner.uploaded_scene(rgb, depth)


def test_gt_perception_needs_a_dataset_scene(reasoner):
    rgb = np.zeros((240, 320, 3), np.uint8)
    upload = Scene("upload/x", rgb, None, None, neural_error="these grounders read synthetic features")
    assert "needs a dataset scene" in reasoner.ask(upload, "how many mugs?", gt_perception=True).message
    assert "synthetic features" in reasoner.ask(upload, "how many mugs?").message


def test_the_page_builds_on_a_missing_checkpoint(tmp_path):
    from nsman.app.page import build

    demo = build(Reasoner(tmp_path / "nowhere", tmp_path / "no-data"))
    assert demo is not None


def test_a_question_back_is_answered_and_the_program_repaired(reasoner, tiny_run):
    """Fig. 11: a failed ``unique`` asks "the green one or the red one?"; the reply repairs the program."""
    import json
    import re

    data, _, _ = tiny_run
    recs = [json.loads(line) for line in (data / "questions" / "val.jsonl").read_text().splitlines() if line.strip()]
    for rec in recs:
        scene = reasoner.dataset_scene("val", rec["scene_id"])
        view = reasoner.ask(scene, rec["question"], gt_perception=True)
        m = re.search(r"the (\w+) one or the", view.message)
        if view.dialogue is not None and m:
            break
    else:
        pytest.fail("no val question made the dialogue ask which one (fixture too small?)")
    assert not view.ok and "?" in view.message
    assert "type an answer" in reasoner.reply(scene, view.dialogue, " ").message  # still waiting
    after = reasoner.reply(scene, view.dialogue, f"the {m.group(1)} one")
    assert after.message and after.program != view.program and f"[{m.group(1)}]" in after.program
    assert after.steps and "(repaired) program:" in after.trace
    assert "nothing to answer" in reasoner.reply(scene, None, "the red one").message
