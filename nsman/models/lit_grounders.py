"""Stage ``grounders`` (curriculum stage 1): the visual grounders F^alpha and spatial grounders F^R / F^H.

``python train.py stage=grounders data=mini`` trains them on cached encoder features
(:class:`nsman.data.grounding.GroundingDataModule`). Losses: hinge with in-batch negatives and margin
gamma for F^alpha, binary cross-entropy over all pairs / triples of each scene for F^R / F^H.
Metrics: ``val/acc_<attr>`` (top-1 ``query`` accuracy over the memory's values, as Table 3),
``val/f1_<relation>`` and ``val/f1_hyper_<h>`` (sigma >= 0.5), ``val/acc`` (mean attribute accuracy).

The checkpoint is self-describing: the stored config rebuilds the module (the visual / text
dimensions are written into it once known) and the concept memory (values, words, embeddings,
word cache) is part of the state dict, so a new word can be added at inference.
"""

from __future__ import annotations

import torch
import torchmetrics
from torch import nn

from nsman.domain.spatial import HYPER_RELATIONS, RELATIONS
from nsman.dsl.primitives import ATTRIBUTES
from nsman.models.base import NSManModule
from nsman.models.components.concept_memory import ConceptMemory
from nsman.models.components.grounders import Grounders, hinge_loss, pairs_bce


class LitGrounders(NSManModule):
    def __init__(self, visual_dim: int | None = None, text_dim: int | None = None, text_model: str = "minilm",
                 text_mode: str = "contextual", joint_dim: int = 256, spatial_dim: int = 128, gamma: float = 0.2,
                 lr: float = 1e-3, weight_decay: float = 1e-4, word_augment: float = 0.5, spatial_weight: float = 1.0,
                 memory_negatives: bool = True, hyper_input: str = "delta", hyper_hidden: int = 0,
                 min_concept_positives: int = 0, relation_hidden: int = 0):
        super().__init__()
        self.save_hyperparameters()
        object.__setattr__(self, "_memory", ConceptMemory(text_model, text_mode))
        self.model: Grounders | None = None
        if visual_dim and text_dim:
            self._build(visual_dim, text_dim)

    def feature_source(self, encoder: str | None = None, segmentation: str | None = None) -> tuple[str, str]:
        """(encoder, segmentation) of the feature caches to run on: the given ones, else those it was trained on."""
        trained = (self.run_config or {}).get("datamodule") or {}
        return encoder or trained.get("encoder", "efficientnet_lite0"), segmentation or trained.get("segmentation", "gt")

    # ------------------------------------------------------------------ construction
    @property
    def memory(self) -> ConceptMemory:
        return self._memory

    def _build(self, visual_dim: int, text_dim: int) -> None:
        h = self.hparams
        self.model = Grounders(visual_dim, text_dim, h.joint_dim, h.spatial_dim, h.gamma, memory=self._memory,
                               hyper_input=h.hyper_input, hyper_hidden=h.hyper_hidden,
                               relation_hidden=h.get("relation_hidden", 0))
        self.metrics = nn.ModuleDict()
        for a in ATTRIBUTES:
            self.metrics[f"acc_{a}"] = torchmetrics.MeanMetric()
        for r in RELATIONS:
            self.metrics[f"f1_{r}"] = torchmetrics.classification.BinaryF1Score()
        for hr in HYPER_RELATIONS:
            self.metrics[f"f1_hyper_{hr}"] = torchmetrics.classification.BinaryF1Score()

    def load_init(self, path) -> None:
        """``init_from=<grounders.ckpt>`` (train.py): build the model at the checkpoint's dimensions and load all its
        weights, concept memory and feature standardisation included (setup then leaves them as they are), so
        fine-tuning starts from exactly the checkpoint's grounders."""
        from nsman.checkpoint import CONFIG_KEY, CheckpointError, read_checkpoint

        ckpt = read_checkpoint(path)
        src = (ckpt.get(CONFIG_KEY) or {}).get("module") or {}
        if not src.get("visual_dim") or not src.get("text_dim"):
            raise CheckpointError(f"{path}: not a grounders checkpoint (no module.visual_dim / text_dim in its config)")
        self._build(int(src["visual_dim"]), int(src["text_dim"]))
        try:
            self.load_state_dict(ckpt["state_dict"])
        except RuntimeError as e:
            first = " ".join(x.strip() for x in str(e).strip().splitlines()[:2])[:300]
            raise CheckpointError(f"init_from={path}: its weights do not fit these model settings ({first})") from None
        self.hparams.visual_dim, self.hparams.text_dim = int(src["visual_dim"]), int(src["text_dim"])
        if self.run_config is not None:
            self.run_config["module"]["visual_dim"] = int(src["visual_dim"])
            self.run_config["module"]["text_dim"] = int(src["text_dim"])

    def setup(self, stage: str | None = None) -> None:
        if self.model is not None:
            return
        dm = self.trainer.datamodule
        dm.setup(stage)
        if not self._memory.built:
            self._memory.build()
        visual_dim, text_dim = dm.visual_dim, self._memory.dim
        self._build(visual_dim, text_dim)
        self.hparams.visual_dim, self.hparams.text_dim = visual_dim, text_dim
        if self.run_config is not None:  # the checkpoint's config must rebuild this exact shape
            self.run_config["module"]["visual_dim"] = visual_dim
            self.run_config["module"]["text_dim"] = text_dim
        tr = dm.train
        v = tr.visual[tr.matched]
        self.model.v_mean.copy_(v.mean(0))
        self.model.v_std.copy_(v.std(0).clamp_min(1e-3))

    def configure_optimizers(self):
        return torch.optim.AdamW(self.model.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

    # ------------------------------------------------------------------ training
    def _concept_embeddings(self, attr_or_kind: str, concepts: torch.Tensor, keys_mat, augment: bool) -> torch.Tensor:
        """Embeddings of the batch's concepts: the concept embedding, or (word augmentation) the
        embedding of one of its training words picked at random."""
        keys, mat = keys_mat
        e = mat[concepts]
        if not augment or self.hparams.word_augment <= 0:
            return e
        words = self._training_words(attr_or_kind, keys)
        out = e.clone()
        pick = torch.rand(len(concepts)) < self.hparams.word_augment
        for i in torch.nonzero(pick).flatten().tolist():
            ws = words[int(concepts[i])]
            if len(ws) > 1:
                out[i] = self._memory.embed_words([ws[int(torch.randint(len(ws), (1,)))]])[0]
        return out

    def _memory_hinge(self, attr: str, b, pos_sim: torch.Tensor) -> torch.Tensor:
        """Every other seen concept of the memory as a negative concept for each batch object."""
        m = self.model
        keys, mat = m.concept_matrix(attr)
        seen = self._seen(attr, keys)
        sim_all = m.visual[attr](m.standardise(b["v"]), mat[seen])
        neg = ~b["positive_all"][:, seen]
        return (torch.relu(m.gamma + sim_all - pos_sim[:, None]) * neg).sum() / neg.sum().clamp_min(1)

    def _seen(self, attr: str, keys) -> torch.Tensor:
        cache = self.__dict__.setdefault("_seen_cache", {})
        if attr not in cache:
            cache[attr] = torch.tensor([bool(self._memory.tables[k].words[self._memory.tables[k].index(v)]) for k, v in keys])
        return cache[attr]

    def _training_words(self, name: str, keys: list[tuple[str, str]]) -> list[tuple[str, ...]]:
        cache = self.__dict__.setdefault("_words_cache", {})
        if name not in cache:
            cache[name] = [self._memory.tables[k].words[self._memory.tables[k].index(v)] for k, v in keys]
        return cache[name]

    def training_step(self, batch, _):
        m = self.model
        loss = torch.zeros(())
        for attr, b in batch["visual"].items():
            e = self._concept_embeddings(attr, b["concept"], m.concept_matrix(attr), augment=True)
            sim = m.visual[attr](m.standardise(b["v"]), e)
            la = hinge_loss(sim, b["positive"], m.gamma)
            if self.hparams.memory_negatives:
                la = la + self._memory_hinge(attr, b, sim.diagonal())
            self.log(f"train/hinge_{attr}", la)
            loss = loss + la
        rel_keys = [("relation", r) for r in RELATIONS]
        hyp_keys = [("hyper", h) for h in HYPER_RELATIONS]
        rel_e = self._concept_embeddings("relation", torch.arange(len(RELATIONS)), (rel_keys, m.relation_matrix()), True)
        hyp_e = self._concept_embeddings("hyper", torch.arange(len(HYPER_RELATIONS)), (hyp_keys, m.hyper_matrix()), True)
        ls = torch.zeros(())
        for s in batch["scenes"]:
            if s.rel_valid.any():
                ls = ls + pairs_bce(m.relation(s.rel, rel_e), s.rel_labels, s.rel_valid)
            if s.hyp_valid.any():
                ls = ls + pairs_bce(m.hyper(m.hyper_inputs(s.rel), hyp_e), s.hyp_labels, s.hyp_valid)
        ls = ls / max(1, len(batch["scenes"]))
        self.log("train/bce_spatial", ls)
        loss = loss + self.hparams.spatial_weight * ls
        self.log("train/loss", loss, prog_bar=True)
        return loss

    # ------------------------------------------------------------------ validation
    @torch.no_grad()
    def query_predictions(self, split, attr: str) -> torch.Tensor:
        m = self.model
        _, mat = m.query_matrix(attr)
        return m.visual[attr](m.standardise(split.visual), mat).argmax(1)

    def validation_step(self, split, _):
        m = self.model
        accs = []
        for a in ATTRIBUTES:
            lab = split.labels[a]
            ok = split.matched & (lab >= 0)
            if not ok.any():
                continue
            correct = (self.query_predictions(split, a)[ok] == lab[ok]).float()
            self.metrics[f"acc_{a}"].update(correct)
            accs.append(correct.mean())
            self.log(f"val/acc_{a}", self.metrics[f"acc_{a}"])
        if accs:
            self.log("val/acc", torch.stack(accs).mean(), prog_bar=True)
        rel_e, hyp_e = m.relation_matrix(), m.hyper_matrix()
        for s in split.scenes:
            if s.rel_valid.any():
                p = torch.sigmoid(m.relation(s.rel, rel_e))
                for i, r in enumerate(RELATIONS):
                    self.metrics[f"f1_{r}"].update(p[i][s.rel_valid], s.rel_labels[i][s.rel_valid].long())
            if s.hyp_valid.any():
                p = torch.sigmoid(m.hyper(m.hyper_inputs(s.rel), hyp_e))
                for i, h in enumerate(HYPER_RELATIONS):
                    self.metrics[f"f1_hyper_{h}"].update(p[i][s.hyp_valid], s.hyp_labels[i][s.hyp_valid].long())
        for r in RELATIONS:
            self.log(f"val/f1_{r}", self.metrics[f"f1_{r}"])
        for h in HYPER_RELATIONS:
            self.log(f"val/f1_hyper_{h}", self.metrics[f"f1_hyper_{h}"])

    # ------------------------------------------------------------------ filter calibration
    def on_train_end(self) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        if dm is not None and dm.train is not None:
            self.calibrate_filter(dm.train)

    @torch.no_grad()
    def calibrate_filter(self, split) -> None:
        """Absolute similarity floors for ``filter``: per attribute and (when ``min_concept_positives`` > 0)
        per seen concept with at least that many matching training objects, the threshold that best separates matching
        from non-matching training objects (balanced accuracy)."""
        from nsman.data.grounding import positive_matrix

        m = self.model
        sup = split.matched if split.supervised is None else split.matched & split.supervised
        rows = torch.nonzero(sup).flatten()
        if not len(rows):
            return
        for j, a in enumerate(ATTRIBUTES):
            keys, mat = m.concept_matrix(a)
            seen = self._seen(a, keys)
            sim = m.visual[a](m.standardise(split.visual[rows]), mat)[:, seen]
            pos = positive_matrix(split, a, rows, torch.arange(len(keys)))[:, seen]
            cand = torch.linspace(-1, 1, 401)
            m.filter_floor[j] = _best_threshold(sim[pos], sim[~pos], cand)
            floors = {}
            for c, (k, v) in enumerate(kk for kk, sn in zip(keys, seen.tolist()) if sn):
                if 0 < self.hparams.min_concept_positives <= pos[:, c].sum():
                    floors[f"{k}:{v}"] = float(_best_threshold(sim[pos[:, c], c], sim[~pos[:, c], c], cand))
            m.concept_floor[a] = floors
            # concepts that share a training object (a category and its instances): never rivals
            seen_keys = [f"{k}:{v}" for (k, v), sn in zip(keys, seen.tolist()) if sn]
            has = pos.any(0)
            co = (pos.T.float() @ pos.float()) > 0
            m.concept_compat[a] = {seen_keys[c]: [seen_keys[d] for d in torch.nonzero(co[c]).flatten().tolist() if d != c]
                                   for c in range(len(seen_keys)) if has[c]}


def _best_threshold(pos: torch.Tensor, neg: torch.Tensor, cand: torch.Tensor) -> torch.Tensor:
    """The candidate threshold with the best balanced accuracy (ties: the middle of the best run)."""
    tpr = (pos[None, :] >= cand[:, None]).float().mean(1)
    tnr = (neg[None, :] < cand[:, None]).float().mean(1) if len(neg) else torch.ones_like(cand)
    score = (tpr + tnr) / 2
    best = torch.nonzero(score == score.max()).flatten()
    return cand[best[len(best) // 2]]
