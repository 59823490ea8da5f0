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


MAX_HYPER_OBJECTS = 200  # the full (2, N, N, N) tensor takes ~10 N^3 bytes: 80 MB at 200 objects, 10 GB at 1,000


def hyper_relation_tensor(boxes: np.ndarray) -> np.ndarray:
    """(N, 6) boxes -> (2, N, N, N) bool: [0] "n closer to m than to k", [1] "n further from m than k".

    Only n distinct from both m and k, and m distinct from k, can be true. Its memory grows as N^3: a scene
    of more than MAX_HYPER_OBJECTS objects is a ValueError saying so (:func:`hyper_relation_slice` answers
    one (m, k) pair, as the executor needs, in O(N)).
    """
    b = np.asarray(boxes, dtype=float).reshape(-1, 6)
    if len(b) > MAX_HYPER_OBJECTS:
        raise ValueError(f"hyper relations of {len(b)} objects: the full tensor is bounded to {MAX_HYPER_OBJECTS} "
                         f"objects (N^3 memory, {10 * len(b) ** 3 / 2**30:.1f} GiB here); ask one pair with "
                         "hyper_relation_slice")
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



def hyper_relation_slice(boxes: np.ndarray, m: int, k: int) -> np.ndarray:
    """``hyper_relation_tensor(boxes)[:, :, m, k]`` without the N^3 tensor: (2, N) bool, the same values."""
    b = np.asarray(boxes, dtype=float).reshape(-1, 6)
    p = b[:, :3]
    diff = ((p - p[m]) ** 2).sum(-1) - ((p - p[k]) ** 2).sum(-1)  # |pn-pm|^2 - |pn-pk|^2
    valid = np.ones(len(b), dtype=bool)
    valid[[m, k]] = False
    if m == k:
        valid[:] = False
    return np.stack([(diff < 0) & valid, (diff > 0) & valid])
