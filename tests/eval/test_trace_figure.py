"""trace_figure: one panel per executed step with the right objects, masks drawn on the right pixels,
a failure panel naming the failure's objects, and a figure of image + panels."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from nsman.dsl.executor import execute  # noqa: E402
from nsman.eval.trace_figure import FAIL_COLOUR, MASK_COLOUR, TAG_COLOURS, overlay, plot_trace, trace_panels  # noqa: E402


@pytest.fixture
def views(toy_scene):
    """An RGB image and an instance mask of the toy scene: object k fills columns 20(k-1) .. 20k-1."""
    mask = np.zeros((10, 100), dtype=np.uint8)
    for o in toy_scene.objects:
        mask[2:8, 20 * (o.id - 1):20 * o.id - 2] = o.id
    rgb = np.full((10, 100, 3), 200, dtype=np.uint8)
    return rgb, mask, {o.id: o.instance for o in toy_scene.objects}


def test_panels_follow_the_trace(toy_scene):
    ex = execute("scene filter_color[red] filter_category[soda_can] unique relate[left] count", toy_scene)
    assert ex.ok, ex.failure
    panels = trace_panels(ex)
    assert [p.title for p in panels] == ["0. scene", "1. filter_color[red]", "2. filter_category[soda_can]", "3. unique",
                                         "4. relate[left]", "5. count"]
    assert panels[0].ids == (1, 2, 3, 4, 5) and panels[1].ids == (1, 3)
    assert panels[1].colour == TAG_COLOURS["COL"] and panels[0].colour == TAG_COLOURS[None]
    assert panels[2].ids == (3,) and panels[2].colour == TAG_COLOURS["CAT"] and panels[4].colour == TAG_COLOURS["REL"]
    assert panels[4].ids == (1, 2) and panels[5].ids == (1, 2) and "Int: 2" in panels[5].value  # count: its input set
    assert not any(p.failed for p in panels)


def test_value_steps_show_their_inputs_and_actions_their_targets(toy_scene):
    ex = execute("scene filter_color[red] filter_category[mug] unique query_material", toy_scene)
    last = trace_panels(ex, {1: "mug_red"})[-1]
    assert last.ids == (1,) and "ceramic" in last.value  # a queried concept: the object it was read from
    ex = execute("scene filter_color[white] count", toy_scene)
    assert trace_panels(ex)[-1].ids == (2, 5) and "Int: 2" in trace_panels(ex)[-1].value
    ex = execute("scene filter_category[bowl] unique grasp", toy_scene)
    assert trace_panels(ex)[-1].ids == (5,)


def test_a_failure_ends_in_a_panel_with_its_objects(toy_scene):
    ex = execute("scene filter_category[soda_can] unique grasp", toy_scene)  # two soda cans: ambiguous
    panels = trace_panels(ex)
    assert len(panels) == len(ex.trace) + 1 and panels[-1].failed
    assert panels[-1].ids == (3, 4) and "FAILED at step 2 `unique`" == panels[-1].title
    assert ex.failure.reason in panels[-1].value


def test_overlay_tints_exactly_the_masked_pixels(views):
    rgb, mask, _ = views
    img = overlay(rgb, mask, (2, 4), colour=MASK_COLOUR, alpha=0.5, dim=0.5)
    sel = np.isin(mask, (2, 4))
    base = rgb.astype(np.float32) / 255.0
    assert np.allclose(img[sel], 0.5 * base[sel] + 0.5 * np.asarray(MASK_COLOUR))
    assert np.allclose(img[~sel], 0.5 * base[~sel])
    assert np.allclose(overlay(rgb, mask, ()), base * (1 - 0.45))  # nothing selected: all dimmed
    with pytest.raises(ValueError, match="mask"):
        overlay(rgb, mask[:, :50], (1,))


def test_plot_trace_draws_image_then_one_panel_per_step(toy_scene, views):
    rgb, mask, names = views
    ex = execute("scene filter_category[soda_can] unique grasp", toy_scene)
    fig = plot_trace(ex, rgb, mask, names, title="Q: pick up the can", answer="-> failure", cols=3)
    drawn = [ax for ax in fig.axes if ax.images]
    assert len(drawn) == 1 + len(ex.trace) + 1  # input, scene, filter, the failure
    fail = drawn[-1].images[0].get_array()
    assert np.allclose(fail[mask == 3], 0.45 * 200 / 255 + 0.55 * np.asarray(FAIL_COLOUR), atol=1e-3)
    assert "FAILED" in drawn[-1].get_title() and "pick up the can" in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)
