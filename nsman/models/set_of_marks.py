"""Set-of-marks (SoM) prompting of a vision-language model over any OpenAI-compatible chat endpoint.

The image is drawn with numbered marks (:func:`draw_marks`: each object's mask outline and a number
label at the mask's innermost pixel), sent as a base64 PNG data URL with a question
(:func:`build_request`), and the reply ("3", "marks 2 and 5", "[2, 5]", "none") is read back into
mark numbers (:func:`parse_marks`). Mark ``k`` is always row ``k - 1`` of the scene's objects (numbers
start at 1 and stay the same across the steps of one program, whichever objects are drawn). POSTed to
``{base_url}/chat/completions`` with ``urllib`` (no client library), the key from ``$api_key_env``
(default ``OPENAI_API_KEY``) when set. Scenes get their pixels from
:class:`~nsman.data.scene_images.SceneImages` (``dataset_dir`` or given images).

What it covers, exactly:

- :class:`VLMGrounder` grounds a **whole referring expression** (the REF task: expression -> object),
  with every object of the scene marked: ``ground(scene, "the red mug left of the bowl")`` returns a
  :class:`VLMAnswer` with the marked rows / object ids the reply names (one object for REF; several or
  none when the VLM says so). This is Table 8's "SoM-GPT + SAM" row without a parser when the masks are
  segmentation masks (with ``mask.png`` they are the ground-truth ones). It never raises on an endpoint
  failure: the answer's ``error`` names it (HTTP status, timeout, unreachable endpoint, a reply that is
  not JSON, a reply with no mark numbers, numbers that are not marks of the image).
- :class:`VLMBackend` is the same prompt per **program step**, a drop-in grounding backend for the
  executor (Table 8's "NS-MAN + SoM-GPT" row: the NS-MAN parser in front): ``filter_a[w]`` marks only
  the current set's objects and asks which of them are ``w`` (the word as written: the VLM is
  open-vocabulary); ``query_a`` marks the one object and asks for its attribute among the vocabulary's
  values (the reply is read back to a value: longest value word in it); ``same_a`` marks every object
  and asks which have the same attribute as the given one. Spatial steps (``relate``, ``locate``,
  ``hyper_relate``, ``pick_and_place``'s relation) go to a wrapped backend (default: the
  SymbolicBackend's geometric heuristics on the scene graph's boxes); the VLM never sees them. An
  endpoint failure or an unreadable reply is a Failure of that step (never an exception).

Not covered: counting, comparisons or actions by the VLM (the executor does them on the grounded
sets), and segmentation (the masks are given).
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nsman.checkpoint import ConfigError
from nsman.data.scene_images import SceneImages
from nsman.domain.vocabulary import Vocabulary, normalise, vocabulary
from nsman.dsl.backends.base import Backend, SpatialFromBackend
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import StepFailure
from nsman.dsl.primitives import ATTRIBUTE_KINDS
from nsman.dsl.program import Program
from nsman.models.chat_endpoint import EndpointError, chat_completion, snip
from nsman.scene.graph import SceneGraph

_ATTR_NOUN = {"category": "object category", "color": "colour", "material": "material"}


# ---------------------------------------------------------------------------------------------- drawing
@dataclass(frozen=True)
class Mark:
    number: int  # the label drawn (row + 1)
    row: int  # the object's row in the scene
    anchor: tuple[int, int]  # (x, y) pixel the label is centred on
    label_box: tuple[int, int, int, int]  # (x0, y0, x1, y1) of the label's filled box, x1 / y1 exclusive


@dataclass
class MarkedImage:
    image: Any  # PIL.Image.Image, RGB
    marks: list[Mark]

    @property
    def numbers(self) -> list[int]:
        return [m.number for m in self.marks]

    def rows_of(self, numbers: Sequence[int]) -> list[int]:
        by_number = {m.number: m.row for m in self.marks}
        return [by_number[n] for n in numbers if n in by_number]


def label_anchor(mask: np.ndarray) -> tuple[int, int] | None:
    """(x, y) of the mask pixel farthest from its boundary (inside even a concave mask), None if empty."""
    import cv2

    if not mask.any():
        return None
    dist = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 3)[1:-1, 1:-1]
    y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return int(x), int(y)


def outline_of(mask: np.ndarray, width: int = 2) -> np.ndarray:
    """(H, W) bool: the mask's pixels within ``width`` of its edge (the outline is drawn inside the mask)."""
    import cv2

    m = mask.astype(np.uint8)
    inner = cv2.erode(m, np.ones((3, 3), np.uint8), iterations=max(int(width), 1), borderType=cv2.BORDER_CONSTANT,
                      borderValue=0)
    return mask & ~inner.astype(bool)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # a Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def draw_marks(rgb: np.ndarray, masks: np.ndarray, rows: Sequence[int] | None = None, *,
               outline: tuple[int, int, int] = (255, 255, 255), outline_width: int = 2,
               label_fill: tuple[int, int, int] = (0, 0, 0), label_text: tuple[int, int, int] = (255, 255, 255),
               font_size: int | None = None, max_side: int | None = None) -> MarkedImage:
    """The image with marks on the objects of ``rows`` (default: all): each mask's outline in ``outline``
    and its number (row + 1) in ``label_text`` on a ``label_fill`` box centred on :func:`label_anchor`
    (shifted inside the image). ``max_side`` first shrinks the image (and masks) so its longer side is at
    most that. An object with an empty mask gets no mark."""
    from PIL import Image, ImageDraw

    rgb = np.asarray(rgb, dtype=np.uint8)
    masks = np.asarray(masks, dtype=bool)
    if masks.ndim != 3 or masks.shape[1:] != rgb.shape[:2]:
        raise ValueError(f"draw_marks: masks {masks.shape} do not match the image {rgb.shape}")
    H, W = rgb.shape[:2]
    if max_side and max(H, W) > max_side:
        s = max_side / max(H, W)
        size = (max(1, round(W * s)), max(1, round(H * s)))
        rgb = np.asarray(Image.fromarray(rgb).resize(size, Image.BILINEAR))
        masks = np.stack([np.asarray(Image.fromarray(m).resize(size, Image.NEAREST)) for m in masks]) if len(masks) else \
            np.zeros((0, size[1], size[0]), bool)
        H, W = rgb.shape[:2]
    rows = list(range(len(masks))) if rows is None else [int(r) for r in rows]
    out = rgb.copy()
    for r in rows:
        out[outline_of(masks[r], outline_width)] = outline
    image = Image.fromarray(out)
    draw = ImageDraw.Draw(image)
    font = _font(int(font_size or max(12, round(min(H, W) / 24))))
    marks = []
    for r in rows:
        anchor = label_anchor(masks[r])
        if anchor is None:
            continue
        text = str(r + 1)
        x0, y0, x1, y1 = draw.textbbox((0, 0), text, font=font)
        bw, bh = x1 - x0 + 4, y1 - y0 + 4
        left = min(max(anchor[0] - bw // 2, 0), max(W - bw, 0))
        top = min(max(anchor[1] - bh // 2, 0), max(H - bh, 0))
        draw.rectangle((left, top, left + bw - 1, top + bh - 1), fill=label_fill)
        draw.text((left + 2 - x0, top + 2 - y0), text, fill=label_text, font=font)
        marks.append(Mark(r + 1, r, anchor, (left, top, left + bw, top + bh)))
    return MarkedImage(image, marks)


def image_data_url(image, fmt: str = "PNG") -> str:
    """``data:image/png;base64,...`` of a PIL image."""
    buf = io.BytesIO()
    image.save(buf, format=fmt)
    return f"data:image/{fmt.lower()};base64,{base64.b64encode(buf.getvalue()).decode('ascii')}"


# ---------------------------------------------------------------------------------------------- prompts
SYSTEM = ("You are a visual grounding assistant for a robot. The image shows objects on a table; some of them "
          "are outlined and labelled with a number (a mark). Answer only with mark numbers, or \"none\".")

_ANSWER = ('Answer with the mark number only (e.g. "3"); with several numbers separated by commas if several '
           'objects match (e.g. "2, 5"); or "none" if no marked object matches.')


def _listed(numbers: Sequence[int]) -> str:
    return ", ".join(map(str, numbers))


def ref_question(expression: str, numbers: Sequence[int]) -> str:
    return (f"Marks in the image: {_listed(numbers)}.\n"
            f'Which marked object does this expression refer to: "{" ".join(str(expression).split())}"?\n{_ANSWER}')


def filter_question(attr: str, word: str, numbers: Sequence[int]) -> str:
    w = " ".join(str(word).replace("_", " ").split())
    ask = {"category": f'are a "{w}"', "color": f'are {w} (colour)', "material": f'are made of {w} (material)'}[attr]
    return f"Marks in the image: {_listed(numbers)}.\nWhich of the marked objects {ask}?\n{_ANSWER}"


def query_question(attr: str, number: int, values: Sequence[str]) -> str:
    return (f"What is the {_ATTR_NOUN[attr]} of the object marked {number}? "
            f"Answer with one of: {', '.join(v.replace('_', ' ') for v in values)}.")


def same_question(attr: str, number: int, numbers: Sequence[int]) -> str:
    return (f"Marks in the image: {_listed(numbers)}.\nWhich other marked objects have the same {_ATTR_NOUN[attr]} "
            f"as the object marked {number}?\n{_ANSWER}")


def build_request(model: str, image, text: str, *, system: str = SYSTEM, temperature: float = 0.0,
                  max_tokens: int | None = 64) -> dict[str, Any]:
    """An OpenAI-compatible chat-completions body: the system prompt, then one user message with the
    question and the image as a base64 PNG data URL."""
    body: dict[str, Any] = {
        "model": str(model),
        "temperature": float(temperature),
        "messages": [
            {"role": "system", "content": system},
            {"role": "user", "content": [{"type": "text", "text": text},
                                         {"type": "image_url", "image_url": {"url": image_data_url(image)}}]},
        ],
    }
    if max_tokens:
        body["max_tokens"] = int(max_tokens)
    return body


# ---------------------------------------------------------------------------------------------- replies
_THINK = re.compile(r"<think>.*?</think>", re.S | re.I)
_LIST = re.compile(r"\[([^\[\]]*)\]")
_MARK_WORD = re.compile(r"\bmarks?\b|#|\bobjects?\b|\bnumbers?\b")
_NONE = re.compile(r"\b(none|nothing|no (?:marked )?(?:object|objects|mark|marks|match|such)|neither)\b")


def parse_marks(reply: str, valid: Sequence[int] | None = None) -> list[int] | None:
    """The mark numbers a reply names, in order, each once: ``"3"`` -> [3], ``"marks 2 and 5"`` -> [2, 5],
    ``"[2, 5]"`` -> [2, 5], ``"none"`` -> []; None when it names none and does not say "none", or when
    ``valid`` is given and none of its numbers is a valid mark. A JSON-style list wins; else, when the
    reply says "mark(s)" / "#" / "object(s)", the numbers from there on (so "There are 2: marks 3 and 5"
    is [3, 5]); else every number."""
    text = _THINK.sub("", str(reply)).lower()
    m = _LIST.search(text)
    if m is not None and re.search(r"\d", m.group(1)):
        scope = m.group(1)
    else:
        w = _MARK_WORD.search(text)
        scope = text[w.start():] if w is not None and re.search(r"\d", text[w.start():]) else text
    numbers = list(dict.fromkeys(int(n) for n in re.findall(r"(?<![\d.])\d+(?!\.?\d)", scope)))
    if not numbers:
        return [] if _NONE.search(text) else None
    if valid is not None:
        ok = set(int(v) for v in valid)
        numbers = [n for n in numbers if n in ok]
        if not numbers:
            return None
    return numbers


def parse_value(reply: str, values: Sequence[str], kind: str, vocab: Vocabulary | None = None) -> str | None:
    """The concept value a free-text reply names: the longest of the values' words (training and held-out)
    that occurs in it as whole words; None when there is none."""
    vocab = vocab or vocabulary()
    text = f" {' '.join(re.findall(r'[a-z0-9&-]+', _THINK.sub('', str(reply)).lower()))} "
    best: tuple[int, int, str] | None = None
    for v in values:
        words = {v.replace("_", " "), *vocab.concept(kind, v).all_words} if v in vocab.concepts(kind) else {v.replace("_", " ")}
        for w in words:
            i = text.find(f" {normalise(w)} ")
            if i >= 0 and (best is None or (len(w), -i) > (best[0], -best[1])):
                best = (len(w), i, v)
    return None if best is None else best[2]


# ---------------------------------------------------------------------------------------------- grounder
@dataclass
class VLMAnswer:
    """What the VLM grounded: marked rows (and object ids, given a scene), its reply, or why there is none."""

    rows: list[int] = field(default_factory=list)
    ids: list[int] = field(default_factory=list)
    reply: str | None = None
    error: str | None = None
    question: str = ""

    @property
    def ok(self) -> bool:
        return self.error is None

    @property
    def object(self) -> int | None:
        """The one object id (REF), or None when the reply named none or several."""
        return self.ids[0] if self.ok and len(self.ids) == 1 else None


class VLMGrounder:
    """Set-of-marks grounding of whole expressions through a chat endpoint (see the module doc)."""

    def __init__(self, base_url: str, model: str, *, api_key_env: str | None = "OPENAI_API_KEY",
                 timeout: float = 60.0, temperature: float = 0.0, max_tokens: int | None = 64,
                 dataset_dir: str | Path | None = None, images: SceneImages | Mapping | None = None,
                 system: str = SYSTEM, max_side: int | None = 1024, outline: Sequence[int] = (255, 255, 255),
                 outline_width: int = 2, font_size: int | None = None, cache: bool = True):
        if not base_url or not model:
            raise ConfigError("the VLM grounder needs base_url and model: set grounder.base_url=http://127.0.0.1:8000/v1 "
                              "grounder.model=<the endpoint's model name>")
        url = str(base_url).rstrip("/")
        self.url = url if url.endswith("/chat/completions") else url + "/chat/completions"
        self.model, self.api_key_env, self.timeout = str(model), api_key_env, float(timeout)
        self.temperature, self.max_tokens, self.system = float(temperature), max_tokens, system
        self.images = images if isinstance(images, SceneImages) else SceneImages(dataset_dir, images)
        self.draw_kw = {"outline": tuple(int(c) for c in outline), "outline_width": int(outline_width),
                        "font_size": font_size, "max_side": max_side}
        self._cache: dict[str, str] | None = {} if cache else None
        self.requests = 0

    def mark(self, rgb: np.ndarray, masks: np.ndarray, rows: Sequence[int] | None = None) -> MarkedImage:
        return draw_marks(rgb, masks, rows, **self.draw_kw)

    def request(self, marked: MarkedImage, text: str) -> dict[str, Any]:
        return build_request(self.model, marked.image, text, system=self.system, temperature=self.temperature,
                             max_tokens=self.max_tokens)

    def complete(self, body: Mapping[str, Any]) -> str:
        """The reply to one request (cached by the request's content); EndpointError on a failure."""
        key = hashlib.sha1(json.dumps(body, sort_keys=True).encode("utf-8")).hexdigest()
        if self._cache is not None and key in self._cache:
            return self._cache[key]
        self.requests += 1
        content = chat_completion(self.url, body, timeout=self.timeout, api_key_env=self.api_key_env, what="VLM endpoint")
        if self._cache is not None:
            self._cache[key] = content
        return content

    def ask_marks(self, marked: MarkedImage, text: str) -> VLMAnswer:
        """Send the marked image and question; the rows the reply names, or an error (never raises on the endpoint)."""
        out = VLMAnswer(question=text)
        if not marked.marks:
            out.error = "no object to mark (every mask is empty)"
            return out
        try:
            out.reply = self.complete(self.request(marked, text))
        except EndpointError as e:
            out.error = str(e)
            return out
        numbers = parse_marks(out.reply, marked.numbers)
        if numbers is None:
            out.error = f"the VLM's reply names no mark of the image ({_listed(marked.numbers)}): {snip(out.reply)}"
            return out
        out.rows = marked.rows_of(numbers)
        return out

    def ground_image(self, rgb: np.ndarray, masks: np.ndarray, expression: str,
                     rows: Sequence[int] | None = None) -> VLMAnswer:
        """REF on an image: the marked rows (default: all masks marked) the expression refers to."""
        marked = self.mark(rgb, masks, rows)
        return self.ask_marks(marked, ref_question(expression, marked.numbers))

    def ground(self, scene: SceneGraph, expression: str) -> VLMAnswer:
        """REF on a scene: rows and object ids of what the expression refers to (images from SceneImages)."""
        rgb, masks = self.images(scene)
        out = self.ground_image(rgb, masks, expression)
        out.ids = [int(scene.ids[r]) for r in out.rows]
        return out


# ---------------------------------------------------------------------------------------------- backend
class VLMBackend:
    """Per-step set-of-marks grounding of the attribute primitives; spatial steps by ``spatial``."""

    name = "vlm"

    def __init__(self, base_url: str | None = None, model: str | None = None, *, grounder: VLMGrounder | None = None,
                 spatial: Backend | None = None, vocab: Vocabulary | None = None, **grounder_kw):
        self.grounder = grounder if grounder is not None else VLMGrounder(base_url, model, **grounder_kw)
        self.spatial = spatial if spatial is not None else SymbolicBackend.default()
        self.vocab = vocab or vocabulary()

    def bind(self, scene: SceneGraph, program: Program | None = None) -> VLMGrounding:
        return VLMGrounding(self, scene, program)


class VLMGrounding(SpatialFromBackend):
    def __init__(self, backend: VLMBackend, scene: SceneGraph, program: Program | None):
        self.b, self.g, self.scene, self.n = backend, backend.grounder, scene, len(scene)
        self.spatial = backend.spatial.bind(scene, program)
        self._pixels: tuple[np.ndarray, np.ndarray] | None = None
        self._query: dict[tuple[str, int], str] = {}

    def _images(self) -> tuple[np.ndarray, np.ndarray]:
        if self._pixels is None:
            self._pixels = self.g.images(self.scene)
        return self._pixels

    def _ask(self, rows: Sequence[int], question) -> VLMAnswer:
        rgb, masks = self._images()
        marked = self.g.mark(rgb, masks, rows)
        ans = self.g.ask_marks(marked, question(marked.numbers))
        if not ans.ok:
            raise StepFailure(f"VLM grounder: {ans.error}")
        return ans

    def filter(self, attr: str, mask: np.ndarray, concept: str) -> np.ndarray:
        if not mask.any():
            return mask.copy()
        ans = self._ask(np.flatnonzero(mask), lambda nums: filter_question(attr, concept, nums))
        out = np.zeros(self.n, dtype=bool)
        out[ans.rows] = True
        return out & mask

    def query(self, attr: str, obj: int) -> str:
        key = (attr, int(obj))
        if key not in self._query:
            kind = ATTRIBUTE_KINDS[attr][0]
            values = self.b.vocab.values(kind)
            rgb, masks = self._images()
            marked = self.g.mark(rgb, masks, [obj])
            text = query_question(attr, obj + 1, values)
            try:
                reply = self.g.complete(self.g.request(marked, text))
            except EndpointError as e:
                raise StepFailure(f"VLM grounder: {e}") from None
            value = parse_value(reply, values, kind, self.b.vocab)
            if value is None:
                raise StepFailure(f"VLM grounder: the reply names no {_ATTR_NOUN[attr]} of the vocabulary: {snip(reply)}")
            self._query[key] = value
        return self._query[key]

    def same(self, attr: str, obj: int) -> np.ndarray:
        ans = self._ask(range(self.n), lambda nums: same_question(attr, obj + 1, nums))
        out = np.zeros(self.n, dtype=bool)
        out[ans.rows] = True
        out[obj] = False
        return out


__all__ = ["Mark", "MarkedImage", "SYSTEM", "VLMAnswer", "VLMBackend", "VLMGrounder", "VLMGrounding", "build_request",
           "chat_completion", "draw_marks", "filter_question", "image_data_url", "label_anchor", "outline_of",
           "parse_marks", "parse_value", "query_question", "ref_question", "same_question"]
