"""nsman.data.hots_import: a HOTS-layout root (the fixture of tests/fixtures/hots) as one of our datasets, read by the
datasets' own loaders, reused when imported again, refused when the root or a file is wrong."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from nsman.checkpoint import ConfigError
from nsman.data.features import feature_cache_path, load_feature_cache
from nsman.data.format_problems import DataFormatError
from nsman.data.grounding import build_split
from nsman.data.hots import HOTSScenes, hots_root
from nsman.data.hots_import import import_hots
from nsman.scene.dataset import load_meta, load_scenes, scene_dirs

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "hots" / "HOTS_v1"


@pytest.fixture(scope="module")
def imported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("import") / "hots"
    import_hots(FIXTURE, out)
    return out


def test_the_splits_are_the_loaders_finetune_and_test_scenes(imported):
    meta = load_meta(imported)
    assert meta["imported_from"] == str(hots_root(FIXTURE).resolve()) and meta["questions"] is None
    for split, hots_split in (("train", "finetune"), ("val", "test")):
        want = HOTSScenes(FIXTURE, hots_split).scene_ids
        assert [d.name for d in scene_dirs(imported, split, meta=meta)] == sorted(want) == meta["scene_ids"][split]


def test_scene_graphs_and_features_follow_the_instance_masks(imported):
    for split, hots_split in (("train", "finetune"), ("val", "test")):
        graphs = load_scenes(imported, split)
        cache = load_feature_cache(feature_cache_path(imported, "efficientnet_lite0", "gt", split))
        assert cache.meta["segmentation"] == "gt" and cache.meta["grasp"] == "none" and cache.dim == 1280
        for scene in HOTSScenes(FIXTURE, hots_split):
            g, f = graphs[scene.scene_id], cache.scenes[scene.scene_id]
            assert g == scene.graph  # the loader's graph, attributes from the catalogue
            assert f.object_ids.tolist() == list(scene.graph.ids) and f.visual.shape == (len(scene.masks), 1280)
            assert torch.allclose(f.boxes, torch.tensor(scene.graph.boxes, dtype=torch.float32))
            assert f.grasps is None and bool((f.visual.abs().sum(1) > 0).all())  # one feature row per mask
        # what the grounders' datamodule reads: every object matched, labels from the catalogue
        s = build_split(imported, split, cache, with_positives=False)
        assert bool(s.matched.all()) and int((s.labels["category"] >= 0).sum()) == len(s.matched)


def test_an_import_is_reused_and_another_root_is_refused(imported, tmp_path):
    stamp = {p: p.stat().st_mtime_ns for p in imported.rglob("*") if p.is_file()}
    import_hots(FIXTURE, imported)  # same root, same options: nothing written
    assert {p: p.stat().st_mtime_ns for p in imported.rglob("*") if p.is_file()} == stamp
    other = tmp_path / "HOTS_v1"
    shutil.copytree(FIXTURE, other)
    with pytest.raises(ConfigError, match=f"imported from {hots_root(FIXTURE).resolve()}.*delete {imported}"):
        import_hots(other, imported)
    with pytest.raises(ConfigError, match="imported from"):
        import_hots(FIXTURE, imported, seed=1)  # another split is another import


def test_a_bad_root_is_refused_before_anything_is_written(tmp_path):
    root = tmp_path / "HOTS_v1"
    shutil.copytree(FIXTURE, root)
    (root / "scene" / "ObjectDetection" / "class_names.txt").unlink()
    with pytest.raises(DataFormatError, match="class_names.txt"):
        import_hots(root, tmp_path / "hots")
    assert not (tmp_path / "hots").exists()
