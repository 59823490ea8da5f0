"""CLIPBackend: zero-shot attribute grounding with CLIP (open_clip) over object mask crops.

A drop-in grounding backend for the executor (the :class:`~nsman.dsl.backends.base.Backend`
protocol): ``filter_*`` / ``query_*`` / ``same_*`` for category, colour and material are answered by
CLIP on each object's crop; ``relate`` / ``locate`` / ``hyper_relate`` (and ``pick_and_place``'s
relation word) go to a wrapped ``spatial`` backend, by default the SymbolicBackend's geometric
heuristics on the scene graph's boxes. With the NS-MAN parser in front it is the "NS-MAN parser +
CLIP" row of Table 8:

    backend = CLIPBackend("/models/clip/ViT-B-32.pt", "ViT-B-32", dataset_dir="data/mini")
    execute("scene filter_color[red] filter_category[mug] count", scene, backend)
    model = NSMAN(parser, backend)          # or nsman_model.with_backend(backend)

Weights: ``weights`` is a local open_clip checkpoint (a state dict, ``.pt`` / ``.bin`` / ``.safetensors``)
loaded with ``open_clip.create_model_and_transforms(model_name, pretrained=<that file>)``, or a folder
holding ``open_clip_config.json`` and the weights (open_clip's ``local-dir:``). ``model_config`` (a JSON
file of an open_clip model config) registers an architecture that is not built in, under the file's
stem. Nothing is downloaded: a missing file is a MissingInput naming the path and the setting to fix
(``grounder.weights=...``); the path is passed absolute, so it is never read as a pretrained tag, and no
tower is initialised from the hub (``pretrained_image=pretrained_text=False``). A model whose tokenizer
comes from the Hugging Face hub (``hf_tokenizer_name``) needs that tokenizer in the local HF cache.
Without the ``open_clip_torch`` package the constructor raises :class:`MissingDependency` naming it.

Crops (:func:`object_crop`): the object's mask box, widened by ``margin`` (default 0.1 of its longer
side on each side) and squared; ``background="grey"`` (default) sets every pixel outside the mask to
mid-grey (128), ``"black"`` to 0, ``"keep"`` keeps the surrounding image. Grey is the default because
neighbouring objects and the table would otherwise leak their colour and shape into the crop (a
white bowl in front of a red box reads as red), and grey sits near CLIP's normalisation mean, so it
adds little colour of its own. An object whose mask is empty is cropped from its ``bbox2d`` unmasked,
or is a blank grey crop when it has none.

Scores: each concept word is embedded as the mean of its normalised prompt embeddings
(:data:`TEMPLATES`, per attribute: "a photo of a {word}.", "a {word} object.", "an object made of
{word}."...), a concept value by its word (``soda_can`` -> "soda can"; an instance name by its first
name, ``can_coke`` -> "coca-cola"). ``P(c | n) = softmax_c(s * <crop_n, text_c>)`` over the candidate
words of the attribute, with ``s`` the model's logit scale (or ``logit_scale``).

- ``filter_a[w]``: ``w`` is resolved with the vocabulary (so held-out synonyms such as "cyan" name their
  value). A value of ``a``: the candidates are the attribute's values and an object is kept when
  ``w``'s value is its argmax (``rule="argmax"``, default) or has ``P >= threshold``
  (``rule="threshold"``, default 0.5). An instance name (``filter_category[coca-cola]``): kept when
  the object's category is the instance's category by that rule *and*, among the named instances of
  that category (coca-cola, pepsi, fanta, ...), the instance is its argmax (or above the threshold).
  A word the vocabulary does not know is embedded as it is (CLIP is open-vocabulary): the
  candidates are the attribute's values plus the word, kept where the word wins. Membership of an
  object never depends on the other members of the set (as in the SymbolicBackend).
- ``query_a``: the value of ``a`` with the highest probability. ``same_a``: the other objects whose
  ``query_a`` is the same.

Caches: image embeddings per (scene id, object id) on the backend (across binds; a scene without an
id is not cached), text embeddings per (attribute, word) on the backend; binding a program embeds
every crop of the scene in one image-encoder pass and every new word of the program in one
text-encoder pass. :meth:`CLIPBackend.ground` scores the whole expression against every crop (the
"CLIP + SAM" row without a parser: no reasoning about relations).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from nsman.checkpoint import ConfigError, InputError, MissingInput
from nsman.data.scene_images import SceneImages
from nsman.domain.catalogue import Catalogue, synhots
from nsman.domain.vocabulary import Vocabulary, normalise, vocabulary
from nsman.dsl.backends.base import Backend, SpatialFromBackend
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.primitives import ATTRIBUTE_KINDS, ATTRIBUTES
from nsman.dsl.program import Program
from nsman.scene.graph import SceneGraph

PACKAGE = "open_clip_torch"
WEIGHTS_KEY = "grounder.weights"
BACKGROUNDS = {"grey": 128, "black": 0, "keep": None}
RULES = ("argmax", "threshold")

TEMPLATES: dict[str, tuple[str, ...]] = {
    "category": ("a photo of a {word}.", "a photo of the {word} on a table.", "a {word}."),
    "color": ("a photo of a {word} object.", "a {word} object.", "something coloured {word}."),
    "material": ("a photo of an object made of {word}.", "an object made of {word}.", "a {word} object."),
}


class MissingDependency(InputError, ImportError):
    """A package a plug-in needs is not installed; the message names it and how to install it."""


# ------------------------------------------------------------------------------------------ loading
def import_open_clip():
    """The ``open_clip`` module, or MissingDependency naming the package."""
    try:
        import open_clip
    except ImportError as e:
        raise MissingDependency(f"the CLIP grounder needs the {PACKAGE} package (import open_clip failed: {e}); "
                                f"install it: .venv/bin/pip install {PACKAGE}==4.3.0") from None
    return open_clip


def load_open_clip(weights: str | Path | None, model_name: str, model_config: str | Path | None = None,
                   device: str = "cpu", weights_key: str = WEIGHTS_KEY) -> tuple[torch.nn.Module, Callable, Callable]:
    """(model in eval mode, image preprocess, tokenizer) from local files only (see the module doc)."""
    if not weights:
        raise MissingInput(f"{weights_key}: no CLIP weights given; set {weights_key}=/path/to/<model>.pt "
                           f"(a local open_clip checkpoint for model {model_name!r}; nothing is downloaded)")
    path = Path(weights).expanduser().resolve()
    local_dir = path.is_dir() and (path / "open_clip_config.json").is_file()
    if not (path.is_file() or local_dir):
        raise MissingInput(f"{weights_key}: {path} does not exist; set {weights_key}=/path/to/<model>.pt "
                           f"(a local open_clip checkpoint for model {model_name!r}, or a folder with "
                           "open_clip_config.json and the weights; nothing is downloaded)")
    open_clip = import_open_clip()
    if model_config:
        cfg = Path(model_config).expanduser().resolve()
        if not cfg.is_file():
            raise MissingInput(f"model_config: {cfg} does not exist (an open_clip model config JSON)")
        if cfg.stem not in open_clip.list_models():
            open_clip.add_model_config(cfg)
        model_name = model_name or cfg.stem
    name = f"local-dir:{path}" if local_dir else model_name
    if not local_dir and name.replace("/", "-") not in open_clip.list_models():
        raise ConfigError(f"open_clip has no model config {model_name!r}; built in: {', '.join(open_clip.list_models()[:8])}, "
                          "...; give model_config=<config>.json for another architecture")
    try:
        model, _, preprocess = open_clip.create_model_and_transforms(
            name, pretrained=None if local_dir else str(path), device=device,
            pretrained_image=False, pretrained_text=False)
    except (RuntimeError, ValueError, KeyError) as e:
        raise ConfigError(f"{weights_key}: {path} is no open_clip checkpoint for model {model_name!r}: "
                          f"{type(e).__name__}: {str(e)[:300]}") from None
    tokenizer = open_clip.get_tokenizer(name)
    return model.eval(), preprocess, tokenizer


# ------------------------------------------------------------------------------------------ crops
def object_crop(rgb: np.ndarray, mask: np.ndarray, margin: float = 0.1, background: str = "grey",
                box: Sequence[float] | None = None) -> np.ndarray:
    """The square crop of one object: (S, S, 3) uint8 (see the module doc for ``margin`` / ``background``)."""
    if background not in BACKGROUNDS:
        raise ConfigError(f"background must be one of {', '.join(BACKGROUNDS)}, got {background!r}")
    fill = 128 if BACKGROUNDS[background] is None else BACKGROUNDS[background]
    H, W = mask.shape
    ys, xs = np.nonzero(mask)
    if len(ys):
        v0, v1, u0, u1 = int(ys.min()), int(ys.max()) + 1, int(xs.min()), int(xs.max()) + 1
    elif box is not None:
        u0, v0 = max(int(math.floor(box[0])), 0), max(int(math.floor(box[1])), 0)
        u1, v1 = min(int(math.ceil(box[2])), W), min(int(math.ceil(box[3])), H)
        if u1 <= u0 or v1 <= v0:
            return np.full((8, 8, 3), fill, np.uint8)
    else:
        return np.full((8, 8, 3), fill, np.uint8)
    side = max(int(math.ceil(max(v1 - v0, u1 - u0) * (1 + 2 * float(margin)))), 1)
    top, left = (v0 + v1 - side) // 2, (u0 + u1 - side) // 2
    canvas = np.full((side, side, 3), fill, np.uint8)
    rs, re, cs, ce = max(top, 0), min(top + side, H), max(left, 0), min(left + side, W)
    patch = rgb[rs:re, cs:ce]
    if BACKGROUNDS[background] is not None and len(ys):
        patch = np.where(mask[rs:re, cs:ce, None], patch, np.uint8(fill))
    canvas[rs - top:re - top, cs - left:ce - left] = patch
    return canvas


# ------------------------------------------------------------------------------------------ backend
class CLIPBackend:
    """Attribute grounding by CLIP on mask crops; spatial grounding by ``spatial`` (see the module doc)."""

    name = "clip"

    def __init__(self, weights: str | Path | None = None, model_name: str = "ViT-B-32", *,
                 model_config: str | Path | None = None, dataset_dir: str | Path | None = None,
                 images: SceneImages | Mapping | None = None, spatial: Backend | None = None,
                 background: str = "grey", margin: float = 0.1, rule: str = "argmax", threshold: float = 0.5,
                 templates: Mapping[str, Sequence[str]] | None = None, logit_scale: float | None = None,
                 device: str = "cpu", batch_size: int = 32, vocab: Vocabulary | None = None,
                 catalogue: Catalogue | None = None, weights_key: str = WEIGHTS_KEY,
                 model: torch.nn.Module | None = None, preprocess: Callable | None = None,
                 tokenizer: Callable | None = None):
        if rule not in RULES:
            raise ConfigError(f"rule must be one of {', '.join(RULES)}, got {rule!r}")
        if background not in BACKGROUNDS:
            raise ConfigError(f"background must be one of {', '.join(BACKGROUNDS)}, got {background!r}")
        if not 0.0 < float(threshold) <= 1.0:
            raise ConfigError(f"threshold must be in (0, 1], got {threshold!r}")
        if model is None:
            model, preprocess, tokenizer = load_open_clip(weights, model_name, model_config, device, weights_key)
        elif preprocess is None or tokenizer is None:
            raise ConfigError("CLIPBackend(model=...) needs its preprocess and tokenizer too")
        self.model, self.preprocess, self.tokenizer = model.eval(), preprocess, tokenizer
        self.device = torch.device(device)
        self.images = images if isinstance(images, SceneImages) else SceneImages(dataset_dir, images)
        self.spatial = spatial if spatial is not None else SymbolicBackend.default()
        self.background, self.margin, self.rule, self.threshold = background, float(margin), rule, float(threshold)
        self.templates = {a: tuple((templates or {}).get(a, TEMPLATES[a])) for a in ATTRIBUTES}
        for a, ts in self.templates.items():
            if not ts or any("{word}" not in t for t in ts):
                raise ConfigError(f"templates.{a}: every prompt template needs a {{word}} slot, got {list(ts)!r}")
        if logit_scale is None:
            ls = getattr(model, "logit_scale", None)
            logit_scale = float(ls.detach().exp().clamp(max=100.0)) if isinstance(ls, torch.Tensor) else 100.0
        self.logit_scale = float(logit_scale)
        self.batch_size = max(1, int(batch_size))
        self.vocab = vocab or vocabulary()
        self.catalogue = catalogue or synhots()
        self._image_cache: dict[tuple[str, int], torch.Tensor] = {}
        self._text_cache: dict[tuple[str, str], torch.Tensor] = {}

    # ---------------------------------------------------------------- words
    def value_word(self, kind: str, value: str) -> str:
        """The word a concept value is prompted with: ``soda_can`` -> "soda can", ``can_coke`` -> "coca-cola"."""
        if kind == "open":
            words = self.vocab.concept("open", value).all_words
            if words:
                return words[0]
        return value.replace("_", " ")

    def values(self, attr: str) -> tuple[str, ...]:
        return self.vocab.values(attr)

    def siblings(self, instance: str) -> list[str] | None:
        """The named instances (open concepts) of ``instance``'s category, or None when it is not in the catalogue."""
        if instance not in self.catalogue:
            return None
        cat = self.catalogue[instance].category
        return [v for v in self.vocab.values("open") if v in self.catalogue and self.catalogue[v].category == cat]

    # ---------------------------------------------------------------- embeddings
    @torch.inference_mode()
    def text_embeddings(self, attr: str, words: Sequence[str]) -> torch.Tensor:
        """(K, D) normalised prompt-ensemble embeddings of ``words`` with ``attr``'s templates (cached per word)."""
        self.encode_words([(attr, w) for w in words])
        return torch.stack([self._text_cache[(attr, w)] for w in words]) if words else torch.zeros(0, 0)

    @torch.inference_mode()
    def encode_words(self, pairs: Sequence[tuple[str, str]]) -> None:
        """Embed every (attribute, word) not cached yet, all in one text-encoder pass."""
        todo = list(dict.fromkeys(p for p in pairs if p not in self._text_cache))
        if not todo:
            return
        texts = [t.format(word=w) for a, w in todo for t in self.templates[a]]
        tokens = self.tokenizer(texts)
        if isinstance(tokens, torch.Tensor):
            tokens = tokens.to(self.device)
        emb = self.model.encode_text(tokens).float()
        emb = emb / emb.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        i = 0
        for a, w in todo:
            k = len(self.templates[a])
            m = emb[i:i + k].mean(0)
            self._text_cache[(a, w)] = (m / m.norm().clamp_min(1e-12)).cpu()
            i += k

    def crops(self, scene: SceneGraph, rgb: np.ndarray, masks: np.ndarray) -> list[np.ndarray]:
        return [object_crop(rgb, masks[i], self.margin, self.background, o.bbox2d) for i, o in enumerate(scene.objects)]

    @torch.inference_mode()
    def image_embeddings(self, scene: SceneGraph) -> torch.Tensor:
        """(N, D) normalised crop embeddings of the scene's objects (cached per scene id and object id)."""
        sid = scene.scene_id
        keys = [(sid, int(o.id)) for o in scene.objects]
        todo = [i for i, k in enumerate(keys) if not sid or k not in self._image_cache]
        fresh: dict[int, torch.Tensor] = {}
        if todo:
            from PIL import Image

            rgb, masks = self.images(scene)
            crops = self.crops(scene, rgb, masks)
            for s in range(0, len(todo), self.batch_size):
                rows = todo[s:s + self.batch_size]
                batch = torch.stack([self.preprocess(Image.fromarray(crops[i])) for i in rows]).to(self.device)
                emb = self.model.encode_image(batch).float()
                emb = (emb / emb.norm(dim=-1, keepdim=True).clamp_min(1e-12)).cpu()
                for i, e in zip(rows, emb):
                    fresh[i] = e
                    if sid:
                        self._image_cache[keys[i]] = e
        if not keys:
            return torch.zeros(0, 0)
        return torch.stack([fresh[i] if i in fresh else self._image_cache[k] for i, k in enumerate(keys)])

    def probabilities(self, image: torch.Tensor, attr: str, words: Sequence[str]) -> np.ndarray:
        """(N, K) ``P(word | object)``: softmax over ``words`` of the scaled crop-prompt similarities."""
        text = self.text_embeddings(attr, words)
        return torch.softmax(self.logit_scale * image @ text.T, dim=1).numpy()

    # ---------------------------------------------------------------- the Backend protocol
    def bind(self, scene: SceneGraph, program: Program | None = None) -> CLIPGrounding:
        return CLIPGrounding(self, scene, program)

    # ---------------------------------------------------------------- whole expressions
    @torch.inference_mode()
    def ref_scores(self, scene: SceneGraph, expression: str) -> np.ndarray:
        """(N,) cosine similarity of each crop with the whole expression (no template, no parsing)."""
        tokens = self.tokenizer([str(expression)])
        if isinstance(tokens, torch.Tensor):
            tokens = tokens.to(self.device)
        t = self.model.encode_text(tokens).float()
        t = (t / t.norm(dim=-1, keepdim=True).clamp_min(1e-12)).cpu()[0]
        return (self.image_embeddings(scene) @ t).numpy()

    def ground(self, scene: SceneGraph, expression: str) -> int:
        """The object id whose crop best matches the whole expression (the parser-free CLIP baseline)."""
        if not len(scene):
            raise ValueError(f"scene {scene.scene_id!r} has no objects")
        return int(scene.ids[int(np.argmax(self.ref_scores(scene, expression)))])


class CLIPGrounding(SpatialFromBackend):
    """A CLIPBackend bound to one scene: the Grounding interface the executor calls."""

    def __init__(self, backend: CLIPBackend, scene: SceneGraph, program: Program | None):
        self.b, self.scene, self.n = backend, scene, len(scene)
        self.spatial = backend.spatial.bind(scene, program)
        self._image: torch.Tensor | None = None
        self._probs: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}
        if program is not None and any(s.name.split("_", 1)[0] in ("filter", "query", "same") for s in program.steps):
            self._prepare(program)

    def _prepare(self, program: Program) -> None:
        """Embed the crops and every word the program's attribute steps need, one pass each."""
        pairs: list[tuple[str, str]] = []
        for s in program.steps:
            head, _, attr = s.name.partition("_")
            if attr not in ATTRIBUTES:
                continue
            if head == "filter" and s.arg is not None:
                for a, words, _ in self._plan(attr, s.arg):
                    pairs += [(a, w) for w in words]
            elif head in ("query", "same"):
                pairs += [(attr, self.b.value_word(attr, v)) for v in self.b.values(attr)]
        self.b.encode_words(pairs)
        self.image()

    def image(self) -> torch.Tensor:
        if self._image is None:
            self._image = self.b.image_embeddings(self.scene)
        return self._image

    def probs(self, attr: str, words: Sequence[str]) -> np.ndarray:
        key = (attr, tuple(words))
        hit = self._probs.get(key)
        if hit is None:
            hit = self._probs[key] = self.b.probabilities(self.image(), attr, words)
        return hit

    def _plan(self, attr: str, concept: str) -> list[tuple[str, list[str], int]]:
        """The tests a filter makes: (template attribute, candidate words, index of the target word);
        an object is kept when it passes all of them."""
        b = self.b
        hit = b.vocab.resolve(ATTRIBUTE_KINDS[attr], str(concept))
        if hit is not None and hit[0] == attr:
            values = b.values(attr)
            return [(attr, [b.value_word(attr, v) for v in values], values.index(hit[1]))]
        if hit is not None and hit[0] == "open":
            sibs = b.siblings(hit[1])
            if sibs:
                cats = b.values("category")
                parent = b.catalogue[hit[1]].category
                return [("category", [b.value_word("category", v) for v in cats], cats.index(parent)),
                        ("category", [b.value_word("open", v) for v in sibs], sibs.index(hit[1]))]
        word = normalise(str(concept).replace("_", " "))
        words = [b.value_word(attr, v) for v in b.values(attr)]
        if word in words:
            return [(attr, words, words.index(word))]
        return [(attr, [*words, word], len(words))]

    def _keep(self, probs: np.ndarray, j: int) -> np.ndarray:
        if self.b.rule == "threshold":
            return probs[:, j] >= self.b.threshold
        return probs.argmax(1) == j

    def filter(self, attr: str, mask: np.ndarray, concept: str) -> np.ndarray:
        if not mask.any():
            return mask.copy()
        out = mask.copy()
        for a, words, j in self._plan(attr, concept):
            out &= self._keep(self.probs(a, words), j)
        return out

    def _query_index(self, attr: str) -> np.ndarray:
        words = [self.b.value_word(attr, v) for v in self.b.values(attr)]
        return self.probs(attr, words).argmax(1)

    def query(self, attr: str, obj: int) -> str:
        return self.b.values(attr)[int(self._query_index(attr)[obj])]

    def same(self, attr: str, obj: int) -> np.ndarray:
        pred = self._query_index(attr)
        out = pred == pred[obj]
        out[obj] = False
        return out


__all__ = ["CLIPBackend", "CLIPGrounding", "MissingDependency", "TEMPLATES", "import_open_clip",
           "load_open_clip", "object_crop"]
