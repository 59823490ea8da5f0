import pytest
import torch

from nsman.data.features import (
    FeatureCache, FeatureCacheError, SceneFeatures, feature_cache_path, load_feature_cache, save_feature_cache,
)


def make_cache(dim=5):
    scenes = {
        f"s{i}": SceneFeatures(f"s{i}", torch.tensor([1, 2, -1]), torch.randn(3, dim), torch.rand(3, 6), torch.rand(3, 5))
        for i in range(2)
    }
    return FeatureCache({"encoder": "cnn", "dim": dim, "segmentation": "gt", "split": "val"}, scenes)


def test_round_trip(tmp_path):
    cache = make_cache()
    p = feature_cache_path(tmp_path, "cnn", "gt", "val")
    save_feature_cache(cache, p)
    back = load_feature_cache(p)
    assert back.dim == 5 and set(back.scenes) == {"s0", "s1"}
    assert torch.allclose(back["s0"].visual, cache.scenes["s0"].visual, atol=1e-2)  # stored as fp16
    assert torch.equal(back["s1"].object_ids, torch.tensor([1, 2, -1]))
    assert list(p.parent.iterdir()) == [p]


def test_errors_name_file_and_field(tmp_path):
    with pytest.raises(FeatureCacheError, match="no such feature cache"):
        load_feature_cache(tmp_path / "x.pt")
    cache = make_cache()
    cache.scenes["s1"].boxes = torch.rand(3, 4)
    p = tmp_path / "bad.pt"
    save_feature_cache(cache, p)
    with pytest.raises(FeatureCacheError, match=r"bad.pt: scenes\['s1'\]\.boxes: shape \(3, 4\)"):
        load_feature_cache(p)
    p.write_bytes(b"junk")
    with pytest.raises(FeatureCacheError, match="bad.pt: cannot read"):
        load_feature_cache(p)
    with pytest.raises(KeyError, match="scene 'zz' is not in the feature cache"):
        make_cache()["zz"]


@pytest.mark.parametrize("case, edit, message", [
    ("meta.dim text", lambda d: d["meta"].update(dim="abc"), r"meta\.dim: expected a positive integer, got 'abc'"),
    ("meta.dim nan", lambda d: d["meta"].update(dim=float("nan")), r"meta\.dim: expected a positive integer, got nan"),
    ("scenes a list", lambda d: d.update(scenes=[1]), r"scenes: expected a mapping scene id -> tensors, got list"),
    ("scenes None", lambda d: d.update(scenes=None), r"scenes: expected a mapping .* got NoneType"),
    ("object_ids a list", lambda d: d["scenes"]["s0"].update(object_ids=[1, 2, -1]),
     r"scenes\['s0'\]\.object_ids: expected a 1-d tensor, got list"),
    ("object_ids 0-d", lambda d: d["scenes"]["s0"].update(object_ids=torch.tensor(1)),
     r"scenes\['s0'\]\.object_ids: expected a 1-d tensor, got a 0-d tensor"),
    ("visual None", lambda d: d["scenes"]["s0"].update(visual=None), r"scenes\['s0'\]\.visual: expected a 2-d tensor, got NoneType"),
    ("grasps a list", lambda d: d["scenes"]["s0"].update(grasps=[1]), r"scenes\['s0'\]\.grasps: expected a 2-d tensor, got list"),
    ("version a tensor", lambda d: d.update(version=torch.tensor([])), r"version: expected 1, got tensor\(\[\]\)"),
    ("scene a tensor", lambda d: d["scenes"].update(s0=torch.zeros(3)), r"scenes\['s0'\]: needs object_ids, visual and boxes"),
])
def test_feature_cache_with_a_malformed_field_is_a_feature_cache_error(tmp_path, case, edit, message):
    """Issue 17 (found by tests/test_fuzz_inputs.py): these were ValueError / AttributeError / IndexError tracebacks."""
    p = tmp_path / "c.pt"
    save_feature_cache(make_cache(), p)
    raw = torch.load(p, weights_only=False)
    edit(raw)
    torch.save(raw, p)
    with pytest.raises(FeatureCacheError, match=message):
        load_feature_cache(p)
