"""An execution trace drawn step by step over the scene's RGB image (the paper's Fig. 12).

Each executed step is one panel: the step (its argument colour-coded by concept kind, as in the
paper) and the objects it is about, as instance masks over the RGB image. The objects a step is
"about" are its output when that is an object or a set of objects, an action's targets, and
otherwise (a count, a yes/no, a queried concept) the objects it consumed. A failed program ends in
a panel that names the failure and draws the objects it involves (the tied / ambiguous ones).

Object ids are scene-graph ids: a neural trace's ids are the ground-truth ids its detections were
matched to, which are the values of ``mask.png``; an id without pixels in the mask (an unmatched
detection) is listed but has nothing to draw.

    panels = trace_panels(result.execution)          # what to draw, no pixels involved
    fig = plot_trace(result.execution, rgb, mask, names={1: "mug_red", ...}, title=result.text)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from nsman.dsl.executor import ActionRequest, ExecutionResult, describe
from nsman.dsl.primitives import PRIMITIVES, Type

# Fig. 12's colour code of a step's argument: category brown, colour purple, material red, relation
# green, location emerald, hyper-relation yellow; symbolic primitives (no concept argument) blue.
TAG_COLOURS = {"CAT": "#8c564b", "COL": "#7b3fa0", "MAT": "#d62728", "REL": "#2ca02c", "LOC": "#009b77",
               "HREL": "#c9a400", None: "#1f5fbf"}
MASK_COLOUR = (0.12, 0.56, 1.0)  # the objects a step is about
FAIL_COLOUR = (0.9, 0.1, 0.1)  # the objects a failure names
OBJECT_TYPES = (Type.OBJ, Type.OBJSET)
NAMED_UP_TO = 3  # a panel names its objects (id + instance) up to this many, else lists their ids


@dataclass(frozen=True)
class Panel:
    """One panel of the figure: a title, its colour, the object ids drawn, and a one-line value."""

    title: str
    colour: str
    ids: tuple[int, ...]
    value: str
    failed: bool = False


def _ids(value, typ: Type) -> tuple[int, ...]:
    if typ is Type.OBJ:
        return (int(value),)
    if typ is Type.OBJSET:
        return tuple(sorted(int(i) for i in value))
    if typ is Type.ACTION and isinstance(value, ActionRequest):
        return tuple(int(i) for i in value.targets)
    return ()


def trace_panels(execution: ExecutionResult, names: Mapping[int, str] | None = None) -> list[Panel]:
    """The panels of ``execution``'s trace, in order, then a failure panel when it failed."""
    names = dict(names or {})
    panels = []
    for t in execution.trace:
        prim = PRIMITIVES[t.step.name]
        ids = _ids(t.output, t.type)
        if t.type not in OBJECT_TYPES and t.type is not Type.ACTION:  # a value: show what it was computed from
            ids = tuple(sorted({i for v, typ in zip(t.inputs, prim.inputs) for i in _ids(v, typ)}))
        shown = names if len(ids) <= NAMED_UP_TO else {}  # a long set reads as ids only
        value = f"{t.type}: {describe(t.output, t.type, shown)}"
        panels.append(Panel(f"{t.index}. {t.step}", TAG_COLOURS[prim.tag], ids, value + (f" ({t.note})" if t.note else "")))
    f = execution.failure
    if f is not None:
        panels.append(Panel(f"FAILED at step {f.step} `{f.primitive}`" if f.step is not None else "FAILED",
                            TAG_COLOURS["MAT"], tuple(int(i) for i in f.objects), f"{f.kind}: {f.reason}", failed=True))
    return panels


def overlay(rgb: np.ndarray, mask: np.ndarray, ids: Sequence[int], colour=MASK_COLOUR, alpha: float = 0.55,
            dim: float = 0.45) -> np.ndarray:
    """``rgb`` (H, W, 3 uint8) with the pixels of ``ids`` in ``mask`` (H, W instance ids) tinted by
    ``colour`` and everything else darkened by ``dim``: a float image in [0, 1]."""
    if rgb.shape[:2] != mask.shape[:2]:
        raise ValueError(f"overlay: rgb is {rgb.shape[:2]} but mask is {mask.shape[:2]}")
    img = rgb[..., :3].astype(np.float32) / 255.0
    sel = np.isin(mask, np.asarray(list(ids), dtype=mask.dtype)) if len(ids) else np.zeros(mask.shape, bool)
    out = img * (1.0 - dim)
    out[sel] = (1.0 - alpha) * img[sel] + alpha * np.asarray(colour, dtype=np.float32)
    return np.clip(out, 0.0, 1.0)


def _wrap(text: str, width: int, lines: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width, max_lines=lines, placeholder=" ...")) or text


def plot_trace(execution: ExecutionResult, rgb: np.ndarray, mask: np.ndarray, names: Mapping[int, str] | None = None,
               title: str | None = None, answer: str | None = None, cols: int = 4, panel_size: float = 3.2):
    """A matplotlib Figure: the RGB image, then one panel per step (and the failure), the answer below."""
    import matplotlib.pyplot as plt

    panels = trace_panels(execution, names)
    n = len(panels) + 1
    cols = max(1, min(cols, n))
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(cols * panel_size, rows * panel_size * 1.05 + 0.8), squeeze=False,
                             layout="constrained")
    for ax in axes.flat:
        ax.axis("off")
    axes.flat[0].imshow(rgb[..., :3])
    axes.flat[0].set_title("input", fontsize=10)
    present = set(np.unique(mask).tolist())
    for ax, p in zip(axes.flat[1:], panels):
        colour = FAIL_COLOUR if p.failed else MASK_COLOUR
        ax.imshow(overlay(rgb, mask, p.ids, colour))
        if p.ids:  # an outline keeps small objects visible
            ax.contour(np.isin(mask, p.ids), levels=[0.5], colors=[colour], linewidths=0.8)
        ax.set_title(p.title, fontsize=10, color=p.colour, fontweight="bold")
        missing = [i for i in p.ids if i not in present]
        note = f" (no mask: {', '.join(map(str, missing))})" if missing else ""
        ax.text(0.5, -0.03, _wrap(p.value + note, 44, 3), transform=ax.transAxes, ha="center", va="top", fontsize=8)
    if title or answer:
        fig.suptitle("\n".join(_wrap(s, 24 * cols, 2) for s in (title, answer) if s), fontsize=11)
    return fig


__all__ = ["Panel", "TAG_COLOURS", "overlay", "plot_trace", "trace_panels"]
