"""The web app in a real headless browser: Debian's ``chromium`` driven by Playwright's sync API (its
own browser downloads are never used: ``executable_path`` is the system Chromium).

The page is served in this process on a free local port over the tiny run of ``tests/conftest.py``;
the test loads it, types a query, submits it, waits for the program, and checks the step images and
the answer against what :class:`~nsman.app.reasoning.Reasoner` computes; then bad input (an empty
query, unknown words) and a missing checkpoint show a message in the page, never a traceback. A
screenshot is saved under pytest's tmp_path and, when ``NSMAN_ARTIFACTS`` is set, there too.

Skipped (with the reason) only when chromium is not installed; ``.ci/run`` installs it.
"""

from __future__ import annotations

import os
import shutil
import socket
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")

import pytest  # noqa: E402

CHROMIUM = next((p for p in (os.environ.get("NSMAN_CHROMIUM"), shutil.which("chromium"), shutil.which("chromium-browser"))
                 if p and Path(p).is_file()), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium; .ci/run does)")
TIMEOUT_MS = 60_000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def serve():
    """serve(reasoner) -> the page's local URL; every page started is closed at the end."""
    from nsman.app.page import build, launch

    started = []

    def start(reasoner) -> str:
        demo = build(reasoner)
        started.append(demo)
        return launch(demo, "127.0.0.1", _free_port(), block=False, quiet=True)

    yield start
    for demo in started:
        demo.close()


@pytest.fixture
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox", "--disable-gpu"])
        try:
            yield b
        finally:
            b.close()


ANSWER = "#answer [data-testid=markdown]"  # the answer's text (Gradio's status tracker, "processing | 0.2s", beside it)
# the answer has arrived: the status tracker is hidden again and the text differs from the one before
ANSWERED = """b => { const box = document.querySelector('#answer');
                     const busy = box.querySelector('[data-testid=status-tracker]:not(.hide)');
                     const t = box.querySelector('[data-testid=markdown]').innerText.trim();
                     return !busy && t !== '' && t !== b; }"""


def _run(page, text: str) -> None:
    """Type ``text`` as the query and press Run; wait until the new answer is shown."""
    before = page.inner_text(ANSWER).strip()
    page.fill("#query textarea", text)
    page.click("#run")
    page.wait_for_function(ANSWERED, arg=before, timeout=TIMEOUT_MS)


def _screenshot(page, tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    page.screenshot(path=str(path), full_page=True)
    if os.environ.get("NSMAN_ARTIFACTS"):
        out = Path(os.environ["NSMAN_ARTIFACTS"])
        out.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, out / name)
    return path


def test_the_page_shows_program_steps_and_answer(tiny_run, app_question, serve, browser, tmp_path):
    from nsman.app.reasoning import Reasoner

    data, ckpts, _ = tiny_run
    reasoner = Reasoner(ckpts, data)
    rec = app_question
    expected = reasoner.ask(reasoner.dataset_scene("val", rec["scene_id"]), rec["question"])
    url = serve(reasoner)

    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.goto(url, timeout=TIMEOUT_MS)
    page.wait_for_selector("#scene-image img", timeout=TIMEOUT_MS)  # the first scene's RGB image
    assert "parser.ckpt" in page.inner_text("#status")
    if rec["scene_id"] != reasoner.scene_ids("val")[0]:  # pick the question's scene in the dropdown
        page.click("#scene input")
        page.keyboard.type(rec["scene_id"])
        page.keyboard.press("Enter")
        page.wait_for_function("s => document.querySelector('#scene-message').innerText.includes(s)",
                               arg=rec["scene_id"], timeout=TIMEOUT_MS)

    page.fill("#query textarea", rec["question"])
    page.click("#run")
    page.wait_for_function("() => (document.querySelector('#program textarea') || {}).value?.startsWith('scene')",
                           timeout=TIMEOUT_MS)
    assert page.input_value("#program textarea") == expected.program
    page.wait_for_function("n => document.querySelectorAll('#steps img').length === n", arg=len(expected.steps),
                           timeout=TIMEOUT_MS)
    images = page.locator("#steps img")
    for k in range(images.count()):  # every step image is decoded and drawn at its size
        images.nth(k).scroll_into_view_if_needed()
        page.wait_for_function("e => e.complete && e.naturalWidth === 480", arg=images.nth(k).element_handle(),
                               timeout=TIMEOUT_MS)
    answer = page.inner_text(ANSWER)
    assert expected.message in answer and "backend: neural grounders" in answer
    tags = page.inner_text("#tags")
    assert all(w in tags for w in expected.words[:3])
    shot = _screenshot(page, tmp_path, "app.png")
    assert shot.stat().st_size > 20_000

    # the same query on GT perception: the symbolic backend on scene.json
    page.check("#gt-perception input")
    _run(page, rec["question"])
    assert "GT perception" in page.inner_text(ANSWER)

    # bad input: a message in the page, never a stack trace
    page.uncheck("#gt-perception input")
    _run(page, "   ")
    assert "type a question" in page.inner_text(ANSWER)
    _run(page, "florp zindle wug?")
    assert "don't know the word" in page.inner_text(ANSWER)
    assert "Traceback" not in page.inner_text("body")
    _screenshot(page, tmp_path, "app_unknown_words.png")


def test_a_missing_checkpoint_and_a_bad_png_show_a_message(tiny_run, serve, browser, tmp_path):
    from nsman.app.reasoning import Reasoner

    data, _, _ = tiny_run
    url = serve(Reasoner(tmp_path / "no-checkpoints", data))
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.goto(url, timeout=TIMEOUT_MS)
    page.wait_for_selector("#scene-image img", timeout=TIMEOUT_MS)  # the scene still shows
    assert "tagger.ckpt: missing" in page.inner_text("#status")
    _run(page, "How many mugs are there?")
    assert "tagger.ckpt: missing" in page.inner_text(ANSWER)

    # a text file dropped in as the RGB image
    bad = tmp_path / "not-an-image.png"
    bad.write_text("hello")
    page.click("text=or drop in an RGB + depth PNG pair")
    page.set_input_files("#rgb-file input[type=file]", str(bad))
    depth = data / "scenes" / "val" / Reasoner(tmp_path, data).scene_ids("val")[0] / "depth.png"
    page.set_input_files("#depth-file input[type=file]", str(depth))
    page.wait_for_selector("#depth-file a, #depth-file .file-name, #depth-file td", timeout=TIMEOUT_MS)
    page.click("#use-upload")
    page.wait_for_function("() => document.querySelector('#scene-message').innerText.includes('cannot decode')",
                           timeout=TIMEOUT_MS)
    assert "the uploaded images: not-an-image.png: cannot decode" in page.inner_text("#scene-message")
    assert "Traceback" not in page.inner_text("body")
    _screenshot(page, tmp_path, "app_bad_input.png")
