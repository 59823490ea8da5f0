import numpy as np
import pytest

from nsman.domain.catalogue import synhots
from nsman.scene.sample import LayoutConfig, main, sample_layout


def footprints_overlap(a, b):
    return abs(a[0] - b[0]) < (a[3] + b[3]) / 2 and abs(a[1] - b[1]) < (a[4] + b[4]) / 2


@pytest.mark.parametrize("mode", ["scattered", "crowded"])
@pytest.mark.parametrize("n", [1, 5, 10])
def test_layouts_are_valid(mode, n):
    cat = synhots()
    for seed in range(15):
        s = sample_layout(seed, LayoutConfig(n_objects=n, mode=mode))
        assert len(s) == n
        assert len({o.instance for o in s.objects}) == n
        b = s.boxes
        assert (b[:, 0] - b[:, 3] / 2 >= -0.5).all() and (b[:, 0] + b[:, 3] / 2 <= 0.5).all()
        assert (b[:, 1] - b[:, 4] / 2 >= 0).all() and (b[:, 1] + b[:, 4] / 2 <= 1).all()
        assert np.allclose(b[:, 2], b[:, 5] / 2)  # resting on the table
        for i in range(n):
            inst = cat[s.objects[i].instance]
            assert s.objects[i].category == inst.category and s.objects[i].color == inst.color
            for j in range(i):
                assert not footprints_overlap(b[i], b[j])


def test_crowded_is_denser_than_scattered():
    def spread(mode):
        return np.mean([sample_layout(s, LayoutConfig(n_objects=6, mode=mode)).boxes[:, :2].std(0).sum()
                        for s in range(30)])
    assert spread("crowded") < spread("scattered")


def test_distractors_share_attributes():
    shared = 0
    for seed in range(30):
        s = sample_layout(seed, LayoutConfig(n_objects=6, distractors=3))
        for attr in ("category", "color", "material"):
            vals = [getattr(o, attr) for o in s.objects]
            shared += len(vals) - len(set(vals))
    assert shared / 30 >= 3  # at least the forced distractors, on average


def test_deterministic_by_seed():
    assert sample_layout(7) == sample_layout(7)
    assert sample_layout(7) != sample_layout(8)


def test_cli_writes_scene(tmp_path, capsys):
    out = tmp_path / "scene.json"
    assert main(["--n-objects", "8", "--seed", "0", "--out", str(out)]) == 0
    assert out.exists()
    assert main(["--n-objects", "80", "--seed", "0", "--out", str(out)]) == 2
    assert "n_objects: 80 exceeds" in capsys.readouterr().err
