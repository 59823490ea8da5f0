"""NeuralBackend: grounding through the trained concept grounders over cached encoder features.

Same interface as :class:`~nsman.dsl.backends.symbolic.SymbolicBackend`. The scene's objects are
the detections of a :class:`~nsman.data.features.SceneFeatures` (:func:`~nsman.data.features.detection_scene` builds the
scene graph whose object ids are the matched ground-truth ids, so answers compare with ground
truth directly). Primitive semantics follow Table 1 of the paper:

- ``filter``: ``{n in V1 | sum_{m in V1} [F(m, c) - F(n, c) > gamma] = 0}``, i.e. the members within
  gamma of the best match (Table 1 prints ``gamma + F(m,c) - F(n,c) > 0``, which with m = n excludes
  every object; the text, "similarity difference from all other objects is not above gamma", fixes the
  sign). ``filter_rule="rivals"`` (default) replaces it, for a concept with trained rivals
  (``Grounders.competitors``), by "no rival concept explains n better": membership no longer depends on
  the other members (the gamma rule drops a red object that is less red than the reddest one), and a
  filter can return the empty set. ``filter_rule="compete"`` requires both; ``filter_rule="margin"`` uses the
  gamma rule with an absolute floor calibrated on training objects (``Grounders.filter_floor``), and
  ``use_floor=False`` gives the pure Table-1 rule. Concepts without rivals (no trained table) always use
  the gamma rule and the floor.
- ``query``: ``argmax_c sigma(F(n1, c))`` over the memory's values of the attribute.
- ``same``: the objects whose ``query`` value equals that of the given object (itself excluded).
- ``relate`` / ``hyper_relate``: ``sigma(F) >= 0.5``; ``locate``: ``argmax_n F^L(n, c)``.

Batching ("Program Executor"): :meth:`NeuralBackend.bind` receives the whole program, collects
every grounding step's argument and runs one forward pass per grounder (each visual grounder, F^R,
F^H); execution then only masks those scores by the previous steps' outputs. ``batched=False``
runs one forward per step instead (for the benchmark). Arguments are canonical values or any
words, embedded through the concept memory; ``bind(..., embeddings={arg: tensor})`` lets a
parser supply precomputed argument embeddings.

Words the memory does not know (held-out names such as "consumable" or "tin", a user's "cans"):
``unseen="snap"`` (default) grounds such an argument as the concept whose text embedding is nearest
(``ConceptMemory.nearest``: the rule the location words and the competitive filter's rivals already
used), ``unseen="embed"`` with the word's own text embedding projected by the grounder and one
reading (the behaviour before).
:meth:`NeuralBackend.readings` lists a program's readings: each unknown argument replaced by one of
its ``readings`` nearest concepts, most similar first; :meth:`nsman.models.nsman.NSMAN.execute_first`
answers with the first reading that executes without a Failure (a user names something that is
there), as it does with the beam's programs, and moves on to the next reading only when one matches
nothing (an ambiguous reading is explained, not narrowed).
"""

from __future__ import annotations

import itertools
from collections import OrderedDict
from collections.abc import Mapping

import numpy as np
import torch

from nsman.checkpoint import load_module
from nsman.data.features import SceneFeatures
from nsman.dsl.backends.base import UnknownConcept
from nsman.dsl.primitives import ATTRIBUTE_KINDS, ATTRIBUTES, PRIMITIVES
from nsman.dsl.program import Program, Step
from nsman.models.components.grounders import Grounders, location_scores
from nsman.perception.relation_features import relation_features
from nsman.scene.graph import SceneGraph

SPATIAL_KINDS = frozenset({"location", "relation", "hyper"})  # kinds whose phrases read by their own words first
GROUNDED = ("visual", "spatial")  # primitive groups whose argument the grounders ground (readings replace it)
READ = GROUNDED + ("action",)  # ... and those whose unknown argument is read as a concept (pick_and_place's side)


class NeuralBackend:
    name = "neural"

    FILTER_RULES = ("compete", "rivals", "margin")
    UNSEEN = ("snap", "embed")
    MAX_READINGS = 9  # readings of one program (the product over its unknown arguments), at most

    def __init__(self, grounders: Grounders, features: Mapping[str, SceneFeatures] | None = None,
                 batched: bool = True, use_floor: bool = True, filter_rule: str = "rivals",
                 relax_unique: bool = True, relax_empty: float = 0.5, relax_lead: float = 0.02,
                 unseen: str = "snap", readings: int = 3):
        if filter_rule not in self.FILTER_RULES:
            raise ValueError(f"filter_rule must be one of {', '.join(self.FILTER_RULES)}, got {filter_rule!r}")
        if unseen not in self.UNSEEN:
            raise ValueError(f"unseen must be one of {', '.join(self.UNSEEN)}, got {unseen!r}")
        if int(readings) < 1:
            raise ValueError(f"readings must be >= 1, got {readings!r}")
        self.unseen, self.n_readings = unseen, int(readings)
        self._nearest: dict[tuple[tuple[str, ...], str, int], list[str] | None] = {}
        self.g = grounders.eval()
        self.features = features or {}
        self.batched, self.use_floor, self.filter_rule = batched, use_floor, filter_rule
        # ``unique`` on an empty / ambiguous set: see NeuralGrounding.relax_unique
        self.relax_unique, self.relax_empty, self.relax_lead = relax_unique, float(relax_empty), float(relax_lead)
        self._towers: dict[tuple[str, int], torch.Tensor] = {}
        self._rival_towers: dict[tuple, torch.Tensor | None] = {}
        self._scenes: OrderedDict[int, SceneScores] = OrderedDict()  # id(features) -> what its groundings computed

    @classmethod
    def from_checkpoint(cls, path, features: Mapping[str, SceneFeatures] | None = None, **kw) -> NeuralBackend:

        from nsman.models.lit_grounders import LitGrounders

        return cls(load_module(path, expect=LitGrounders, make="train it: python train.py stage=grounders").model,
                   features, **kw)

    @property
    def memory(self):
        return self.g.memory

    def query_tower(self, attr: str) -> tuple[list[str], torch.Tensor]:
        """Projected embeddings of every ``query`` value of ``attr`` (recomputed when the memory changes)."""
        key = (attr, self.memory.version)
        keys, mat = self.g.query_matrix(attr)
        if key not in self._towers:
            with torch.inference_mode():
                self._towers[key] = self.g.visual[attr].embed_concepts(mat)
        return [v for _, v in keys], self._towers[key]

    def rival_tower(self, attr: str, own: tuple[str, str]) -> torch.Tensor | None:
        """Projected embeddings ``(R, D)`` of the concepts that rival ``own`` in ``filter_<attr>``
        (``Grounders.competitors``), or None when it has none; computed once per concept, not once per
        program (recomputed when the memory changes, as :meth:`query_tower`)."""
        key = (attr, own, self.memory.version)
        if key not in self._rival_towers:
            rows = self.g.competitors(attr, own)
            tower = None
            if rows:
                _, mat = self.g.concept_matrix(attr)
                with torch.inference_mode():
                    tower = self.g.visual[attr].embed_concepts(mat[rows])
            self._rival_towers[key] = tower
        return self._rival_towers[key]

    # scenes whose scores are kept, least recently bound dropped first: ~110 KB each on mini (scores ~73 KB +
    # the features they hold ~36 KB), so ~110 MB at most for a long app / robot session; every mini scene fits
    SCENE_CACHE = 1024

    def scene_scores(self, feats: SceneFeatures) -> SceneScores:
        """What the groundings of one scene's detections computed (object embeddings, similarities, relation
        logits ...), shared by every program bound to it: the grounders are frozen for the backend's life, as
        for :meth:`query_tower`, and a change of the concept memory starts afresh. Kept for the last
        ``SCENE_CACHE`` scenes bound (each entry holds its features, so an id is never reused meanwhile)."""
        key, version = id(feats), self.memory.version
        hit = self._scenes.get(key)
        if hit is not None and hit.feats is feats and hit.version == version:
            self._scenes.move_to_end(key)
            return hit
        hit = self._scenes[key] = SceneScores(feats, version)
        self._scenes.move_to_end(key)
        while len(self._scenes) > self.SCENE_CACHE:
            self._scenes.popitem(last=False)
        return hit

    # ------------------------------------------------------------------ words the memory does not know
    def knows(self, kinds: tuple[str, ...], word: str) -> bool:
        """Whether the memory resolves ``word`` itself (a canonical value, a training word, a colour name)."""
        return self.memory.resolve(kinds, word) is not None

    def nearest_values(self, kinds: tuple[str, ...], word: str) -> list[str] | None:
        """The ``readings`` concept values of ``kinds`` whose text embedding is most similar to ``word``
        (most similar first), or None when the memory has no concept of those kinds."""
        key = (kinds, word, self.memory.version)  # a concept taught later (ConceptMemory.add) changes them
        if key not in self._nearest:
            near = [v for _, v in self.memory.most_similar(kinds, word, self.n_readings)]
            if set(kinds) <= SPATIAL_KINDS and " " in word:
                # text embeddings put spatial antonyms side by side ("on the far right" is nearest to left):
                # a spatial phrase reads first as the concepts its own words name, the last word first
                # ("furthest to the left" -> left, then further), then by embedding
                named = [hit[1] for w in reversed(word.split()) if (hit := self.memory.resolve(kinds, w))]
                near = list(dict.fromkeys(named + near))[: self.n_readings]
            self._nearest[key] = near or None
        return self._nearest[key]

    def readings(self, program: Program, knows=None) -> list[Program]:
        """``program`` itself when every grounded argument (and pick_and_place's side) is known, else its
        readings: each unknown argument replaced by one of its nearest concept values, ordered by the sum of
        the ranks (the all-nearest reading first), at most ``MAX_READINGS``; with ``unseen="embed"`` the
        program itself (the word's own embedding grounds it). ``knows(kinds, word)`` says which words are known (default
        :meth:`knows`; NSMAN passes the SymbolicBackend's for GT perception, which also knows the
        vocabulary's held-out words)."""
        if self.unseen == "embed":
            return [program]
        knows = knows or self.knows
        slots = []
        for i, s in enumerate(program.steps):
            prim = PRIMITIVES[s.name]
            if prim.group not in READ or s.arg is None or knows(prim.arg_kinds, s.arg):
                continue
            # locate's kinds are (location, relation): a relation word is a known argument ("locate[left
            # of]"), an unknown one reads as a location concept
            near = self.nearest_values(prim.arg_kinds[:1] if s.name == "locate" else prim.arg_kinds, s.arg)
            if near:
                slots.append((i, near))
        if not slots:
            return [program]
        combos = sorted(itertools.product(*[range(len(n)) for _, n in slots]), key=sum)[: self.MAX_READINGS]
        out = []
        for combo in combos:
            steps = list(program.steps)
            for (i, near), r in zip(slots, combo):
                steps[i] = Step(steps[i].name, near[r])
            out.append(Program(tuple(steps)))
        return out

    def bind(self, scene: SceneGraph, program: Program | None = None, *, features: SceneFeatures | None = None,
             embeddings: Mapping[str, torch.Tensor] | None = None) -> NeuralGrounding:
        feats = features if features is not None else self.features.get(scene.scene_id)
        if feats is None:
            raise KeyError(f"NeuralBackend: no features for scene {scene.scene_id!r}")
        if len(feats) != len(scene):
            raise ValueError(f"scene {scene.scene_id!r}: {len(scene)} objects but {len(feats)} feature rows")
        return NeuralGrounding(self, feats, program if self.batched else None, embeddings or {})


def _rel_key(word: str, location: bool) -> str:
    """The key of a word's relation logits: ``L:`` a location argument (``locate``), ``R:`` a relation."""
    return ("L:" if location else "R:") + word


class SceneScores:
    """What the groundings of one scene computed, kept by :meth:`NeuralBackend.scene_scores` for the next
    program on that scene: the objects' standardised features and embeddings per attribute, the relation
    features, and per argument word the filter similarities, relation / hyper-relation logits, the query
    predictions and the rival similarities. Arrays are shared: a reader must not write into them."""

    def __init__(self, feats: SceneFeatures, version: int):
        self.feats, self.version = feats, version
        self.visual: torch.Tensor | None = None
        self.objects: dict[str, torch.Tensor] = {}
        self.relfeats: torch.Tensor | None = None
        self.sims: dict[str, dict[str, np.ndarray]] = {a: {} for a in ATTRIBUTES}
        self.query_pred: dict[str, np.ndarray] = {}
        self.rel_logits: dict[str, np.ndarray] = {}
        self.hyp_logits: dict[str, np.ndarray] = {}
        self.rivals: dict[tuple[str, tuple[str, str]], np.ndarray | None] = {}


class NeuralGrounding:
    LOGIT_SCALE = 10.0  # relation logits per filter-similarity unit, for relax_unique's margins

    def __init__(self, backend: NeuralBackend, feats: SceneFeatures, program: Program | None,
                 embeddings: Mapping[str, torch.Tensor]):
        self.b, self.g, self.mem = backend, backend.g, backend.memory
        self.n = len(feats)
        self.feats = feats
        self.embeddings = embeddings
        # the scene's shared scores (see NeuralBackend.scene_scores); a word's scores are only shared when no
        # embedding of this query's own stands for it
        self._scene = backend.scene_scores(feats)
        words = self._scene if not embeddings else SceneScores(feats, self._scene.version)
        # precomputed scores: attr -> {arg: (N,) sims}; query predictions per attr; relation / hyper arg -> logits
        self.sims: dict[str, dict[str, np.ndarray]] = words.sims
        self.query_pred: dict[str, np.ndarray] = self._scene.query_pred
        self.rel_logits: dict[str, np.ndarray] = words.rel_logits
        self.hyp_logits: dict[str, np.ndarray] = words.hyp_logits
        self._rivals = self._scene.rivals  # (attr, concept) -> best rival sims
        # (input set, output set, per-object margin: >= 0 kept) of every filter / relate / hyper_relate step
        self._trail: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        if program is not None:
            self._batch(program)

    # ------------------------------------------------------------------ embeddings
    def _embed(self, kinds: tuple[str, ...], word: str) -> torch.Tensor:
        if word is None:
            raise UnknownConcept(str(word), kinds)
        e = self.embeddings.get(word)
        if e is not None:
            return e
        near = self.b.nearest_values(kinds, word) if self.b.unseen == "snap" and not self.b.knows(kinds, word) else None
        if near:
            return self.mem.embed_word(kinds, near[0])
        return self.mem.embed_word(kinds, word)

    def _relation_embedding(self, word: str, location: bool = False) -> torch.Tensor:
        if location and self.mem.value_of(("relation",), word) is None:
            # a location word ("leftmost", or an unseen one): the relation its nearest location concept names
            rel = self.mem.nearest(("location",), word, self.embeddings.get(word))[1]
            return self.mem.embed_word(("relation",), rel)
        return self._embed(("relation",), word)

    def _visual(self) -> torch.Tensor:
        sc = self._scene
        if sc.visual is None:
            sc.visual = self.g.standardise(self.feats.visual.float())
        return sc.visual

    def _objects(self, attr: str) -> torch.Tensor:
        """``(N, D)``: the scene's objects embedded by the attribute's visual grounder, once per scene
        (every filter, query and rival score of every program on it reuses it)."""
        o = self._scene.objects.get(attr)
        if o is None:
            o = self._scene.objects[attr] = self.g.visual[attr].embed_objects(self._visual())
        return o

    def _relfeats(self) -> torch.Tensor:
        sc = self._scene
        if sc.relfeats is None:
            sc.relfeats = relation_features(self.feats.boxes)
        return sc.relfeats

    # ------------------------------------------------------------------ forward passes
    @torch.inference_mode()
    def _batch(self, program: Program) -> None:
        """One forward pass per grounder for every grounding step of the program."""
        filt: dict[str, list[str]] = {a: [] for a in ATTRIBUTES}
        need_query: set[str] = set()
        rels: list[tuple[str, bool]] = []
        hyps: list[str] = []
        for s in program.steps:
            name = s.name
            if name.startswith("filter_"):
                filt[name[7:]].append(s.arg)
            elif name.startswith(("query_", "same_")):
                need_query.add(name.split("_", 1)[1])
            elif name == "relate":
                rels.append((s.arg, False))
            elif name == "locate":
                rels.append((s.arg, True))
            elif name == "hyper_relate":
                hyps.append(s.arg)
        for a in ATTRIBUTES:
            args = [w for w in dict.fromkeys(filt[a]) if w not in self.sims[a]]
            query = a in need_query and a not in self.query_pred
            if not args and not query:
                continue
            vis = self.g.visual[a]
            obj = self._objects(a)
            if args:
                e = torch.stack([self._embed(ATTRIBUTE_KINDS[a], w) for w in args])
                sims = (obj @ vis.embed_concepts(e).T).numpy()
                self.sims[a].update({w: sims[:, i] for i, w in enumerate(args)})
            if query:
                values, tower = self.b.query_tower(a)
                self.query_pred[a] = (obj @ tower.T).argmax(1).numpy()
        keys = [k for k in dict.fromkeys(rels) if _rel_key(*k) not in self.rel_logits]
        if keys:
            e = torch.stack([self._relation_embedding(w, loc) for w, loc in keys])
            logits = self.g.relation(self._relfeats(), e).numpy()
            for i, (w, loc) in enumerate(keys):
                self.rel_logits[_rel_key(w, loc)] = logits[i]
        hk = [w for w in dict.fromkeys(hyps) if w not in self.hyp_logits]
        if hk:
            e = torch.stack([self._embed(("hyper",), w) for w in hk])
            logits = self.g.hyper(self.g.hyper_inputs(self._relfeats()), e).numpy()
            self.hyp_logits.update({w: logits[i] for i, w in enumerate(hk)})

    @torch.inference_mode()
    def _filter_sims(self, attr: str, concept: str) -> np.ndarray:
        hit = self.sims[attr].get(concept)
        if hit is not None:
            return hit
        e = self._embed(ATTRIBUTE_KINDS[attr], concept)[None]
        out = self.sims[attr][concept] = (self._objects(attr) @ self.g.visual[attr].embed_concepts(e).T)[:, 0].numpy()
        return out

    @torch.inference_mode()
    def _query_pred(self, attr: str) -> np.ndarray:
        hit = self.query_pred.get(attr)
        if hit is not None:
            return hit
        _, tower = self.b.query_tower(attr)
        out = self.query_pred[attr] = (self._objects(attr) @ tower.T).argmax(1).numpy()
        return out

    @torch.inference_mode()
    def _rel(self, word: str, location: bool) -> np.ndarray:
        hit = self.rel_logits.get(_rel_key(word, location))
        if hit is not None:
            return hit
        e = self._relation_embedding(word, location)[None]
        out = self.rel_logits[_rel_key(word, location)] = self.g.relation(self._relfeats(), e)[0].numpy()
        return out

    @torch.inference_mode()
    def _hyp(self, word: str) -> np.ndarray:
        hit = self.hyp_logits.get(word)
        if hit is not None:
            return hit
        e = self._embed(("hyper",), word)[None]
        out = self.hyp_logits[word] = self.g.hyper(self.g.hyper_inputs(self._relfeats()), e)[0].numpy()
        return out

    @torch.inference_mode()
    def _rival_sims(self, attr: str, concept: str) -> np.ndarray | None:
        """(N,) the best similarity of each object to a concept competing with ``concept`` (see
        ``Grounders.competitors``); None when the concept has no trained rivals table."""
        if not self.g.concept_compat.get(attr):  # no rivals table (older checkpoint, untrained grounders)
            return None
        own = self.mem.nearest(ATTRIBUTE_KINDS[attr], concept, self.embeddings.get(concept))
        key = (attr, own)
        if key not in self._rivals:
            tower = self.b.rival_tower(attr, own)
            self._rivals[key] = None if tower is None else (self._objects(attr) @ tower.T).max(1).values.numpy()
        return self._rivals[key]

    # ------------------------------------------------------------------ the Grounding interface
    def filter(self, attr: str, mask: np.ndarray, concept: str) -> np.ndarray:
        if not mask.any():
            return mask.copy()
        s = self._filter_sims(attr, concept)
        margin = s - (s[mask].max() - self.g.gamma)  # Table 1: within gamma of the best member
        rivals = self._rival_sims(attr, concept) if self.b.filter_rule in ("compete", "rivals") else None
        if rivals is not None:
            # instead of the floor: c must explain n at least as well as every rival concept
            margin = s - rivals if self.b.filter_rule == "rivals" else np.minimum(margin, s - rivals)
        elif self.b.use_floor:
            margin = np.minimum(margin, s - self.g.floor(attr, None if concept in self.embeddings else concept))
        return self._record(mask, margin)

    def _record(self, mask: np.ndarray, margin: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """The output set (``mask`` members with margin >= 0), remembered with its margins (in filter
        similarity units: relation logits are divided by ``scale``) for :meth:`relax_unique`."""
        out = mask & (margin >= 0)
        self._trail.append((mask.copy(), out.copy(), np.asarray(margin, dtype=float) / scale))
        return out

    def relax_unique(self, mask: np.ndarray) -> int | None:
        """The one object ``unique`` may take from an empty or ambiguous set, or None (the executor then
        fails as usual). The set must be the output of a recorded grounding step: if it is empty, the
        member of that step's input with the best margin is taken when it missed by at most
        ``relax_empty``; if it holds several objects, the best is taken when it leads the runner-up by
        at least ``relax_lead``. So a near-miss of a threshold is not a failure, while a request that
        truly matches nothing (no red soda) or two equally good objects still fails with its message."""
        if not self.b.relax_unique:
            return None
        hit = next((t for t in reversed(self._trail) if np.array_equal(t[1], mask)), None)
        if hit is None:
            return None
        inp, _, margin = hit
        if not mask.any():
            if not inp.any():
                return None
            cand = np.flatnonzero(inp)
            best = cand[int(np.argmax(margin[cand]))]
            return int(best) if margin[best] >= -self.b.relax_empty else None
        cand = np.flatnonzero(mask)
        order = cand[np.argsort(-margin[cand])]
        return int(order[0]) if margin[order[0]] - margin[order[1]] >= self.b.relax_lead else None

    def query(self, attr: str, obj: int) -> str:
        values, _ = self.b.query_tower(attr)
        return values[int(self._query_pred(attr)[obj])]

    def same(self, attr: str, obj: int) -> np.ndarray:
        pred = self._query_pred(attr)
        out = pred == pred[obj]
        out[obj] = False
        return out

    def resolve_relation(self, word: str) -> str:
        return self.mem.nearest(("relation",), word, self.embeddings.get(word))[1]

    def relate(self, relation: str, obj: int) -> np.ndarray:
        others = np.ones(self.n, dtype=bool)
        others[obj] = False
        return self._record(others, self._rel(relation, False)[:, obj], self.LOGIT_SCALE)

    def locate_scores(self, relation: str, mask: np.ndarray) -> np.ndarray:
        logits = torch.from_numpy(self._rel(relation, True))
        return location_scores(logits, torch.from_numpy(mask)).numpy()

    def hyper_relate(self, hyper: str, obj_m: int, obj_k: int) -> np.ndarray:
        others = np.ones(self.n, dtype=bool)
        others[[obj_m, obj_k]] = False
        return self._record(others, self._hyp(hyper)[:, obj_m, obj_k], self.LOGIT_SCALE)


__all__ = ["NeuralBackend", "NeuralGrounding", "SceneScores"]
