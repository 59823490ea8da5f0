"""Masked object crops I_n^c: the object's 2D box (padded, squared), pixels outside its mask set to
the background value, resized to the encoder's input size."""

from __future__ import annotations

import numpy as np

from nsman.scene.graph import pixel_box


def masked_crop(rgb: np.ndarray, mask: np.ndarray, size: int, pad: float = 0.1, background: int = 0) -> np.ndarray:
    """(H, W, 3) uint8 + (H, W) bool -> (size, size, 3) uint8."""
    import cv2

    if not mask.any():
        return np.full((size, size, 3), background, np.uint8)
    u0, v0, u1, v1 = (np.intp(b) for b in pixel_box(mask))  # numpy ints, as np.nonzero gave
    side = int(np.ceil(max(v1 - v0, u1 - u0) * (1 + 2 * pad))) + 1
    cv, cu = (v0 + v1) // 2, (u0 + u1) // 2
    top, left = cv - side // 2, cu - side // 2
    canvas = np.full((side, side, 3), background, np.uint8)
    H, W = mask.shape
    rs, re, cs, ce = max(top, 0), min(top + side, H), max(left, 0), min(left + side, W)
    patch = np.where(mask[rs:re, cs:ce, None], rgb[rs:re, cs:ce], background)
    canvas[rs - top : re - top, cs - left : ce - left] = patch
    return cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA if side > size else cv2.INTER_LINEAR)


def masked_crops(rgb: np.ndarray, masks: np.ndarray, size: int, pad: float = 0.1) -> np.ndarray:
    """(K, H, W) masks -> (K, size, size, 3) uint8."""
    if len(masks) == 0:
        return np.zeros((0, size, size, 3), np.uint8)
    return np.stack([masked_crop(rgb, m, size, pad) for m in masks])
