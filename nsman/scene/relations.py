"""Spatial relation heuristics of the appendix, computed exactly on workspace-normalised boxes.

Reading: ``R[r, n, m]`` is true when "n is r of m" (robot's perspective). Clarifications of
DESIGN.md section 5: bigger/smaller use 0.45 as a relative volume margin, next-to compares the
Euclidean centre distance with 0.25, and no object is in a relation with itself.
"""

from __future__ import annotations

import numpy as np

from nsman.domain.spatial import NEXT_THRESHOLD, RELATIONS, SIZE_THRESHOLD


def relation_tensor(boxes: np.ndarray) -> np.ndarray:
    """(N, 6) boxes -> (len(RELATIONS), N, N) bool tensor in RELATIONS order."""
    b = np.asarray(boxes, dtype=float).reshape(-1, 6)
    x, y, _z, lx, ly, lz = (b[:, i] for i in range(6))
    xn, xm = x[:, None], x[None, :]
    yn, ym = y[:, None], y[None, :]
    lxn, lxm = lx[:, None], lx[None, :]
    lyn, lym = ly[:, None], ly[None, :]
    vol = lx * ly * lz
    vn, vm = vol[:, None], vol[None, :]
    x_overlap = np.abs(xn - xm) < (lxn + lxm) / 2
    dy = yn - ym
    half_ly = (lyn + lym) / 2
    centres = b[:, :3]
    dist = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=-1)
    rel = {
        "left": xn + lxn / 2 < xm - lxm / 2,
        "right": xn - lxn / 2 > xm + lxm / 2,
        "behind": x_overlap & (dy > half_ly),
        "front": x_overlap & (dy < -half_ly),
        "closer": yn + lyn / 2 < ym - lym / 2,
        "further": yn - lyn / 2 > ym + lym / 2,
        "bigger": vn > (1 + SIZE_THRESHOLD) * vm,
        "smaller": vn < vm / (1 + SIZE_THRESHOLD),
        "next": dist <= NEXT_THRESHOLD,
    }
    out = np.stack([rel[r] for r in RELATIONS])
    n = len(b)
    out[:, np.arange(n), np.arange(n)] = False
    return out


def hyper_relation_tensor(boxes: np.ndarray) -> np.ndarray:
    """(N, 6) boxes -> (2, N, N, N) bool: [0] "n closer to m than to k", [1] "n further from m than k".

    Only n distinct from both m and k, and m distinct from k, can be true.
    """
    b = np.asarray(boxes, dtype=float).reshape(-1, 6)
    p = b[:, :3]
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)  # d2[n, m]
    diff = d2[:, :, None] - d2[:, None, :]  # [n, m, k] = |pn-pm|^2 - |pn-pk|^2
    n = len(b)
    idx = np.arange(n)
    valid = np.ones((n, n, n), dtype=bool)
    valid[idx, idx, :] = False  # n == m
    valid[idx, :, idx] = False  # n == k
    valid[:, idx, idx] = False  # m == k
    return np.stack([(diff < 0) & valid, (diff > 0) & valid])

