"""CLIPBackend on a tiny randomly initialised open_clip model saved to tmp_path (nothing downloaded):
loading from a local weights path, shapes, programs through the executor with spatial steps delegated,
the crop options, caching, error messages, and — with deterministic stand-in encoders where an object's
crop embedding is the text embedding of its true words — that filter / query / same ground right
(vocabulary values, held-out synonyms, instance names, and an unknown word embedded as it is)."""

from __future__ import annotations

import json
import re
import sys
from collections import Counter

import numpy as np
import pytest
import torch

from nsman.checkpoint import ConfigError, MissingInput
from nsman.domain.vocabulary import vocabulary
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.dsl.program import parse_program
from nsman.models.clip_grounder import CLIPBackend, MissingDependency, object_crop
from nsman.models.nsman import NSMAN
from nsman.scene.dataset import ImageError
from nsman.scene.graph import SceneGraph, SceneObject

torch.set_num_threads(1)  # the CPU is shared

MODEL = "nsman-tiny-clip"
TINY = {"embed_dim": 16,
        "vision_cfg": {"image_size": 32, "layers": 1, "width": 32, "head_width": 16, "patch_size": 16},
        "text_cfg": {"context_length": 32, "vocab_size": 49408, "width": 32, "heads": 2, "layers": 1}}

# id, instance, category, colour (scene graph), material, pixel colour, x (normalised), words the stand-in
# image encoder sees in its crop (weights); object 3 is a crimson can whose labelled colour is red
OBJECTS = [
    (1, "mug_red", "mug", "red", "ceramic", (220, 20, 20), -0.4, {"red": 1, "mug": 1, "ceramic": 1}),
    (2, "bowl_green", "bowl", "green", "ceramic", (20, 200, 20), -0.1, {"green": 1, "bowl": 1, "ceramic": 1}),
    (3, "can_coke", "soda_can", "red", "aluminium", (150, 0, 40), 0.2,
     {"crimson": 2, "red": 1, "soda can": 1, "coca-cola": 1, "aluminium": 1}),
    (4, "can_pepsi", "soda_can", "blue", "aluminium", (20, 20, 220), 0.45,
     {"blue": 1, "soda can": 1, "pepsi": 1, "aluminium": 1}),
]
H, W = 96, 128


def toy(scene_id: str = "val_000000"):
    """(scene graph, rgb, instance-id mask): four coloured rectangles on a grey table, left to right."""
    rgb = np.full((H, W, 3), (170, 165, 160), np.uint8)
    ids = np.zeros((H, W), np.uint8)
    objs = []
    for oid, inst, cat, col, mat, pix, x, _ in OBJECTS:
        u0 = int((x + 0.5) * W) - 10
        v0, v1, u1 = 30, 60, u0 + 16
        rgb[v0:v1, u0:u1] = pix
        ids[v0:v1, u0:u1] = oid
        objs.append(SceneObject(oid, inst, cat, col, mat, (x, 0.5, 0.1, 0.08, 0.1, 0.2), bbox2d=(u0, v0, u1, v1)))
    return SceneGraph(tuple(objs), scene_id=scene_id), rgb, ids


@pytest.fixture(scope="module")
def tiny_clip(tmp_path_factory):
    """(weights file, model config file) of a tiny random open_clip model, built here."""
    open_clip = pytest.importorskip("open_clip", reason="the CLIP grounder needs open_clip_torch")
    d = tmp_path_factory.mktemp("clip")
    cfg = d / f"{MODEL}.json"
    cfg.write_text(json.dumps(TINY))
    open_clip.add_model_config(cfg)
    torch.manual_seed(0)
    model = open_clip.create_model(MODEL, pretrained=None, pretrained_text=False)
    weights = d / "tiny_clip.pt"
    torch.save(model.state_dict(), weights)
    return weights, cfg


def backend_for(tiny_clip, images=None, **kw) -> CLIPBackend:
    weights, cfg = tiny_clip
    return CLIPBackend(weights, MODEL, model_config=cfg, images=images, **kw)


@pytest.fixture
def scene_and_backend(tiny_clip):
    scene, rgb, ids = toy()
    return scene, backend_for(tiny_clip, {scene.scene_id: (rgb, ids)})


# ------------------------------------------------------------------------------------------ the real model
def test_local_weights_load_and_embed_with_the_right_shapes(tiny_clip, scene_and_backend):
    scene, b = scene_and_backend
    img = b.image_embeddings(scene)
    assert img.shape == (4, TINY["embed_dim"])
    assert torch.allclose(img.norm(dim=1), torch.ones(4), atol=1e-5)
    txt = b.text_embeddings("color", ["red", "blue", "crimson"])
    assert txt.shape == (3, TINY["embed_dim"])
    p = b.probabilities(img, "color", [b.value_word("color", v) for v in b.values("color")])
    assert p.shape == (4, len(vocabulary().values("color")))
    assert np.allclose(p.sum(1), 1.0, atol=1e-5)
    assert b.ref_scores(scene, "the red mug").shape == (4,) and b.ground(scene, "the red mug") in {1, 2, 3, 4}
    # the weights really come from the file: other weights, other embeddings
    other = tiny_clip[0].parent / "other.pt"
    torch.save({k: v + 0.05 if v.is_floating_point() else v for k, v in b.model.state_dict().items()}, other)
    b2 = CLIPBackend(other, MODEL, model_config=tiny_clip[1], images=b.images)
    assert not torch.allclose(b2.image_embeddings(scene), img)


def test_programs_run_through_the_executor_with_spatial_steps_delegated(scene_and_backend):
    scene, b = scene_and_backend
    for prog in ("scene filter_color[red] count", "scene filter_category[mug] filter_material[ceramic] exist",
                 "scene filter_color[crimson] count", "scene filter_category[coca-cola] count"):
        r = execute(prog, scene, b)
        assert r.ok, r.failure
        assert r.answer in range(5) or r.answer in (True, False)
        assert [t.step.name for t in r.trace] == [s.name for s in r.program.steps]
    # a query answers a vocabulary value, whatever the random weights
    g = b.bind(scene)
    assert g.query("color", 0) in vocabulary().values("color")
    assert g.query("category", 2) in vocabulary().values("category")
    # spatial steps: the wrapped SymbolicBackend's heuristics, exactly
    spatial = ("scene locate[left] relate[right] count", "scene locate[left] scene locate[right] hyper_relate[closer] count",
               "scene locate[rightmost] relate[to the left of] locate[front] grasp")
    for prog in spatial:
        assert execute(prog, scene, b).answer == execute(prog, scene, SymbolicBackend()).answer
    g = b.bind(scene)
    assert (g.relate("right", 1) == scene.relation("right")[:, 1]).all()
    assert g.resolve_relation("to the left of") == "left"
    # the one inference object takes it as any backend; with_backend too
    out, graph, err = NSMAN(None, b).execute(parse_program("scene filter_category[mug] count"), scene)
    assert err is None and out.ok and graph is scene
    assert NSMAN(None, SymbolicBackend()).with_backend(b).backend is b


# ------------------------------------------------------------------------------------------ deterministic encoders
KNOWN = sorted({*(w for o in OBJECTS for w in o[7])} | {w.replace("_", " ") for k in ("category", "color", "material")
                                                         for w in vocabulary().values(k)}
               | {c.all_words[0] for c in vocabulary().concepts("open").values() if c.all_words}, key=len, reverse=True)
DIM = {w: i for i, w in enumerate(sorted(KNOWN))}
MEAN = torch.tensor((0.48145466, 0.4578275, 0.40821073)).view(3, 1, 1)
STD = torch.tensor((0.26862954, 0.26130258, 0.27577711)).view(3, 1, 1)


def word_in(text: str) -> str | None:
    """The longest known word of a prompt (whole words)."""
    return next((w for w in KNOWN if re.search(rf"(?<![\w-]){re.escape(w)}(?![\w-])", text)), None)


class StandIn:
    """Deterministic encoders: a prompt embeds as the one-hot of its concept word; a crop as the normalised
    weighted sum of its object's words (the object found by its centre pixel's colour)."""

    def __init__(self, b: CLIPBackend):
        self.texts: list[str] = []
        self.image_calls: list[int] = []
        b.tokenizer = self.tokenize
        b.model.encode_text = self.encode_text
        b.model.encode_image = self.encode_image

    def tokenize(self, texts):
        start = len(self.texts)
        self.texts += list(texts)
        return torch.arange(start, start + len(texts))[:, None]

    def encode_text(self, tokens):
        out = torch.zeros(len(tokens), len(DIM))
        for row, i in enumerate(tokens[:, 0].tolist()):
            w = word_in(self.texts[i])
            if w is not None:
                out[row, DIM[w]] = 1.0
        return out

    def encode_image(self, batch):
        self.image_calls.append(len(batch))
        out = torch.zeros(len(batch), len(DIM))
        pix = ((batch * STD + MEAN) * 255)[:, :, batch.shape[2] // 2, batch.shape[3] // 2]
        for row, p in enumerate(pix):
            obj = min(OBJECTS, key=lambda o: float(((p - torch.tensor(o[5], dtype=torch.float)) ** 2).sum()))
            for w, k in obj[7].items():
                out[row, DIM[w]] = k
        return out


AGREE = [  # programs whose answers the stand-in grounding must give exactly as the symbolic backend does
    "scene filter_color[red] count",                                    # the crimson can is red among the values
    "scene filter_color[cyan] unique query_category",                   # held-out synonym of blue
    "scene filter_category[coca-cola] unique query_material",           # an instance name
    "scene filter_category[pepsi] unique query_color",
    "scene filter_category[soda drink] count",                          # a synonym of soda_can
    "scene filter_color[green] unique relate[right] filter_material[aluminium] count",
    "scene filter_category[mug] unique same_material count",
    "scene filter_category[soda_can] locate[left] query_color",
    "scene filter_category[bowl] unique query_color",
    "scene filter_material[porcelain] filter_color[red] exist",
    "scene filter_color[purple] exist",
]


@pytest.mark.parametrize("rule", ["argmax", "threshold"])
def test_filter_query_same_ground_the_true_concepts(tiny_clip, rule):
    scene, rgb, ids = toy()
    b = backend_for(tiny_clip, {scene.scene_id: (rgb, ids)}, rule=rule, threshold=0.5)
    StandIn(b)
    sym = SymbolicBackend()
    for prog in AGREE:
        r, want = execute(prog, scene, b), execute(prog, scene, sym)
        assert want.ok, (prog, want.failure)
        assert r.ok and r.answer == want.answer, (prog, r.failure, r.answer, want.answer)
    g = b.bind(scene)
    assert [g.query("color", i) for i in range(4)] == ["red", "green", "red", "blue"]
    assert [g.query("category", i) for i in range(4)] == ["mug", "bowl", "soda_can", "soda_can"]
    everything = np.ones(4, bool)
    assert g.filter("category", everything, "pepsi").tolist() == [False, False, False, True]
    assert g.filter("color", np.array([True, True, False, True]), "red").tolist() == [True, False, False, False]
    # a word the vocabulary does not know is embedded as it is and competes with the colour values
    assert g.filter("color", everything, "crimson").tolist() == [False, False, True, False]
    assert execute("scene filter_color[crimson] unique query_category", scene, b).answer == "soda_can"
    assert execute("scene filter_color[crimson] count", scene, sym).answer == 2  # symbolic: the colour lexicon's red
    assert not execute("scene filter_color[zebra] unique", scene, sym).ok  # symbolic: an unknown word


def test_text_and_image_encoders_run_once_per_word_and_per_scene(tiny_clip):
    scene, rgb, ids = toy()
    b = backend_for(tiny_clip, {scene.scene_id: (rgb, ids)})
    enc = StandIn(b)
    for _ in range(2):
        for prog in AGREE:
            execute(prog, scene, b)
    counts = Counter(enc.texts)
    assert counts and max(counts.values()) == 1, counts.most_common(3)
    assert enc.image_calls == [4]  # one batch of the scene's four crops, then the cache
    n_texts = len(enc.texts)
    execute("scene filter_color[red] filter_color[crimson] count", scene, b)
    assert len(enc.texts) == n_texts + len(b.templates["color"])  # only the new word
    # another scene id: its crops are embedded (once)
    other, rgb2, ids2 = toy("val_000001")
    b.images.images[other.scene_id] = (rgb2, ids2)
    execute("scene filter_color[red] count", other, b)
    execute("scene filter_color[blue] count", other, b)
    assert enc.image_calls == [4, 4]


def test_images_are_read_from_the_dataset_folder(tiny_clip, tmp_path):
    import cv2

    scene, rgb, ids = toy("val_000007")
    d = tmp_path / "data" / "scenes" / "val" / "val_000007"
    d.mkdir(parents=True)
    cv2.imwrite(str(d / "rgb.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(d / "mask.png"), ids)
    from_disk = backend_for(tiny_clip, dataset_dir=tmp_path / "data").image_embeddings(scene)
    given = backend_for(tiny_clip, {scene.scene_id: (rgb, ids)}).image_embeddings(scene)
    assert torch.allclose(from_disk, given, atol=1e-5)


# ------------------------------------------------------------------------------------------ crops
def test_crop_is_square_with_margin_and_the_background_option():
    rgb = np.zeros((50, 60, 3), np.uint8)
    rgb[..., 1] = 77  # the "table"
    mask = np.zeros((50, 60), bool)
    mask[10:30, 20:30] = True  # 20 high, 10 wide
    rgb[mask] = (200, 10, 10)
    grey = object_crop(rgb, mask, margin=0.1, background="grey")
    side = int(np.ceil(20 * 1.2))
    assert grey.shape == (side, side, 3)
    c = side // 2
    assert tuple(grey[c, c]) == (200, 10, 10)
    assert tuple(grey[c, 1]) == (128, 128, 128)  # beside the object, inside the image: greyed
    keep = object_crop(rgb, mask, margin=0.1, background="keep")
    assert tuple(keep[c, 1]) == (0, 77, 0)  # the table kept
    assert tuple(object_crop(rgb, mask, background="black")[c, 1]) == (0, 0, 0)
    # no mask pixels: the 2D box, unmasked
    boxed = object_crop(rgb, np.zeros_like(mask), margin=0.0, background="grey", box=(20, 10, 30, 30))
    assert boxed.shape == (20, 20, 3) and tuple(boxed[10, 10]) == (200, 10, 10)
    with pytest.raises(ConfigError, match="background"):
        object_crop(rgb, mask, background="blur")


# ------------------------------------------------------------------------------------------ errors
def test_missing_weights_name_the_path_and_the_setting(tmp_path):
    missing = tmp_path / "nope" / "ViT-B-32.pt"
    with pytest.raises(MissingInput) as e:
        CLIPBackend(missing, "ViT-B-32")
    assert str(missing) in str(e.value) and "grounder.weights=" in str(e.value)
    with pytest.raises(MissingInput, match="no CLIP weights given; set grounder.weights="):
        CLIPBackend(None)


def test_missing_open_clip_names_the_package(tmp_path, monkeypatch):
    weights = tmp_path / "w.pt"
    weights.write_bytes(b"x")
    monkeypatch.setitem(sys.modules, "open_clip", None)  # import open_clip -> ImportError
    with pytest.raises(MissingDependency, match="open_clip_torch"):
        CLIPBackend(weights, "ViT-B-32")


def test_bad_checkpoint_and_unknown_model_are_config_errors(tiny_clip, tmp_path):
    bad = tmp_path / "bad.pt"
    torch.save({"not": torch.zeros(1)}, bad)
    with pytest.raises(ConfigError, match="is no open_clip checkpoint"):
        CLIPBackend(bad, MODEL, model_config=tiny_clip[1])
    with pytest.raises(ConfigError, match="no model config 'no-such-clip'"):
        CLIPBackend(tiny_clip[0], "no-such-clip")
    with pytest.raises(ConfigError, match="rule"):
        backend_for(tiny_clip, rule="vote")


def test_a_scene_without_images_says_how_to_give_them(tiny_clip):
    scene, _, _ = toy()
    b = backend_for(tiny_clip)
    with pytest.raises(ImageError, match="val_000000.*dataset_dir"):
        execute("scene filter_color[red] count", scene, b)
    # a program without attribute steps needs no pixels
    assert execute("scene locate[left] relate[right] count", scene, b).answer == 3
    out, _, err = NSMAN(None, b).execute(parse_program("scene filter_color[red] count"), scene)
    assert out is None and "dataset_dir" in err  # a message, not a traceback


def test_one_config_change_makes_it_the_parser_task_backend(tiny_clip, tmp_path):
    """``task.backend`` as the proposed ``grounder=clip`` option composes it: ``make_backend`` instantiates it."""
    from omegaconf import OmegaConf

    from nsman.eval.parser import make_backend

    weights, cfg_file = tiny_clip
    cfg = OmegaConf.create({
        "paths": {"dataset_dir": str(tmp_path)},
        "grounder": {"_target_": "nsman.models.clip_grounder.CLIPBackend", "weights": str(weights), "model_name": MODEL,
                     "model_config": str(cfg_file), "dataset_dir": "${paths.dataset_dir}", "rule": "threshold",
                     "threshold": 0.4, "spatial": {"_target_": "nsman.dsl.backends.symbolic.SymbolicBackend"}},
        "task": {"backend": "${oc.select:grounder,null}"},
    })
    b = make_backend(cfg)
    assert isinstance(b, CLIPBackend) and isinstance(b.spatial, SymbolicBackend)
    assert b.rule == "threshold" and b.threshold == 0.4 and b.images.dataset_dir == tmp_path
    cfg.grounder = None
    assert isinstance(make_backend(cfg), SymbolicBackend)
