"""The pixels of a scene for image-level grounders: the RGB image and one boolean mask per object.

The CLIP grounder (:mod:`nsman.models.clip_grounder`) crops each object's mask from the image, and
the set-of-marks prompt builder (:mod:`nsman.models.set_of_marks`) draws the masks' outlines and
numbers on it; both get them here, for a :class:`~nsman.scene.graph.SceneGraph`, in the scene's object
order (row ``i`` of the masks is ``scene.objects[i]``).

    images = SceneImages(dataset_dir="data/mini")
    rgb, masks = images(scene)        # (H, W, 3) uint8, (N, H, W) bool

Where the pixels come from, first hit wins:

1. ``images`` given to the constructor: ``scene_id -> (rgb, masks)`` with ``masks`` either an
   ``(N, H, W)`` bool stack in object order or an ``(H, W)`` instance-id image (``mask.png``'s format:
   object ``o`` is ``mask == o.id``);
2. the scene object itself, when it carries ``rgb`` and ``masks`` attributes (a perceived scene);
3. ``dataset_dir``: the dataset layout of DESIGN.md section 3,
   ``<dataset_dir>/scenes/<split>/<scene_id>/{rgb.png, mask.png}``, the split read off the scene id
   (``val_000012`` -> ``val``); object ``o``'s mask is ``mask.png == o.id``. So a scene graph of the
   dataset and a detection scene of the feature cache (whose object ids are the matched ground-truth ids)
   both get the ground-truth masks ("GT segmentation").

Nothing found is an :class:`~nsman.scene.dataset.ImageError` naming the scene and how to supply its
images. The last ``cache_size`` scenes read from disk are kept.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nsman.scene.dataset import ImageError, read_image, scene_dir
from nsman.scene.graph import SceneGraph


def split_of(scene_id: str) -> str:
    """The split of a dataset scene id (``<split>_<index:06d>``): ``gen_test_000003`` -> ``gen_test``."""
    head, sep, tail = str(scene_id).rpartition("_")
    if not sep or not head or not tail.isdigit():
        raise ImageError(f"scene {scene_id!r}: not a dataset scene id (<split>_<index>), so its folder is unknown; "
                         "pass its images (images={scene_id: (rgb, masks)})")
    return head


def object_masks(scene: SceneGraph, masks: np.ndarray, where: str = "") -> np.ndarray:
    """(N, H, W) bool masks in ``scene``'s object order from an (H, W) instance-id image or an (N, H, W) stack."""
    m = np.asarray(masks)
    if m.ndim == 2:
        return np.stack([m == o.id for o in scene.objects]) if len(scene) else np.zeros((0, *m.shape), bool)
    if m.ndim == 3 and len(m) == len(scene):
        return m.astype(bool, copy=False)
    raise ImageError(f"{where or 'scene ' + repr(scene.scene_id)}: masks of shape {m.shape}: expected an (H, W) "
                     f"instance-id image or one (H, W) mask per object ({len(scene)} objects)")


def _check(scene: SceneGraph, rgb: Any, masks: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ImageError(f"{where}: rgb: expected an (H, W, 3) uint8 image, got {rgb.dtype} {rgb.shape}")
    m = object_masks(scene, masks, where)
    if m.shape[1:] != rgb.shape[:2]:
        raise ImageError(f"{where}: masks of size {m.shape[1:]} but an image of size {rgb.shape[:2]}")
    return rgb, m


class SceneImages:
    """``scene -> (rgb (H, W, 3) uint8, masks (N, H, W) bool)`` (see the module doc for the sources)."""

    def __init__(self, dataset_dir: str | Path | None = None,
                 images: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None, cache_size: int = 8):
        self.dataset_dir = Path(dataset_dir) if dataset_dir else None
        self.images = dict(images or {})
        self.cache_size = int(cache_size)
        self._disk: OrderedDict[str, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    def __call__(self, scene: SceneGraph) -> tuple[np.ndarray, np.ndarray]:
        sid = scene.scene_id
        if sid in self.images:
            rgb, masks = self.images[sid]
            return _check(scene, rgb, masks, f"scene {sid!r} (given images)")
        rgb, masks = getattr(scene, "rgb", None), getattr(scene, "masks", None)
        if rgb is not None and masks is not None:
            return _check(scene, rgb, masks, f"scene {sid!r}")
        if self.dataset_dir is None:
            raise ImageError(f"scene {sid!r}: no image to ground on; give the dataset folder (dataset_dir=..., "
                             "e.g. ${paths.dataset_dir}) or the scene's images (images={scene_id: (rgb, masks)})")
        hit = self._disk.get(sid)
        if hit is None:
            d = scene_dir(self.dataset_dir, split_of(sid), sid)
            rgb = read_image(d / "rgb.png", "rgb")
            ids = read_image(d / "mask.png", "mask")
            if ids.shape != rgb.shape[:2]:
                raise ImageError(f"{d / 'mask.png'}: size {ids.shape[::-1]} differs from rgb.png {rgb.shape[1::-1]}")
            hit = (rgb, ids)
            self._disk[sid] = hit
            while len(self._disk) > max(self.cache_size, 1):
                self._disk.popitem(last=False)
        self._disk.move_to_end(sid)
        return hit[0], object_masks(scene, hit[1])


__all__ = ["SceneImages", "object_masks", "split_of"]
