"""Edge features of the scene graph (paper, "Relation Encoder"):
r_nm = [b_n ; b_m ; zeta(b_n, b_m)] and the hyper-relation features Delta r_nmk = r_nm - r_nk.

zeta is the appendix's binary relation tests, computed once in :func:`nsman.scene.relations.relation_tensor`.
"""

from __future__ import annotations

import numpy as np
import torch

from nsman.domain.spatial import RELATIONS
from nsman.scene.relations import relation_tensor

RELATION_FEATURE_DIM = 12 + len(RELATIONS)


def relation_features(boxes) -> torch.Tensor:
    """(N, 6) normalised boxes -> (N, N, 12 + len(RELATIONS)) float: r[n, m] = [b_n ; b_m ; zeta(b_n, b_m)]."""
    b = torch.as_tensor(np.asarray(boxes, dtype=np.float32)).reshape(-1, 6)
    n = b.shape[0]
    zeta = torch.from_numpy(relation_tensor(b.numpy())).permute(1, 2, 0).float()  # (N, N, R)
    return torch.cat([b[:, None, :].expand(n, n, 6), b[None, :, :].expand(n, n, 6), zeta], -1)


def hyper_relation_features(boxes=None, r: torch.Tensor | None = None) -> torch.Tensor:
    """(N, N, N, F): delta[n, m, k] = r[n, m] - r[n, k]; pass ``r`` to reuse computed relation features."""
    if r is None:
        r = relation_features(boxes)
    return r[:, :, None, :] - r[:, None, :, :]
