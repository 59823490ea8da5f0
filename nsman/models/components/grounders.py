"""Concept grounders (paper, "Concept Grounding", Fig. 3): plain ``nn.Module`` s.

- :class:`VisualGrounder` F^alpha (one per attribute: colour, material, category): a two-tower
  MLP with GELU, ``F(n, c) = < v_hat_n, e_hat_c >`` (cosine similarity of the object tower's
  ``Theta_2 gelu(Theta_1 v_n)`` and the concept tower's ``Theta_2^e gelu(Theta_1^e e_c)``).
- :class:`SpatialGrounder` F^R over r_nm and F^H over delta r_nmk:
  ``F(x, c) = Theta_j . normalise(Theta_1 x  (*)  Theta_e e_c)``, a logit per pair / triple.
  Locations F^L aggregate sigma(F^R) over a set (:func:`location_scores`).
- :class:`Grounders` holds the three visual grounders, F^R, F^H, the concept memory, the margin
  gamma, the calibrated filter thresholds and the input standardisation of the visual features.

Training losses live here too: :func:`hinge_loss` (hard-margin hinge with in-batch negatives)
and :func:`pairs_bce` (binary cross-entropy over all pairs / triples of a scene).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from nsman.domain.spatial import HYPER_RELATIONS, RELATIONS
from nsman.dsl.primitives import ATTRIBUTE_KINDS, ATTRIBUTES
from nsman.models.components.concept_memory import ConceptMemory
from nsman.perception.relation_features import RELATION_FEATURE_DIM
from nsman.scene.relations import hyper_relation_tensor

RELATION_DIM = RELATION_FEATURE_DIM  # r_nm = [b_n ; b_m ; zeta(b_n, b_m)]
# F^H inputs: "delta" = delta r_nmk = r_nm - r_nk (the paper; b_n cancels out of it, so "n is closer
# to m than to k" is not a function of it), "delta_pair" = [delta r_nmk ; r_nm], "delta_zeta" =
# [delta r_nmk ; r_nm ; zeta^H(b_n, b_m, b_k)]: the appendix's hyper-relation tests on the boxes, as
# r_nm carries zeta, the binary relation tests.
HYPER_INPUTS = ("delta", "delta_pair", "delta_zeta")
HYPER_DIMS = {"delta": RELATION_DIM, "delta_pair": 2 * RELATION_DIM, "delta_zeta": 2 * RELATION_DIM + len(HYPER_RELATIONS)}
# The concept kinds ``query_<attr>`` chooses among (open instance names are filter-only).
QUERY_KINDS = {a: (a,) for a in ATTRIBUTES}


class VisualGrounder(nn.Module):
    """F^alpha: cosine similarity between projected object features and projected concept embeddings."""

    def __init__(self, visual_dim: int, text_dim: int, joint_dim: int = 256):
        super().__init__()
        self.obj = nn.Sequential(nn.Linear(visual_dim, joint_dim), nn.GELU(), nn.Linear(joint_dim, joint_dim))
        self.txt = nn.Sequential(nn.Linear(text_dim, joint_dim), nn.GELU(), nn.Linear(joint_dim, joint_dim))

    def embed_objects(self, v: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.obj(v), dim=-1)

    def embed_concepts(self, e: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.txt(e), dim=-1)

    def forward(self, v: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """(N, Dv), (K, De) -> (N, K) similarities in [-1, 1]."""
        return self.embed_objects(v) @ self.embed_concepts(e).T


class SpatialGrounder(nn.Module):
    """F^R / F^H: a logit per (pair or triple feature, concept)."""

    def __init__(self, feature_dim: int, text_dim: int, joint_dim: int = 128, hidden: int = 0):
        super().__init__()
        # hidden > 0 replaces the linear Theta_1 by a GELU MLP (an option for F^H, see Grounders)
        self.feat = (nn.Sequential(nn.Linear(feature_dim, hidden), nn.GELU(), nn.Linear(hidden, joint_dim))
                     if hidden else nn.Linear(feature_dim, joint_dim))
        self.txt = nn.Linear(text_dim, joint_dim)
        self.out = nn.Linear(joint_dim, 1)

    def forward(self, x: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """(..., D), (K, De) -> (K, ...) logits."""
        h = self.feat(x)
        t = self.txt(e).reshape(e.shape[0], *([1] * (h.dim() - 1)), -1)
        z = F.normalize(h.unsqueeze(0) * t, dim=-1)
        return self.out(z).squeeze(-1)


def location_scores(rel_logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """F^L(n, c) = sum_{m in V1, m != n} sigma(F^R(n, m, c)) for n in V1 (0 outside); (N, N) -> (N,)."""
    p = torch.sigmoid(rel_logits) * mask[None, :].to(rel_logits.dtype)
    p = p - torch.diag_embed(torch.diagonal(p))
    return p.sum(1) * mask.to(p.dtype)


class Grounders(nn.Module):
    def __init__(self, visual_dim: int, text_dim: int, joint_dim: int = 256, spatial_dim: int = 128,
                 gamma: float = 0.2, memory: ConceptMemory | None = None, hyper_input: str = "delta",
                 hyper_hidden: int = 0, relation_hidden: int = 0):
        super().__init__()
        if hyper_input not in HYPER_INPUTS:
            raise ValueError(f"hyper_input must be one of {', '.join(HYPER_INPUTS)}, got {hyper_input!r}")
        self.visual_dim, self.text_dim, self.gamma, self.hyper_input = visual_dim, text_dim, gamma, hyper_input
        self.visual = nn.ModuleDict({a: VisualGrounder(visual_dim, text_dim, joint_dim) for a in ATTRIBUTES})
        # relation_hidden > 0: F^R's Theta_1 is a GELU MLP too (a departure, see docs/grounders.md)
        self.relation = SpatialGrounder(RELATION_DIM, text_dim, spatial_dim, relation_hidden)
        self.hyper = SpatialGrounder(HYPER_DIMS[hyper_input], text_dim, spatial_dim, hyper_hidden)
        self.memory = memory if memory is not None else ConceptMemory()
        self.register_buffer("v_mean", torch.zeros(visual_dim))
        self.register_buffer("v_std", torch.ones(visual_dim))
        # Absolute similarity floor per attribute for ``filter`` (calibrated on training objects;
        # -inf leaves the pure Table-1 margin rule).
        self.register_buffer("filter_floor", torch.full((len(ATTRIBUTES),), float("-inf")))
        self.concept_floor: dict[str, dict[str, float]] = {}  # attr -> "kind:value" -> floor
        # attr -> "kind:value" -> the concepts an object of it may also be ("book" <-> "book_coding"),
        # from the training labels; the competitive filter rule never lets them compete.
        self.concept_compat: dict[str, dict[str, list[str]]] = {}

    def hyper_inputs(self, rel: torch.Tensor) -> torch.Tensor:
        """F^H's input from (N, N, D) relation features: delta r_nmk (paper), [delta r_nmk ; r_nm], or
        [delta r_nmk ; r_nm ; zeta^H], zeta^H from the boxes b_n that r_nm starts with."""
        delta = rel[:, :, None, :] - rel[:, None, :, :]
        if self.hyper_input == "delta":
            return delta
        parts = [delta, rel[:, :, None, :].expand_as(delta)]
        if self.hyper_input == "delta_zeta":
            boxes = rel[:, 0, :6] if rel.shape[0] else rel.new_zeros((0, 6))
            zeta = torch.from_numpy(hyper_relation_tensor(boxes.detach().cpu().numpy()))  # (H, N, N, N)
            parts.append(zeta.permute(1, 2, 3, 0).to(rel))
        return torch.cat(parts, dim=-1)

    def standardise(self, v: torch.Tensor) -> torch.Tensor:
        return (v - self.v_mean) / self.v_std

    def floor(self, attr: str, concept: str | None = None) -> float:
        """The filter's similarity floor: the concept's own (calibrated for seen concepts) when the
        word names one, else the attribute's (any other word, e.g. an unseen synonym)."""
        if concept is not None and self.concept_floor.get(attr):
            hit = self.memory.resolve(ATTRIBUTE_KINDS[attr], concept)
            if hit is not None and f"{hit[0]}:{hit[1]}" in self.concept_floor[attr]:
                return self.concept_floor[attr][f"{hit[0]}:{hit[1]}"]
        return float(self.filter_floor[ATTRIBUTES.index(attr)])

    def get_extra_state(self) -> dict:
        return {"concept_floor": self.concept_floor, "concept_compat": self.concept_compat}

    def set_extra_state(self, state: dict) -> None:
        self.concept_floor = dict((state or {}).get("concept_floor", {}))
        self.concept_compat = dict((state or {}).get("concept_compat", {}))

    def competitors(self, attr: str, concept: tuple[str, str]) -> list[int] | None:
        """Rows of ``concept_matrix(attr)`` that rival ``concept`` in the competitive filter: every trained
        value of the attribute's kinds except itself and the concepts an object of it may also be (values
        never trained on are no rivals: their text-only embeddings out-score trained concepts on many
        objects). None when the concept was never trained on or the checkpoint holds no table."""
        compat = self.concept_compat.get(attr)
        key = f"{concept[0]}:{concept[1]}"
        if not compat or key not in compat:
            return None
        skip = set(compat[key]) | {key}
        keys, _ = self.concept_matrix(attr)
        return [i for i, (k, v) in enumerate(keys)
                if f"{k}:{v}" not in skip and f"{k}:{v}" in compat]

    def concept_matrix(self, attr: str) -> tuple[list[tuple[str, str]], torch.Tensor]:
        """Every concept a ``filter_<attr>`` argument may name (category: categories + instances)."""
        return self.memory.matrix(ATTRIBUTE_KINDS[attr])

    def query_matrix(self, attr: str) -> tuple[list[tuple[str, str]], torch.Tensor]:
        return self.memory.matrix(QUERY_KINDS[attr])

    def relation_matrix(self) -> torch.Tensor:
        keys, mat = self.memory.matrix("relation")
        order = {v: i for i, (_, v) in enumerate(keys)}
        return mat[[order[r] for r in RELATIONS]]

    def hyper_matrix(self) -> torch.Tensor:
        keys, mat = self.memory.matrix("hyper")
        order = {v: i for i, (_, v) in enumerate(keys)}
        return mat[[order[h] for h in HYPER_RELATIONS]]


# ----------------------------------------------------------------------------- losses


def hinge_loss(sim: torch.Tensor, positive: torch.Tensor, gamma: float) -> torch.Tensor:
    """Hard-margin hinge loss with in-batch negatives.

    ``sim[i, j]`` = F(object_i, concept_j) for a batch of B positive pairs (i, i); ``positive[i, j]``
    marks pairs that also match (never used as negatives). Both directions: each positive pair must
    beat every negative concept for its object and every negative object for its concept by gamma.
    """
    pos = sim.diagonal()
    neg = ~positive
    neg = neg & ~torch.eye(sim.shape[0], dtype=torch.bool, device=sim.device)
    l_concept = F.relu(gamma + sim - pos[:, None]) * neg  # object i vs negative concepts j
    l_object = F.relu(gamma + sim - pos[None, :]) * neg  # concept j vs negative objects i
    denom = neg.sum().clamp_min(1)
    return (l_concept.sum() + l_object.sum()) / denom


def pairs_bce(logits: torch.Tensor, labels: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy over the valid pairs / triples (``valid`` broadcasts over concepts)."""
    v = valid.expand_as(logits)
    return F.binary_cross_entropy_with_logits(logits[v], labels[v].float())
