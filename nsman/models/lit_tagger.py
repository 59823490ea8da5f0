"""Stage ``tagger``: fine-tune the concept tagger on a small split of tagged questions.

``python train.py stage=tagger datamodule.n_samples=500 [model.arch=gru] [model.text_model=minilm]``.
Metric: entity-level F1 per evaluation split, logged ``val/f1`` and ``gen_test/f1``.

Speed (CPU, one thread): ``precision="bf16"`` runs the transformer under bf16 autocast (training and
:meth:`LitTagger.predict_tags`; AMX CPUs), the optimiser is the fused AdamW, ``lr_schedule="linear"``
warms up over the first 10% of steps and decays linearly to 0 (few epochs at a higher rate), and
:meth:`LitTagger.predict_tags` sorts questions by length so a batch is padded to its own length only.
``augment`` swaps, with that probability per concept phrase, a training phrase for another phrase of
the same tag seen in the training sample (word-level augmentation); ``augment_unseen`` replaces, with
that probability, a category / colour / material / location phrase by one random English word (GloVe's
frequent words, not a training concept word) with the phrase's tag, so the tagger learns to type a
word it never saw from its context ("the ___ object" is a colour or a material); ``augment_unseen_o``
replaces, with that probability, a word outside the phrases by a random word tagged ``O``, so that a
word being unknown is no evidence of a concept by itself ("how many objects sit in front of ...");
``augment_compound`` extends, with that probability, a category phrase into a compound name with random
words before or after it, all tagged as the phrase ("tall cup", "juice package": instance names are
noun compounds whose modifier is no colour or material).

Unseen words (``type_prior``, docs/parser.md "Unseen words"): a word outside every training question
(``seen_words``, written into the checkpoint's config at setup) gets the meaning prior of
:class:`nsman.models.components.concept_types.ConceptTypePrior` over the training concept words of each
type (``type_words``: the vocabulary's non-held-out words, also stored), weighted by ``type_weight``,
in the Viterbi decoding, plus ``type_colour_lexicon`` z units of colour for a word the colour-name
lexicon knows (a decoding setting: a checkpoint trained before it gets it too); ``forbid_repeat``
forbids two adjacent phrases of one type. Five more decoding settings (``DECODING_DEFAULTS``: a checkpoint
without them runs with them; :mod:`nsman.models.components.tagger`): ``compound_gate`` joins unseen words into
the category phrase they touch unless the prior backs the type the tagger gave them (``join_compounds``: "tall
cup", "juice package"), ``lexicon_types`` keeps a one-word training concept word to its vocabulary types and
"one(s)" and the workspace words ("table", "camera") to ``O`` (``lexicon_mask``), ``hyper_than`` lets a
hyper-relation stand only before a free "than" (``hyper_mask``), ``trim_articles`` ends no phrase in an article
(``trim_articles``), ``relation_anchor`` makes a relation with nothing after it in its clause a location
(``anchor_relations``: "the cup on the far left.").
"""

from __future__ import annotations

import contextlib
import functools
import random
from collections import defaultdict

import torch
from torch import nn

from nsman.models.base import NSManModule
from nsman.models.components.tagger import (
    COMPOUND_GATE,
    TAGGERS,
    anchor_relations,
    decode,
    hyper_mask,
    join_compounds,
    lexicon_mask,
    relation_heads,
    trim_articles,
    word_types,
)
from nsman.models.components.tags import CONCEPT_TAGS, TAGS, EntityF1, spans_of, tag_ids

DEFAULT_LR = {"transformer": 1.5e-4, "gru": 3e-3}
# Decoding settings added after taggers were trained, with the value a checkpoint without them runs with (train.py's
# reuse check counts such a checkpoint as trained with them): compound_gate (join_compounds), type_colour_lexicon,
# lexicon_types (lexicon_mask), hyper_than (hyper_mask), trim_articles (trim_articles), relation_anchor
# (anchor_relations).
DECODING_DEFAULTS = {"compound_gate": COMPOUND_GATE, "type_colour_lexicon": 3.0, "lexicon_types": True,
                     "hyper_than": True, "trim_articles": True, "relation_anchor": True}
UNSEEN_AUGMENT = ("CAT", "COL", "MAT", "LOC")  # open-class phrase types augment_unseen replaces (not relations)


class LitTagger(NSManModule):
    DECODING_DEFAULTS = DECODING_DEFAULTS

    def __init__(
        self,
        arch: str = "transformer",
        text_model: str = "minilm",
        hidden: int = 128,
        lr: float | None = None,
        weight_decay: float = 0.01,
        eval_splits: tuple[str, ...] | list[str] = ("val", "gen_test"),
        num_threads: int | None = 1,
        freeze_embeddings: bool = False,
        precision: str = "32",
        lr_schedule: str | None = None,
        warmup: float = 0.1,
        augment: float = 0.0,
        seed: int = 0,
        forbid_repeat: bool = True,
        type_prior: bool = True,
        type_weight: float = 3.0,
        type_spaces: tuple[str, ...] | list[str] = ("minilm", "glove"),
        type_colour_lexicon: float = DECODING_DEFAULTS["type_colour_lexicon"],
        type_words: dict[str, list[str]] | None = None,
        seen_words: list[str] | None = None,
        augment_unseen: float = 0.0,
        augment_unseen_o: float = 0.0,
        augment_unseen_part: float = 0.0,
        augment_compound: float = 0.0,
        compound_gate: float = DECODING_DEFAULTS["compound_gate"],
        lexicon_types: bool = DECODING_DEFAULTS["lexicon_types"],
        hyper_than: bool = DECODING_DEFAULTS["hyper_than"],
        trim_articles: bool = DECODING_DEFAULTS["trim_articles"],
        relation_anchor: bool = DECODING_DEFAULTS["relation_anchor"],
    ):
        super().__init__()
        self.save_hyperparameters()
        if num_threads:
            torch.set_num_threads(num_threads)
        if arch not in TAGGERS:
            raise ValueError(f"model.arch={arch!r}: choose one of {', '.join(TAGGERS)}")
        kwargs = ({"text_model": text_model, "freeze_embeddings": freeze_embeddings} if arch == "transformer"
                  else {"hidden": hidden})
        self.net = TAGGERS[arch](**kwargs)
        self.tags = list(TAGS)  # stored in hparams too (labels of the head)
        self.eval_splits = tuple(eval_splits)
        self.f1 = nn.ModuleDict({s: EntityF1() for s in self.eval_splits})
        if precision not in ("32", "bf16"):
            raise ValueError(f"model.precision={precision!r}: choose 32 or bf16")
        if lr_schedule not in (None, "linear"):
            raise ValueError(f"model.lr_schedule={lr_schedule!r}: choose null or linear")
        self._phrases: dict[str, list[tuple[str, ...]]] | None = None  # training phrases per tag (augment)
        self._rng = random.Random(seed)
        self._prior = None  # ConceptTypePrior, built on first use
        self.tag_cache = None  # TagCache (use_tag_cache): predictions kept on disk beside the checkpoint
        self._seen = frozenset(seen_words or ())
        self._random_words: list[str] | None = None  # augment_unseen's pool
        self._compound_words: list[str] | None = None  # augment_compound's pool
        self._word_types: dict[str, set[str]] | None = None  # lexicon_types: the one-word concept words' types
        self._comparatives: set[str] = set()  # hyper_than: "smaller" of the relation "smaller than"
        self._heads: frozenset[str] | None = None  # relation_anchor: the training relation phrases' spatial words

    def setup(self, stage: str | None = None) -> None:
        """Record what the decoding's unseen-word prior needs: the training split's words and the training
        concept words per type (into hparams and the checkpoint's config, so ``load_module`` rebuilds it)."""
        if not self.hparams.get("type_prior") or self.hparams.get("seen_words") is not None:
            return
        from nsman.models.components.concept_types import training_type_words
        from nsman.scene.dataset import load_questions

        dm = self.trainer.datamodule
        seen = sorted({w for r in load_questions(dm.dataset_dir, dm.train_split) for w in r["words"]})
        words = self.hparams.get("type_words") or training_type_words()
        self.hparams.seen_words, self.hparams.type_words = seen, words
        self._seen = frozenset(seen)
        self._word_types = self._heads = None  # built from the type words on first use
        if self.run_config is not None:
            self.run_config = {**self.run_config,
                               "module": {**self.run_config["module"], "seen_words": seen, "type_words": words}}

    def _decoding(self, key: str):
        """A decoding setting: the checkpoint's value, else the one a checkpoint from before it runs with."""
        return self.hparams.get(key, DECODING_DEFAULTS[key])

    def _prior_z(self, words: list[list[str]]) -> tuple[torch.Tensor, torch.Tensor] | None:
        """``([B, W, 6] z-scores, [B, W] bool)``: the prior's z-scores for each word outside the training questions
        (with a letter in it; 0 elsewhere) and which words those are; None when the prior is off or the checkpoint
        predates it."""
        h = self.hparams
        if not h.get("type_prior") or not h.get("type_words") or not self._seen:
            return None
        if self._prior is None:
            from nsman.models.components.concept_types import ConceptTypePrior

            self._prior = ConceptTypePrior(dict(h.type_words), tuple(h.get("type_spaces") or ("minilm", "glove")),
                                           colour_lexicon=float(self._decoding("type_colour_lexicon")))
        n = max(len(w) for w in words)
        out = torch.zeros(len(words), n, len(CONCEPT_TAGS))
        unseen = torch.zeros(len(words), n, dtype=torch.bool)
        cells = [(b, i, w) for b, ws in enumerate(words) for i, w in enumerate(ws)
                 if w not in self._seen and any(c.isalpha() for c in w)]
        if cells:
            z = self._prior.z([w for _, _, w in cells])
            for (b, i, _), row in zip(cells, z):
                out[b, i] = row
                unseen[b, i] = True
        return out, unseen

    def type_bonus(self, words: list[list[str]], prior: tuple[torch.Tensor, torch.Tensor] | None = None
                   ) -> torch.Tensor | None:
        """``[B, W, 6]``: ``type_weight`` x the prior's z-scores for each word outside the training questions
        (with a letter in it), 0 elsewhere; None when the prior is off or the checkpoint predates it."""
        weight = float(self.hparams.get("type_weight") or 0.0)
        prior = prior if prior is not None else (self._prior_z(words) if weight else None)
        if prior is None or not weight:
            return None
        z = prior[0]
        return torch.where(torch.isinf(z), z, weight * z)

    def _autocast(self):
        """bf16 autocast around the transformer when ``precision="bf16"`` (a no-op for the GRU)."""
        if self.hparams.get("precision", "32") != "bf16" or self.hparams.arch != "transformer":
            return contextlib.nullcontext()
        dev = next(self.net.parameters()).device.type
        return torch.autocast(dev, dtype=torch.bfloat16)

    def forward(self, words: list[list[str]]) -> tuple[torch.Tensor, torch.Tensor]:
        return self.net(words)

    def use_tag_cache(self, checkpoint) -> None:
        """Keep this module's predictions on disk beside ``checkpoint``, the file it was loaded from
        (:class:`nsman.models.tag_cache.TagCache`): :meth:`predict_tags` then tags only the word lists
        it has not tagged before with this checkpoint and this tagging code."""
        from nsman.models.tag_cache import TagCache

        self.tag_cache = TagCache(checkpoint)

    def predict_tags(self, words: list[list[str]], batch_size: int = 256) -> list[list[str]]:
        """Tags per word list, in input order (through the tag cache when :meth:`use_tag_cache` set one)."""
        cache = self.tag_cache
        if cache is None:
            return self._predict_tags(words, batch_size)
        out = [cache.get(w) for w in words]
        todo = [i for i, t in enumerate(out) if t is None]
        if todo:
            new = self._predict_tags([words[i] for i in todo], batch_size)
            cache.add((words[i], t) for i, t in zip(todo, new))
            cache.save()
            for i, t in zip(todo, new):
                out[i] = t
        return out

    @torch.no_grad()
    def _predict_tags(self, words: list[list[str]], batch_size: int = 256) -> list[list[str]]:
        """Tags per word list, in input order; batches are formed over length-sorted lists (less padding)."""
        order = sorted(range(len(words)), key=lambda i: (sum(len(w) for w in words[i]) + len(words[i]), i))
        out: list[list[str]] = [[] for _ in words]
        for k in range(0, len(order), batch_size):
            idx = [i for i in order[k:k + batch_size] if words[i]]
            if not idx:
                continue
            chunk = [list(words[i]) for i in idx]
            with self._autocast():
                logits, valid = self.net(chunk)
            prior = self._prior_z(chunk)
            allowed = self._allowed(chunk, logits.shape[1])
            tags = decode(logits.float(), valid, [len(w) for w in chunk], self.type_bonus(chunk, prior),
                          forbid_repeat=bool(self.hparams.get("forbid_repeat", True)), allowed=allowed)
            gate = float(self._decoding("compound_gate"))
            if prior is not None and gate:
                bonus = float(self._decoding("type_colour_lexicon"))
                tags = [join_compounds(w, t, prior[0][j], prior[1][j].tolist(), gate, bonus)
                        for j, (w, t) in enumerate(zip(chunk, tags))]
            if self._decoding("trim_articles"):
                tags = [trim_articles(w, t) for w, t in zip(chunk, tags)]
            if self._decoding("relation_anchor"):
                tags = [anchor_relations(w, t, self._relation_heads(), self._seen) for w, t in zip(chunk, tags)]
            for i, t in zip(idx, tags):
                out[i] = t
        return out

    def _relation_heads(self) -> frozenset[str]:
        """``relation_anchor``'s spatial words (:func:`relation_heads` of the type words), built once."""
        if self._heads is None:
            tw = self.hparams.get("type_words")
            self._heads = relation_heads(dict(tw)) if tw else frozenset()
        return self._heads

    def _allowed(self, words: list[list[str]], n: int) -> torch.Tensor | None:
        """The tags each word may take (``[B, n, K]`` bool) under ``lexicon_types`` and ``hyper_than``; None: all."""
        h = self.hparams
        if not h.get("type_words"):
            return None
        if self._word_types is None:
            self._word_types = word_types(dict(h.type_words))
            self._comparatives = {p.split()[0] for p in h.type_words.get("REL", ()) if p.endswith(" than")}
        masks = [lexicon_mask(words, self._word_types, n) if self._decoding("lexicon_types") else None,
                 hyper_mask(words, self._comparatives, n) if self._decoding("hyper_than") else None]
        masks = [m for m in masks if m is not None]
        return functools.reduce(torch.logical_and, masks) if masks else None

    # ------------------------------------------------------------------ training
    def _training_phrases(self) -> dict[str, list[tuple[str, ...]]]:
        """Concept phrases of the training sample per tag (what ``augment`` swaps in)."""
        if self._phrases is None:
            seen: dict[str, set[tuple[str, ...]]] = defaultdict(set)
            dm = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
            for r in getattr(dm, "train_records", None) or []:
                for s, e, t in spans_of(r["tags"]):
                    seen[t].add(tuple(r["words"][s:e]))
            self._phrases = {t: sorted(v) for t, v in seen.items()}
        return self._phrases

    def _unseen_pool(self) -> list[str]:
        """``augment_unseen``'s replacement words: frequent alphabetic GloVe words (ranks 1,000-20,000) that
        are no training concept word."""
        if self._random_words is None:
            from nsman.models.components.concept_types import training_type_words
            from nsman.models.components.text_models import load_glove

            concept = {w for ws in training_type_words().values() for p in ws for w in p.split()}
            self._random_words = [w for w in list(load_glove().index)[1000:20000] if w.isalpha() and w not in concept]
        return self._random_words

    def _compound_pool(self) -> list[str]:
        """``augment_compound``'s words: ``augment_unseen``'s pool without the words the colour-name lexicon
        knows (a colour word before a category is a colour, not part of its name)."""
        if self._compound_words is None:
            from nsman.domain.colour_names import colour_rgb

            self._compound_words = [w for w in self._unseen_pool() if colour_rgb(w) is None]
        return self._compound_words

    def _compound(self, phrase: list[str]) -> list[str]:
        """``phrase`` with one or two random words before it (a modifier: "tall cup", "sherlock holmes book")
        or one after it (a head: "juice package", "soda product")."""
        pool = self._compound_pool()
        if self._rng.random() < 0.5:
            return phrase + [self._rng.choice(pool)]
        n = 2 if self._rng.random() < 0.25 else 1
        return [self._rng.choice(pool) for _ in range(n)] + phrase

    def _augment(self, record: dict) -> tuple[list[str], list[str]]:
        """``record``'s words and tags with some concept phrases replaced by training phrases of the same tag
        (``augment``) or by a random word (``augment_unseen``)."""
        words, tags = list(record["words"]), list(record["tags"])
        p, q = self.hparams.get("augment", 0.0), self.hparams.get("augment_unseen", 0.0)
        o = self.hparams.get("augment_unseen_o", 0.0)
        part = self.hparams.get("augment_unseen_part", 0.0)
        comp = self.hparams.get("augment_compound", 0.0)
        if not any((p, q, o, part, comp)):
            return words, tags
        if o:  # random words outside the phrases too, tagged O: an unknown word alone is no sign of a concept
            for i, (w, t) in enumerate(zip(words, tags)):
                if t == "O" and w.isalpha() and self._rng.random() < o:
                    words[i] = self._rng.choice(self._unseen_pool())
        phrases = self._training_phrases() if p else {}
        for s, e, t in reversed(spans_of(tags)):  # right to left: earlier spans keep their positions
            pool = phrases.get(t)
            new = None
            if q and t in UNSEEN_AUGMENT and self._rng.random() < q:
                new = [self._rng.choice(self._unseen_pool())]
            elif pool and self._rng.random() < p:
                new = list(self._rng.choice(pool))
            elif part and t in UNSEEN_AUGMENT and e - s > 1 and self._rng.random() < part:
                keep = self._rng.randrange(e - s)  # one word of the phrase stays, the others become random words
                new = [w if j == keep else self._rng.choice(self._unseen_pool()) for j, w in enumerate(words[s:e])]
            if comp and t == "CAT" and self._rng.random() < comp:  # a compound name around the category phrase
                new = self._compound(new if new is not None else words[s:e])
            if new is not None:
                words[s:e] = new
                tags[s:e] = [f"B-{t}"] + [f"I-{t}"] * (len(new) - 1)
        return words, tags

    def _loss(self, batch: list[dict]) -> torch.Tensor:
        pairs = [self._augment(r) if self.training else (r["words"], r["tags"]) for r in batch]
        words = [w for w, _ in pairs]
        with self._autocast():
            logits, valid = self.net(words)
        logits = logits.float()
        target = torch.full(valid.shape, -100, dtype=torch.long, device=logits.device)
        for b, (_, tags) in enumerate(pairs):
            target[b, : len(tags)] = torch.tensor(tag_ids(tags), device=logits.device)
        target = target.masked_fill(~valid, -100)
        return nn.functional.cross_entropy(logits.flatten(0, 1), target.flatten(), ignore_index=-100)

    def training_step(self, batch: list[dict], _):
        loss = self._loss(batch)
        self.log("train/loss", loss, batch_size=len(batch), prog_bar=True)
        return loss

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        pred = self.predict_tags([r["words"] for r in batch])
        self.f1[split].update(pred, [r["tags"] for r in batch])
        self.log(f"{split}/f1", self.f1[split], batch_size=len(batch), add_dataloader_idx=False, prog_bar=True)

    def configure_optimizers(self):
        lr = self.hparams.lr or DEFAULT_LR[self.hparams.arch]
        params = [p for p in self.parameters() if p.requires_grad]
        # fused AdamW: one kernel over all parameters (4x faster than the for-loop step on one CPU thread)
        fused = all(p.device.type in ("cpu", "cuda") and p.dtype in (torch.float32, torch.bfloat16) for p in params)
        opt = torch.optim.AdamW(params, lr=lr, weight_decay=self.hparams.weight_decay, fused=fused or None)
        if self.hparams.get("lr_schedule") != "linear":
            return opt
        total = max(1, int(self.trainer.estimated_stepping_batches))
        warm = max(1, int(round(self.hparams.get("warmup", 0.1) * total)))

        def factor(step: int) -> float:
            return (step + 1) / warm if step < warm else max(0.0, (total - step) / max(1, total - warm))

        sched = torch.optim.lr_scheduler.LambdaLR(opt, factor)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}
