"""Predicted-to-ground-truth object matching by mask IoU (Hungarian), as used by evaluation and the caches."""

from __future__ import annotations

import numpy as np


def mask_iou(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(P, H, W) bool x (G, H, W) bool -> (P, G) IoU."""
    p = pred.reshape(len(pred), -1).astype(np.float32)
    g = gt.reshape(len(gt), -1).astype(np.float32)
    if len(p) == 0 or len(g) == 0:
        return np.zeros((len(p), len(g)), np.float32)
    inter = p @ g.T
    union = p.sum(1)[:, None] + g.sum(1)[None, :] - inter
    return inter / np.maximum(union, 1)


def gt_masks(mask: np.ndarray, ids) -> np.ndarray:
    return np.stack([mask == i for i in ids]) if len(ids) else np.zeros((0, *mask.shape), bool)


def match(pred: np.ndarray, gt: np.ndarray, gt_ids, iou_threshold: float = 0.5):
    """Hungarian matching maximising IoU; pairs under ``iou_threshold`` are dropped.

    Returns (object_ids (P,) with the matched ground-truth id or -1, iou (P,) of each match, the IoU matrix).
    """
    from scipy.optimize import linear_sum_assignment

    gt_ids = np.asarray(gt_ids, int)
    iou = mask_iou(pred, gt)
    ids = np.full(len(pred), -1, int)
    best = np.zeros(len(pred), np.float32)
    if iou.size:
        r, c = linear_sum_assignment(-iou)
        ok = iou[r, c] >= iou_threshold
        ids[r[ok]] = gt_ids[c[ok]]
        best[r[ok]] = iou[r[ok], c[ok]]
    return ids, best, iou
