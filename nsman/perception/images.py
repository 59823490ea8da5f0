"""Read a scene folder's RGB-D images and the dataset camera; every error names the file."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from nsman.scene.graph import Workspace
from nsman.world.camera import Camera


class ImageError(ValueError):
    """A scene image is missing or unreadable; the message names its path."""


def read_image(path: str | Path, kind: str) -> np.ndarray:
    """``kind``: ``rgb`` (H, W, 3 uint8, RGB order), ``depth`` (H, W uint16 mm) or ``mask`` (H, W uint8)."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: no such image")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageError(f"{path}: cannot decode (corrupt or not an image)")
    if kind == "rgb":
        if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
            raise ImageError(f"{path}: expected an 8-bit RGB image, got {img.dtype} {img.shape}")
        return cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    if kind == "depth":
        if img.ndim != 2 or img.dtype != np.uint16:
            raise ImageError(f"{path}: expected a uint16 depth image (mm), got {img.dtype} {img.shape}")
        return img
    if kind == "mask":
        if img.ndim != 2 or img.dtype != np.uint8:
            raise ImageError(f"{path}: expected a uint8 instance-id image, got {img.dtype} {img.shape}")
        return img
    raise ValueError(f"unknown image kind {kind!r}")


def read_rgbd(scene_dir: str | Path, with_mask: bool = False):
    """-> (rgb uint8 (H,W,3), depth in metres float32 (H,W), mask uint8 or None)."""
    d = Path(scene_dir)
    rgb = read_image(d / "rgb.png", "rgb")
    depth = read_image(d / "depth.png", "depth")
    if depth.shape != rgb.shape[:2]:
        raise ImageError(f"{d / 'depth.png'}: size {depth.shape[::-1]} differs from rgb.png {rgb.shape[1::-1]}")
    mask = read_image(d / "mask.png", "mask") if with_mask else None
    if mask is not None and mask.shape != rgb.shape[:2]:
        raise ImageError(f"{d / 'mask.png'}: size {mask.shape[::-1]} differs from rgb.png {rgb.shape[1::-1]}")
    return rgb, depth.astype(np.float32) / 1000.0, mask


def load_meta(dataset_dir: str | Path) -> dict:
    path = Path(dataset_dir) / "meta.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (generate the dataset: python scripts/generate_data.py data=<name>)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: malformed JSON ({e.msg} at line {e.lineno})") from None


def camera_from_meta(meta: dict) -> Camera:
    """The dataset camera (intrinsics + pose) from meta.json's ``camera`` block."""
    c = meta.get("camera")
    if not isinstance(c, dict):
        raise ValueError("meta.json: camera: missing")
    try:
        cam = replace(Camera(), width=int(c["width"]), height=int(c["height"]), pos=tuple(c["position"]),
                      target=tuple(c["target"]), fovy=float(c["fovy_deg"]))
    except KeyError as e:
        raise ValueError(f"meta.json: camera.{e.args[0]}: missing") from None
    if abs(cam.fy - float(c.get("fy", cam.fy))) > 1e-3:
        raise ValueError(f"meta.json: camera.fy: {c['fy']} disagrees with fovy_deg {cam.fovy} (expected {cam.fy:.4f})")
    return cam


def workspace_from_meta(meta: dict) -> Workspace:
    w = meta.get("workspace", {})
    return Workspace(**{k: float(w[k]) for k in ("width", "depth", "height") if k in w})
