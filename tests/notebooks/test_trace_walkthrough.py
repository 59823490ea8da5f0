"""notebooks/trace_walkthrough.ipynb runs headless (nbclient, an ipykernel of this interpreter) on a
tiny dataset made by code: 2 val scenes rendered by MuJoCo, symbolic train / gen_test scenes, generated
questions, a synthetic feature cache, and grounders / tagger / parser checkpoints trained for seconds.

The tiny run is ``tests/conftest.py``'s ``tiny_run`` (:mod:`tests.tiny_run`), shared with the web
app's tests. The notebook reads its parameters from ``NSMAN_NB_*`` environment variables, which the
kernel inherits from this process. A cell that raises fails the test (nbclient's CellExecutionError); an
extra cell appended here reports what the notebook computed, and the test checks it against the
same model run in this process."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import nbclient  # noqa: E402
import nbformat  # noqa: E402
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK = ROOT / "notebooks" / "trace_walkthrough.ipynb"
KERNEL = "nsman-test-python"
REPORT = "NSMAN_NB_REPORT "
@pytest.fixture
def kernel(tmp_path, monkeypatch):
    """A kernelspec that starts ipykernel on this interpreter (the venv's), found through JUPYTER_PATH."""
    spec = tmp_path / "jupyter" / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "nsman test", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    monkeypatch.setenv("PYTHONHASHSEED", "0")
    return KERNEL


def _run(nb, kernel_name: str):
    client = nbclient.NotebookClient(nb, kernel_name=kernel_name, timeout=120,
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    return nb


def _model_and_query(data: Path, ckpts: Path, features: Path):
    """The model the notebook loads, and a val question it executes with an object-set step."""
    from nsman.data.features import load_feature_cache
    from nsman.models.nsman import NSMAN

    cache = load_feature_cache(features)
    model = NSMAN.from_checkpoints(ckpts / "tagger.ckpt", ckpts / "parser.ckpt", ckpts / "grounders.ckpt",
                                   features=cache.scenes)
    recs = [json.loads(line) for line in (data / "questions" / "val.jsonl").read_text().splitlines()]
    recs = [r for r in recs if r["task"] in ("ref", "grasp")]
    results = model.answer_batch([cache[r["scene_id"]] for r in recs], [r["question"] for r in recs])
    for r, res in zip(recs, results):
        if res.ok and len(res.trace) >= 3:
            return model, cache, r
    pytest.fail("the tiny parser executed no val ref / grasp question (fixture too small?)")


def test_notebook_runs_headless_and_draws_the_trace(tiny_run, kernel, monkeypatch):
    data, ckpts, features = tiny_run
    model, cache, rec = _model_and_query(data, ckpts, features)
    for key, value in {"DATASET": data, "CHECKPOINTS": ckpts, "PARSER_CKPT": "parser.ckpt", "FEATURES": features,
                       "SCENE": rec["scene_id"], "QUERY": rec["question"], "FAIL_QUERY": ""}.items():
        monkeypatch.setenv(f"NSMAN_NB_{key}", str(value))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook with outputs stripped"
    nb.cells.append(nbformat.v4.new_code_cell(
        "import json\n"
        f"print({REPORT!r} + json.dumps({{'scene': SCENE_ID, 'query': QUERY, 'program': str(result.program),\n"
        "    'panels': [[p.title, list(p.ids), p.failed] for p in panels], 'figure_axes': len(fig.axes),\n"
        "    'masked': [int(np.isin(load_view(SCENE_ID)[1], p.ids).sum()) for p in panels],\n"
        "    'fail_kind': failed.kind, 'fail_message': failed.message, 'fail_text': failed.text}))"))
    _run(nb, kernel)

    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    images = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.get("data", {})]
    assert len(images) >= 2, f"expected the scene and trace figures, got {len(images)} images"
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    report = json.loads(next(line for line in text.splitlines() if line.startswith(REPORT))[len(REPORT):])

    # the notebook's trace is the one NSMAN gives for that query and scene, step by step, with the same objects
    expected = model.answer(cache[rec["scene_id"]], rec["question"])
    assert report["scene"] == rec["scene_id"] and report["query"] == rec["question"]
    assert report["program"] == str(expected.program)
    from nsman.eval.trace_figure import trace_panels

    want = [[p.title, list(p.ids), p.failed] for p in trace_panels(expected.execution)]
    assert report["panels"] == want and len(want) == len(expected.trace)
    assert report["figure_axes"] >= len(want) + 1  # the RGB image, then one panel per step
    # every object-set step's objects have pixels in mask.png (the val scenes are rendered, ids matched)
    assert all(m > 0 for m, p in zip(report["masked"], want) if p[1])
    assert "question:" in text and "program:" in text and expected.message in text
    # a failing query, explained
    assert report["fail_kind"] == "failure" and report["fail_message"]
    assert "explained: " + report["fail_message"] in text


def test_a_cell_that_raises_fails_the_run(tiny_run, kernel, monkeypatch, tmp_path):
    data, _, features = tiny_run
    monkeypatch.setenv("NSMAN_NB_DATASET", str(data))
    monkeypatch.setenv("NSMAN_NB_FEATURES", str(features))
    monkeypatch.setenv("NSMAN_NB_CHECKPOINTS", str(tmp_path / "no-checkpoints"))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    with pytest.raises(nbclient.exceptions.CellExecutionError, match="make demo"):
        _run(nb, kernel)
