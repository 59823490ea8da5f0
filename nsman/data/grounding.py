"""Grounder training data (curriculum stage 1, paper "Training Paradigm").

Visual supervision is isolated from the execution traces of the dataset's ground-truth programs:
every ``filter_<attr>[c]`` step gives (object, concept) positives (its output set) and every
``query_<attr>`` step gives (its input object, the answer). Objects are the cached detections of
the feature cache, matched to ground-truth ids through ``object_ids``. The ground-truth labels of
the matched objects mark which in-batch pairs are also positive, so none is used as a negative.

Spatial supervision is binary over all pairs (relations) and all triples (hyper-relations) of
each scene's matched detections, with relation features computed from the detections' boxes
(:func:`nsman.perception.relation_features.relation_features`) and labels from the ground-truth scene graph
(the same relations the symbolic executor's traces use).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, IterableDataset

from nsman.data.features import FeatureCache, SceneFeatures, feature_cache_path, load_feature_cache
from nsman.domain.vocabulary import Vocabulary, vocabulary
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.dsl.primitives import ATTRIBUTE_KINDS, ATTRIBUTES
from nsman.perception.relation_features import relation_features
from nsman.scene.dataset import GENERATE, QuestionDataError, questions_path, read_jsonl, scene_dir, split_dir
from nsman.scene.graph import SceneGraph
from nsman.scene.io import load_scene


def attribute_keys(vocab: Vocabulary, attr: str) -> list[tuple[str, str]]:
    """The (kind, value) concepts of ``filter_<attr>``, in concept-memory order."""
    return [(k, v) for k in ATTRIBUTE_KINDS[attr] for v in vocab.values(k)]


@dataclass
class SceneTensors:
    scene_id: str
    rel: torch.Tensor  # (N, N, D) relation features
    rel_labels: torch.Tensor  # (R, N, N) bool
    rel_valid: torch.Tensor  # (N, N) bool: both matched, n != m
    hyp_labels: torch.Tensor  # (H, N, N, N) bool
    hyp_valid: torch.Tensor  # (N, N, N) bool


@dataclass
class GroundingSplit:
    name: str
    visual: torch.Tensor  # (M, Dv) every detection of every scene
    matched: torch.Tensor  # (M,) bool
    labels: dict[str, torch.Tensor]  # attr -> (M,) index into attribute_keys(attr), -1 unknown
    open_label: torch.Tensor  # (M,) index into attribute_keys("category") of the instance, -1 none
    positives: dict[str, torch.Tensor] = field(default_factory=dict)  # attr -> (P, 2) [row, concept]
    scenes: list[SceneTensors] = field(default_factory=list)
    instances: list[str] = field(default_factory=list)  # (M,) the matched object's catalogue instance ("" unmatched)
    supervised: torch.Tensor | None = None  # (M,) bool: rows whose labels training may use (None: every matched row)


def scene_tensors(scene: SceneGraph, feats: SceneFeatures) -> SceneTensors:
    ids = feats.object_ids.numpy()
    gt_row = np.array([scene.index_of.get(int(i), -1) for i in ids])
    ok = gt_row >= 0
    n = len(ids)
    rel = relation_features(feats.boxes)
    g = np.where(ok, gt_row, 0)
    rl = torch.from_numpy(scene.relations[:, g][:, :, g])
    hl = torch.from_numpy(scene.hyper_relations[:, g][:, :, g][:, :, :, g])
    okt = torch.from_numpy(ok)
    eye = torch.eye(n, dtype=torch.bool)
    rv = okt[:, None] & okt[None, :] & ~eye
    hv = okt[:, None, None] & okt[None, :, None] & okt[None, None, :]
    hv &= ~eye[:, :, None] & ~eye[:, None, :] & ~eye[None, :, :]
    return SceneTensors(scene.scene_id, rel, rl, rv, hl, hv)  # F^H inputs: Grounders.hyper_inputs(rel)


def trace_positives(scene: SceneGraph, programs: list[str], backend: SymbolicBackend) -> set[tuple[int, str, str, str]]:
    """(gt id, attr, kind, value) pairs isolated from the filter / query steps of the programs' traces."""
    out: set[tuple[int, str, str, str]] = set()
    for text in programs:
        res = execute(text, scene, backend)
        for t in res.trace:
            name = t.step.name
            if name.startswith("filter_"):
                attr = name[7:]
                kind, value = backend.resolve(ATTRIBUTE_KINDS[attr], t.step.arg)
                out.update((i, attr, kind, value) for i in t.output)
            elif name.startswith("query_"):
                attr = name[6:]
                out.add((t.inputs[0], attr, attr, t.output))
    return out


def build_split(dataset_dir: str | Path, split: str, cache: FeatureCache, vocab: Vocabulary | None = None,
                with_positives: bool = True, max_scenes: int | None = None) -> GroundingSplit:
    dataset_dir = Path(dataset_dir)
    vocab = vocab or vocabulary()
    keys = {a: {k: i for i, k in enumerate(attribute_keys(vocab, a))} for a in ATTRIBUTES}
    programs: dict[str, list[str]] = {}
    qpath = questions_path(dataset_dir, split)
    if with_positives:  # the concept positives come from the split's questions: without them, say so
        if not qpath.is_file():
            raise QuestionDataError(f"{qpath}: no such question file (the grounders' concept positives come from it); "
                                    f"{GENERATE}, or python scripts/generate_questions.py scenes={split_dir(dataset_dir, split)}")
        for q in read_jsonl(qpath, ("scene_id", "program")):
            programs.setdefault(q["scene_id"], []).append(q["program"])
    backend = SymbolicBackend(vocab)
    vis, matched, open_l, scenes, instances = [], [], [], [], []
    labels: dict[str, list[int]] = {a: [] for a in ATTRIBUTES}
    pos: dict[str, list[tuple[int, int]]] = {a: [] for a in ATTRIBUTES}
    sids = sorted(cache.scenes)[:max_scenes]
    row0 = 0
    for sid in sids:
        feats = cache.scenes[sid]
        scene = load_scene(scene_dir(dataset_dir, split, sid) / "scene.json")
        ids = [int(i) for i in feats.object_ids]
        row_of = {oid: row0 + j for j, oid in enumerate(ids) if oid >= 0}
        for oid in ids:
            o = scene.objects[scene.index_of[oid]] if oid in scene.index_of else None
            matched.append(o is not None)
            for a in ATTRIBUTES:
                labels[a].append(keys[a].get((a, o.attribute(a)), -1) if o is not None else -1)
            open_l.append(keys["category"].get(("open", o.instance), -1) if o is not None else -1)
            instances.append(o.instance if o is not None else "")
        for oid, attr, kind, value in trace_positives(scene, programs.get(sid, []), backend):
            if oid in row_of and (kind, value) in keys[attr]:
                pos[attr].append((row_of[oid], keys[attr][(kind, value)]))
        vis.append(feats.visual.float())
        scenes.append(scene_tensors(scene, feats))
        row0 += len(ids)
    return GroundingSplit(
        name=split,
        visual=torch.cat(vis) if vis else torch.zeros(0, cache.dim),
        matched=torch.tensor(matched, dtype=torch.bool),
        labels={a: torch.tensor(v, dtype=torch.long) for a, v in labels.items()},
        open_label=torch.tensor(open_l, dtype=torch.long),
        positives={a: torch.tensor(sorted(set(v)), dtype=torch.long).reshape(-1, 2) for a, v in pos.items()},
        scenes=scenes,
        instances=instances,
    )


def few_shot_rows(split: GroundingSplit, per_instance: int | None, seed: int) -> torch.Tensor:
    """(M,) bool: ``per_instance`` matched rows (object occurrences) of every catalogue instance, drawn with ``seed``
    (an instance with fewer occurrences keeps them all); None: every matched row."""
    if per_instance is None:
        return split.matched.clone()
    out = torch.zeros_like(split.matched)
    by_instance: dict[str, list[int]] = {}
    for r in torch.nonzero(split.matched).flatten().tolist():
        by_instance.setdefault(split.instances[r], []).append(r)
    gen = torch.Generator().manual_seed(int(seed))
    for inst in sorted(by_instance):
        rows = by_instance[inst]
        for j in torch.randperm(len(rows), generator=gen)[: int(per_instance)].tolist():
            out[rows[j]] = True
    return out


def label_positives(split: GroundingSplit, rows: torch.Tensor) -> dict[str, torch.Tensor]:
    """(row, concept) positives from the ground-truth labels of ``rows`` (bool mask): each attribute's value, and for
    category also the instance-level (open) concept: the supervision of labelled object crops (Table 3's fine-tuning)."""
    idx = torch.nonzero(rows).flatten()
    out = {}
    for a in ATTRIBUTES:
        lab = split.labels[a][idx]
        pairs = [torch.stack([idx[lab >= 0], lab[lab >= 0]], 1)]
        if a == "category":
            op = split.open_label[idx]
            pairs.append(torch.stack([idx[op >= 0], op[op >= 0]], 1))
        out[a] = torch.unique(torch.cat(pairs), dim=0).reshape(-1, 2)
    return out


def restrict_positives(split: GroundingSplit, rows: torch.Tensor) -> dict[str, torch.Tensor]:
    """The split's (trace) positives whose row is in ``rows``."""
    return {a: p[rows[p[:, 0]]] if len(p) else p for a, p in split.positives.items()}


def positive_matrix(split: GroundingSplit, attr: str, rows: torch.Tensor, concepts: torch.Tensor) -> torch.Tensor:
    """(B, B) bool: object rows[i] matches concept concepts[j] (its value, or its instance for category)."""
    lab = split.labels[attr][rows]
    out = lab[:, None] == concepts[None, :]
    if attr == "category":
        op = split.open_label[rows]
        out |= (op[:, None] == concepts[None, :]) & (op[:, None] >= 0)
    return out


class _TrainBatches(IterableDataset):
    """Each epoch: a fresh permutation of the positives of every attribute, cut into batches, and
    ``scenes_per_batch`` random scenes per batch for the spatial grounders."""

    def __init__(self, split: GroundingSplit, batch_size: int, scenes_per_batch: int, seed: int):
        self.split, self.bs, self.spb = split, batch_size, scenes_per_batch
        self.n_keys = {a: len(attribute_keys(vocabulary(), a)) for a in ATTRIBUTES}
        self.gen = torch.Generator().manual_seed(seed)
        most = max((len(p) for p in split.positives.values()), default=0)
        self.steps = max(1, math.ceil(most / batch_size), math.ceil(len(split.scenes) / max(1, scenes_per_batch)))

    def __len__(self) -> int:
        return self.steps

    def __iter__(self):
        s = self.split
        perms = {a: torch.randperm(len(p), generator=self.gen) for a, p in s.positives.items()}
        scene_perm = torch.randperm(len(s.scenes), generator=self.gen)
        for i in range(self.steps):
            batch = {"visual": {}, "scenes": []}
            for a, p in s.positives.items():
                if len(p) < 2:
                    continue
                idx = perms[a][(torch.arange(self.bs) + i * self.bs) % len(p)][: min(self.bs, len(p))]
                rows, concepts = p[idx, 0], p[idx, 1]
                batch["visual"][a] = {
                    "v": s.visual[rows], "concept": concepts, "positive": positive_matrix(s, a, rows, concepts),
                    "positive_all": positive_matrix(s, a, rows, torch.arange(self.n_keys[a])),
                }
            for j in range(self.spb):
                batch["scenes"].append(s.scenes[int(scene_perm[(i * self.spb + j) % len(s.scenes)])])
            yield batch


class GroundingDataModule(pl.LightningDataModule):
    def __init__(self, dataset_dir: str, encoder: str = "efficientnet_lite0", segmentation: str = "gt",
                 batch_size: int = 128, scenes_per_batch: int = 8, seed: int = 0, max_scenes: int | None = None,
                 train_split: str = "train", val_split: str = "val", positives: str = "traces",
                 per_instance: int | None = None):
        super().__init__()
        if positives not in ("traces", "labels"):
            raise ValueError(f"datamodule.positives={positives!r}: expected traces or labels")
        if per_instance is not None and int(per_instance) < 0:
            raise ValueError(f"datamodule.per_instance={per_instance!r}: expected null or a count >= 0")
        self.positives, self.per_instance = positives, per_instance
        self.dataset_dir, self.encoder, self.segmentation = dataset_dir, encoder, segmentation
        self.batch_size, self.scenes_per_batch, self.seed, self.max_scenes = batch_size, scenes_per_batch, seed, max_scenes
        self.train_split, self.val_split = train_split, val_split
        self.train: GroundingSplit | None = None
        self.val: GroundingSplit | None = None

    def cache(self, split: str) -> FeatureCache:
        return load_feature_cache(feature_cache_path(self.dataset_dir, self.encoder, self.segmentation, split))

    @property
    def visual_dim(self) -> int:
        self.setup()
        return int(self.train.visual.shape[1])

    def setup(self, stage: str | None = None) -> None:
        if self.train is None:
            self.train = build_split(self.dataset_dir, self.train_split, self.cache(self.train_split), max_scenes=self.max_scenes,
                                     with_positives=self.positives == "traces")
            if self.positives == "labels" or self.per_instance is not None:
                rows = few_shot_rows(self.train, self.per_instance, self.seed)
                self.train.supervised = rows
                self.train.positives = (label_positives(self.train, rows) if self.positives == "labels"
                                        else restrict_positives(self.train, rows))
            self.val = build_split(self.dataset_dir, self.val_split, self.cache(self.val_split), with_positives=False,
                                   max_scenes=self.max_scenes)

    def train_dataloader(self):
        return DataLoader(_TrainBatches(self.train, self.batch_size, self.scenes_per_batch, self.seed),
                          batch_size=None, collate_fn=lambda b: b)

    def val_dataloader(self):
        return DataLoader([self.val], batch_size=None, collate_fn=lambda b: b)
