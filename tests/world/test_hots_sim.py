"""The HOTS-like stand-in domain (issue 18, Table 3): HOTS instances as world assets, the ``hots`` look,
``data=hots_sim`` and its export in the released HOTS layout, read back by :mod:`nsman.data.hots`.

Kept small: one SynHOTS scene (320 x 240) and three hots_sim scenes (160 x 120) through the real entry points.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest

from nsman.domain.catalogue import hots, hots_sim, synhots
from nsman.world.dataset import GenConfig, run
from tests.world.test_dataset import compose_cfg

ROOT = Path(__file__).resolve().parents[2]

# sha256 of the files of scene val_000000 of data=mini (320 x 240, seed 0), rendered by the generator before
# the look option existed (commit 8021a9b, mujoco 4.0.1, MUJOCO_GL=egl on Mesa llvmpipe); they are also the
# files of data/mini/scenes/val/val_000000 in the mini dataset generated then. meta.json: a 0 / 1 / 0 split run.
SYNHOTS_VAL0 = {
    "scenes/val/val_000000/depth.png": "4d56d376db8780c4a89079a551259893e56db5613d5904a84d586533f32c6883",
    "scenes/val/val_000000/mask.png": "7c6a819e32d3d67a1008ebbc8f2a1f428458bca0d4906f3bb9a83744cf17a6a2",
    "scenes/val/val_000000/rgb.png": "f471f26d60bc9e54afb530b617c6e515f1bae1fa634fe7d251b0cfcfe0ec5740",
    "scenes/val/val_000000/scene.json": "55863a9d1fd02839a0a759846760842fe96b2939897a53f06c1d4508719a4273",
    "meta.json": "2a995a754d6ff56009bb52a6169b06ad8b6acdb4d15069370958065468b0fa8a",
}
PINNED_ENGINE = mujoco.__version__ == "4.0.1" and os.environ.get("MUJOCO_GL", "egl") == "egl"


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def synhots_one(tmp_path_factory):
    out = tmp_path_factory.mktemp("syn")
    run(compose_cfg(out, 0, 1, 0, workers=1))
    return out


@pytest.mark.skipif(not PINNED_ENGINE, reason="hashes recorded with mujoco 4.0.1 and MUJOCO_GL=egl")
def test_default_look_and_catalogue_render_synhots_byte_for_byte(synhots_one):
    got = {rel: _sha(synhots_one / rel) for rel in SYNHOTS_VAL0}
    assert got == SYNHOTS_VAL0


def test_default_identity_has_no_new_keys(synhots_one):
    """A SynHOTS dataset's meta.json config is what it was (old datasets resume); hots_sim's names both options."""
    meta = json.loads((synhots_one / "meta.json").read_text())
    assert "catalogue" not in meta["config"] and "look" not in meta["config"] and "scene_look" not in meta
    g = GenConfig.from_cfg(_hots_cfg(Path("/nonexistent")))
    assert g.identity()["catalogue"] == "hots" and g.identity()["look"] == "hots"


def _hots_cfg(out: Path, **extra) -> dict:
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = compose(config_name="generate", overrides=["data=hots_sim", f"out_dir={out}",
                                                          *[f"{k}={v}" for k, v in extra.items()]])
    return OmegaConf.to_container(cfg, resolve=True)


def test_hots_sim_preset():
    cfg = _hots_cfg(Path("/nonexistent"))
    g = GenConfig.from_cfg(cfg)
    assert dict(g.splits) == {"train": 22, "val": 86, "gen_test": 0}  # HOTS: 22 fine-tune + 86 test
    assert (g.catalogue, g.look) == ("hots", "hots") and cfg["data"]["export"] == "hots"
    for key, bad in (("catalogue", "ikea"), ("look", "noir")):
        cfg = _hots_cfg(Path("/nonexistent"), **{f"data.{key}": bad})
        with pytest.raises(ValueError, match=f"data.{key}: '{bad}'"):
            GenConfig.from_cfg(cfg)


@pytest.fixture(scope="module")
def hots_ds(tmp_path_factory):
    """``python scripts/generate_data.py data=hots_sim`` with 1 + 2 scenes at 160 x 120: scenes, questions, export."""
    out = tmp_path_factory.mktemp("hots") / "hots_sim"
    args = [sys.executable, str(ROOT / "scripts" / "generate_data.py"), "data=hots_sim", f"out_dir={out}",
            "data.splits.train=1", "data.splits.val=2", "data.image.width=160", "data.image.height=120",
            "data.per_scene=4", "workers=1", "progress=false", f"hydra.run.dir={out.parent / 'hydra'}"]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    subprocess.run(args, cwd=ROOT, env=env, check=True, capture_output=True, timeout=300)
    return out


def test_hots_instances_have_shapes_at_their_sizes_with_catalogue_attributes():
    from nsman.world.assets import catalogue_assets

    cat = hots_sim()
    assert [(i.name, i.category, i.color, i.material) for i in cat] == [
        (i.name, i.category, i.color, i.material) for i in hots()]
    assets = catalogue_assets(cat)
    for a in assets:
        lo, hi = a.vertices.min(0), a.vertices.max(0)
        np.testing.assert_allclose(hi - lo, a.instance.dims, atol=1e-6, err_msg=a.instance.name)
        assert 0.005 <= min(a.instance.dims) and max(a.instance.dims) <= 0.45, a.instance.name
    shared = {i.shape for i in synhots()}
    assert {i.shape for i in cat} - shared == {"monitor", "stapler"}  # SynHOTS's builders reused elsewhere
    glass = next(a for a in assets if a.instance.name == "cup_glass")
    assert glass.parts[0].look.params()["alpha"] < 0.7  # colour "transparent" renders see-through


def test_hots_dataset_objects_and_attributes_round_trip(hots_ds):
    from nsman.scene.dataset import load_scenes

    meta = json.loads((hots_ds / "meta.json").read_text())
    assert meta["catalogue_name"] == "hots_sim" and [c["instance"] for c in meta["catalogue"]] == [i.name for i in hots()]
    assert meta["camera"]["width"] == 160 and meta["camera"]["fovy_deg"] == 45.0
    assert meta["scene_look"]["name"] == "hots"
    cat = hots()
    n = 0
    for split in ("train", "val"):
        for sc in load_scenes(hots_ds, split).values():
            for o in sc.objects:
                inst = cat[o.instance]
                assert (o.category, o.color, o.material) == (inst.category, inst.color, inst.material)
                n += 1
    assert n >= 3 * 6  # n_objects [6, 12]
    for split in ("train", "val"):  # questions as for SynHOTS
        assert len((hots_ds / "questions" / f"{split}.jsonl").read_text().splitlines()) >= 4


def test_hots_look_differs_from_synhots_on_one_layout():
    """The same layout (hots instances) under both looks: the same physics, a different picture and a noisy depth."""
    from nsman.scene.sample import LayoutConfig, sample_layout
    from nsman.world.looks import HOTS, SYNHOTS
    from nsman.world.render import RenderConfig, SceneRenderer

    layout = sample_layout(5, LayoutConfig(n_objects=8), hots_sim(), scene_id="val_000001")
    outs = {}
    for look in (SYNHOTS, HOTS):
        with SceneRenderer(RenderConfig(width=160, height=120, shadows=False, look=look), catalogue=hots_sim()) as r:
            outs[look.name] = r.render(layout, variant=1)
            clean = None
            if look is HOTS:  # the same view without the sensor: what the noise is measured against
                from dataclasses import replace

                r.cfg = replace(r.cfg, look=replace(HOTS, depth_noise=0.0, depth_holes=0.0, depth_edge_dropout=0.0,
                                                    rgb_noise=0.0))
                clean = r.render(layout, variant=1)
    syn, hot = outs["synhots"], outs["hots"]
    np.testing.assert_allclose([o.box for o in syn.scene.objects], [o.box for o in hot.scene.objects], atol=1e-9)
    assert np.abs(syn.rgb.astype(int) - hot.rgb.astype(int)).mean() > 15  # other light, table, camera
    assert abs(float(syn.rgb.mean()) - float(hot.rgb.mean())) > 5
    assert (syn.depth_mm > 0).all()  # SynHOTS: a perfect sensor
    both = (clean.depth_mm > 0) & (hot.depth_mm > 0)
    z = clean.depth_mm[both] / 1000.0
    err = (hot.depth_mm[both].astype(float) - clean.depth_mm[both]) / 1000.0
    assert 0.85 < (err / (HOTS.depth_noise * z**2)).std() < 1.2  # Gaussian, sigma = k z^2 (and mm rounding)
    holes = ((clean.depth_mm > 0) & (hot.depth_mm == 0)).mean()
    assert 0.002 < holes < 0.1  # dropout holes and depth edges


def test_export_validates_and_loads_with_the_hots_reader(hots_ds):
    from nsman.data.hots import HOTSScenes, hots_object_crops, hots_scene_ids, load_hots_scene, validate_hots
    from nsman.scene.dataset import read_image
    from nsman.scene.io import load_scene

    root = hots_ds / "HOTS_v1"
    assert validate_hots(hots_ds) == []  # no error, no warning (hots_root finds HOTS_v1 below the dataset)
    index = json.loads((root / "index.json").read_text())
    assert index["splits_match"]
    names = hots_scene_ids(hots_ds)
    assert len(names) == 3 and all(n.split("_")[0] in ("table", "kitchen", "office", "mix") and
                                   n.endswith("_top_raw_0") for n in names)
    for name in names:
        rec = index["scenes"][name]
        src = hots_ds / "scenes" / rec["split"] / rec["scene_id"]
        truth = {o.id: o for o in load_scene(src / "scene.json").objects}
        mask = read_image(src / "mask.png", "mask")
        sc = load_hots_scene(hots_ds, name)
        assert sorted(o.id for o in sc.graph.objects) == sorted(rec["objects"])
        for o, m in zip(sc.graph.objects, sc.masks):
            t = truth[o.id]
            assert (o.instance, o.category, o.color, o.material) == (t.instance, t.category, t.color, t.material)
            assert o.bbox2d == t.bbox2d
            np.testing.assert_array_equal(m, mask == o.id)
        np.testing.assert_array_equal(sc.rgb, read_image(src / "rgb.png", "rgb"))
        np.testing.assert_allclose(sc.depth, read_image(src / "depth.png", "depth") / 1000.0, atol=1e-6)
    # the loader's split is the generator's: train = finetune, val = test
    for split, gen in (("finetune", "train"), ("test", "val")):
        got = sorted(index["scenes"][s]["scene_id"] for s in HOTSScenes(hots_ds, split).scene_ids)
        assert got == sorted(p.name for p in (hots_ds / "scenes" / gen).iterdir()), split
    crops = hots_object_crops(hots_ds)
    assert set(crops) == {"train", "test"} and all(c.instance in hots() for s in crops.values() for c in s)
    assert cv2.imread(str(crops["train"][0].path)) is not None


def test_resume_refuses_other_look_settings(hots_ds, monkeypatch):
    """The look's settings are in meta.json: a dataset is not resumed with changed looks.py values."""
    from dataclasses import replace

    from nsman.checkpoint import ConfigError
    from nsman.world import looks
    from nsman.world.dataset import write_meta

    g = GenConfig.from_cfg(_hots_cfg(hots_ds, **{"data.splits.train": 1, "data.splits.val": 2, "data.image.width": 160,
                                                  "data.image.height": 120, "data.per_scene": 4}))
    before = (hots_ds / "meta.json").read_bytes()
    write_meta(g, hots_ds)  # the same settings: accepted, unchanged
    assert (hots_ds / "meta.json").read_bytes() == before
    monkeypatch.setitem(looks.LOOKS, "hots", replace(looks.HOTS, depth_noise=0.01))
    with pytest.raises(ConfigError, match="other 'hots' look settings"):
        write_meta(g, hots_ds)


def test_export_of_a_synhots_dataset_names_the_instance(synhots_one):
    from nsman.checkpoint import ConfigError
    from nsman.data.hots_export import export_hots

    with pytest.raises(ConfigError, match=r"scene.json: object \d+ is '\w+', not a HOTS catalogue instance"):
        export_hots(synhots_one)
    assert not (synhots_one / "HOTS_v1").exists()


def test_export_names_follow_the_loader_split_rule():
    from nsman.data.hots import hots_splits
    from nsman.data.hots_export import assign_names
    from nsman.world.looks import HOTS

    scenes = [(s, f"{s}_{i:06d}", i, HOTS.kind_of(i)) for s, n in (("train", 22), ("val", 86)) for i in range(n)]
    names, match = assign_names(scenes)
    assert match and len(names) == 108
    ft = hots_splits(list(names))["finetune"]
    assert sorted(names[n][1] for n in ft) == sorted(sid for s, sid, _, _ in scenes if s == "train")
