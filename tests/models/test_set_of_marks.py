"""Set-of-marks prompting: the marks drawn on the image (pixels at the outlines and labels), the
OpenAI-compatible request (model, messages, the image as a data URL, the expression), reading replies,
and the VLMGrounder / VLMBackend against a local ThreadingHTTPServer on port 0 scripted per test: the
right object, a Failure value or an error string on HTTP 500, a timeout, an unreadable reply."""

from __future__ import annotations

import base64
import io
import json
import time

import numpy as np
import pytest
from PIL import Image

from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.models.set_of_marks import (
    VLMBackend,
    VLMGrounder,
    build_request,
    draw_marks,
    label_anchor,
    outline_of,
    parse_marks,
    parse_value,
)
from nsman.scene.graph import SceneGraph, SceneObject
from tests.chat_endpoint import chat, endpoint_fixture

H, W = 90, 120
TABLE = (90, 110, 130)


def toy():
    """Three objects left to right: a red mug (rectangle), a white bowl (disc), a blue can (L shape)."""
    rgb = np.full((H, W, 3), TABLE, np.uint8)
    ids = np.zeros((H, W), np.uint8)
    ids[20:50, 10:35] = 1
    yy, xx = np.mgrid[:H, :W]
    ids[(yy - 45) ** 2 + (xx - 60) ** 2 <= 14 ** 2] = 2
    ids[20:70, 85:95] = 3
    ids[60:70, 85:112] = 3
    for oid, pix in ((1, (200, 30, 30)), (2, (235, 235, 235)), (3, (30, 30, 200))):
        rgb[ids == oid] = pix
    objs = (SceneObject(1, "mug_red", "mug", "red", "ceramic", (-0.35, 0.5, 0.1, 0.1, 0.1, 0.2)),
            SceneObject(2, "bowl_white", "bowl", "white", "ceramic", (0.0, 0.5, 0.1, 0.12, 0.12, 0.1)),
            SceneObject(3, "can_pepsi", "soda_can", "blue", "aluminium", (0.3, 0.5, 0.1, 0.08, 0.08, 0.3)))
    scene = SceneGraph(objs, scene_id="som_toy")
    masks = np.stack([ids == o.id for o in objs])
    return scene, rgb, ids, masks


endpoint = endpoint_fixture(after_sleep="1")


def text_of(body: dict) -> str:
    return next(p["text"] for p in body["messages"][1]["content"] if p["type"] == "text")


def image_of(body: dict) -> np.ndarray:
    url = next(p["image_url"]["url"] for p in body["messages"][1]["content"] if p["type"] == "image_url")
    assert url.startswith("data:image/png;base64,")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"))


# ------------------------------------------------------------------------------------------ drawing
def test_marks_outline_each_mask_and_label_it_inside():
    scene, rgb, ids, masks = toy()
    marked = draw_marks(rgb, masks)
    img = np.asarray(marked.image)
    assert img.shape == rgb.shape
    assert [m.number for m in marked.marks] == [1, 2, 3] and [m.row for m in marked.marks] == [0, 1, 2]
    in_label = np.zeros((H, W), bool)
    for m in marked.marks:
        x0, y0, x1, y1 = m.label_box
        in_label[y0:y1, x0:x1] = True
    for r, m in enumerate(marked.marks):
        edge = outline_of(masks[r]) & ~in_label
        assert edge.sum() > 10
        assert (img[edge] == (255, 255, 255)).all()  # the outline, on the mask's edge pixels
        assert masks[r][m.anchor[1], m.anchor[0]]  # the label sits inside its mask (the L shape too)
        x0, y0, x1, y1 = m.label_box
        box = img[y0:y1, x0:x1].reshape(-1, 3)
        assert (box == (0, 0, 0)).all(1).mean() > 0.3  # the label's black box ...
        assert (box.min(1) > 200).sum() >= 5  # ... with white (anti-aliased) digits
    untouched = ~in_label & ~np.any([outline_of(m) for m in masks], axis=0)
    assert (img[untouched] == rgb[untouched]).all()  # nothing else changed
    # the L's box centre lies outside it; its label anchor does not
    assert not masks[2][45, 98] and masks[2][label_anchor(masks[2])[::-1]]


def test_only_the_given_rows_are_marked_with_their_scene_numbers():
    _, rgb, _, masks = toy()
    marked = draw_marks(rgb, masks, rows=[2])
    img = np.asarray(marked.image)
    assert marked.numbers == [3] and marked.rows_of([3, 1]) == [2]
    edge0 = outline_of(masks[0])
    assert (img[edge0] == rgb[edge0]).all()  # object 1 is not marked
    # a shrunk image keeps its marks
    small = draw_marks(rgb, masks, max_side=60)
    assert small.image.size == (60, 45) and small.numbers == [1, 2, 3]


def test_the_request_carries_the_model_the_image_and_the_expression():
    _, rgb, _, masks = toy()
    marked = draw_marks(rgb, masks)
    body = build_request("gpt-4o", marked.image, 'Which mark? "the red mug"', max_tokens=20)
    body = json.loads(json.dumps(body))  # JSON-serialisable
    assert body["model"] == "gpt-4o" and body["max_tokens"] == 20 and body["temperature"] == 0.0
    assert [m["role"] for m in body["messages"]] == ["system", "user"]
    assert "the red mug" in text_of(body)
    assert (image_of(body) == np.asarray(marked.image)).all()  # the marked image, lossless


@pytest.mark.parametrize("reply, marks", [
    ("3", [3]), ("marks 2 and 5", [2, 5]), ("[2, 5]", [2, 5]), ("none", []), ("None of them.", []),
    ("Mark 3.", [3]), ("#4", [4]), ("The answer: [4, 1, 4]", [4, 1]), ("There are 2 red objects: marks 3 and 5", [3, 5]),
    ("<think>mark 1 or 2?</think>2", [2]), ("I cannot tell", None), ("7", None), ("2.5", None), ("", None),
])
def test_replies_are_read_into_mark_numbers(reply, marks):
    assert parse_marks(reply, [1, 2, 3, 4, 5]) == marks


def test_free_text_replies_are_read_into_vocabulary_values():
    colours = ("red", "blue", "white", "silver")
    assert parse_value("It is blue.", colours, "color") == "blue"
    assert parse_value("Cyan, I think", colours, "color") == "blue"  # a held-out synonym
    assert parse_value("gray metal", colours, "color") == "silver"
    assert parse_value("no idea", colours, "color") is None
    assert parse_value("a soda can", ("mug", "soda_can"), "category") == "soda_can"


# ------------------------------------------------------------------------------------------ the endpoint
def test_the_grounder_returns_the_object_the_reply_names(endpoint):
    scene, rgb, ids, _ = toy()
    endpoint.script = [chat("Mark 2.")]
    g = VLMGrounder(endpoint.base_url, "vlm-test", images={scene.scene_id: (rgb, ids)}, timeout=5)
    ans = g.ground(scene, "the white bowl")
    assert ans.ok, ans.error
    assert ans.rows == [1] and ans.ids == [2] and ans.object == 2 and ans.reply == "Mark 2."
    (req,) = endpoint.requests
    assert req["path"] == "/v1/chat/completions"
    assert req["body"]["model"] == "vlm-test"
    assert '"the white bowl"' in text_of(req["body"]) and "1, 2, 3" in text_of(req["body"])
    img = image_of(req["body"])
    edge = outline_of(ids == 1)
    assert (img[edge] == (255, 255, 255)).all(1).mean() > 0.8  # the marked image went out
    # the same question again: answered from the cache
    assert g.ground(scene, "the white bowl").object == 2 and len(endpoint.requests) == 1


def test_endpoint_failures_are_error_strings_not_exceptions(endpoint):
    scene, rgb, ids, _ = toy()
    images = {scene.scene_id: (rgb, ids)}
    endpoint.script = [(500, '{"error": {"message": "model overloaded"}}')]
    ans = VLMGrounder(endpoint.base_url, "m", images=images, timeout=5).ground(scene, "the mug")
    assert not ans.ok and ans.object is None
    assert "HTTP 500" in ans.error and "model overloaded" in ans.error
    endpoint.script = [("sleep", 1.5)]
    t0 = time.perf_counter()
    ans = VLMGrounder(endpoint.base_url, "m", images=images, timeout=0.3).ground(scene, "the mug")
    assert "did not answer within 0.3 s" in ans.error and time.perf_counter() - t0 < 1.4
    endpoint.script = [chat("I am not sure which one you mean.")]
    ans = VLMGrounder(endpoint.base_url, "m", images=images, timeout=5).ground(scene, "the mug")
    assert "names no mark of the image (1, 2, 3)" in ans.error
    endpoint.script = [(200, "not json")]
    assert "not JSON" in VLMGrounder(endpoint.base_url, "m", images=images, timeout=5).ground(scene, "x").error
    ans = VLMGrounder("http://127.0.0.1:9/v1", "m", images=images, timeout=1).ground(scene, "the mug")
    assert "cannot reach" in ans.error


def test_the_backend_grounds_program_steps_with_marks_of_the_current_set(endpoint):
    scene, rgb, ids, _ = toy()

    def answer(body):  # a VLM that knows the scene: which marked objects are ...?
        text = text_of(body)
        if "are red" in text:
            return chat("1")
        if 'are a "soda' in text:
            return chat("marks 3")
        if "What is the material" in text:
            return chat("It looks like aluminium.")
        return chat("none")

    endpoint.script = [answer] * 6
    b = VLMBackend(endpoint.base_url, "vlm-test", images={scene.scene_id: (rgb, ids)}, timeout=5)
    prog = "scene filter_color[red] unique relate[right] filter_category[soda drink] unique query_material"
    r = execute(prog, scene, b)
    assert r.ok, r.failure
    assert r.answer == execute(prog, scene, SymbolicBackend()).answer == "aluminium"
    asked = [text_of(q["body"]) for q in endpoint.requests]
    assert len(asked) == 3
    assert asked[0].startswith("Marks in the image: 1, 2, 3.")  # every object
    assert asked[1].startswith("Marks in the image: 2, 3.")  # only the objects right of the mug
    assert '"soda drink"' in asked[1]  # the word as written
    assert "object marked 3" in asked[2]
    assert (image_of(endpoint.requests[1]["body"])[outline_of(ids == 1)] == rgb[outline_of(ids == 1)]).all()


def test_a_failing_endpoint_is_a_failure_of_the_step(endpoint):
    scene, rgb, ids, _ = toy()
    endpoint.script = [chat("1"), (500, "boom")]
    b = VLMBackend(endpoint.base_url, "m", images={scene.scene_id: (rgb, ids)}, timeout=5)
    r = execute("scene filter_color[red] unique relate[right] filter_color[blue] count", scene, b)
    assert not r.ok
    assert r.failure.step == 4 and r.failure.primitive == "filter_color"
    assert "VLM grounder" in r.failure.reason and "HTTP 500" in r.failure.reason
    endpoint.script = [chat("It is a kind of mauve.")]
    r = execute("scene locate[left] query_color", scene, b)
    assert not r.ok and "names no colour of the vocabulary" in r.failure.reason


def test_the_backend_is_built_from_config_and_names_missing_settings():
    from omegaconf import OmegaConf

    from nsman.checkpoint import ConfigError
    from nsman.eval.parser import make_backend

    cfg = OmegaConf.create({"grounder": {"_target_": "nsman.models.set_of_marks.VLMBackend", "base_url": "http://h:1/v1",
                                         "model": "gpt-4o", "timeout": 3, "max_side": 512},
                            "task": {"backend": "${oc.select:grounder,null}"}})
    b = make_backend(cfg)
    assert isinstance(b, VLMBackend) and b.grounder.url == "http://h:1/v1/chat/completions" and b.grounder.timeout == 3
    cfg.grounder.base_url = None
    with pytest.raises(Exception) as e:
        make_backend(cfg)
    assert "grounder.base_url=" in str(e.value)
    with pytest.raises(ConfigError, match="grounder.model="):
        VLMGrounder("http://h:1/v1", "")
