"""Concept taggers: word -> concept tag (IOB, 13 tags), as named-entity recognition.

Both taggers take pre-split lower-case words and return word-level logits ``[B, W, 13]``:

- :class:`TransformerTagger` fine-tunes a pretrained model (``text_model=minilm`` offline default,
  ``distilbert-base-uncased`` by name) for token classification over WordPiece; a word's logits are
  those of its first sub-token (the IOB alignment of the paper: the other sub-tokens carry no label).
- :class:`GloveGRUTagger` is the from-scratch baseline: frozen GloVe 50d vectors (zeros + a learned
  unknown-word vector for words GloVe lacks) into a 2-layer Bi-GRU and a linear layer.
"""

from __future__ import annotations

import functools

import torch
from torch import nn

from nsman.domain.words import PUNCT
from nsman.models.components import text_models
from nsman.models.components.tags import TAGS


class TransformerTagger(nn.Module):
    def __init__(self, text_model: str = text_models.MINILM, max_length: int = 128, freeze_embeddings: bool = False):
        super().__init__()
        self.text_model = text_model
        self.max_length = max_length
        self.tokenizer = text_models.load_tokenizer(text_model)
        self.model = text_models.load_token_classifier(text_model, TAGS)
        self.model.train()  # from_pretrained returns eval mode; Lightning keeps submodule modes (dropout on)
        if freeze_embeddings:  # keep the pretrained word-piece space (unseen concept words stay near their kin)
            for p in self.model.base_model.embeddings.parameters():
                p.requires_grad_(False)

    def encode(self, words: list[list[str]]) -> dict[str, torch.Tensor]:
        enc = self.tokenizer(words, is_split_into_words=True, padding=True, truncation=True,
                             max_length=self.max_length, return_tensors="pt")
        n_words = max(len(w) for w in words)
        first = [[0] * n_words for _ in words]
        valid = [[False] * n_words for _ in words]
        for b in range(len(words)):
            for pos, wid in enumerate(enc.word_ids(b)):
                if wid is not None and not valid[b][wid]:  # a word's first sub-token
                    first[b][wid] = pos
                    valid[b][wid] = True
        return {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"],
                "first": torch.tensor(first, dtype=torch.long).reshape(len(words), n_words),
                "valid": torch.tensor(valid, dtype=torch.bool).reshape(len(words), n_words)}

    def forward(self, words: list[list[str]]) -> tuple[torch.Tensor, torch.Tensor]:
        """(word logits [B, W, 13], valid word mask [B, W]); a word cut by truncation is invalid."""
        enc = self.encode(words)
        dev = next(self.parameters()).device
        logits = self.model(input_ids=enc["input_ids"].to(dev), attention_mask=enc["attention_mask"].to(dev)).logits
        first = enc["first"].to(dev)
        word_logits = torch.gather(logits, 1, first.unsqueeze(-1).expand(-1, -1, logits.shape[-1]))
        return word_logits, enc["valid"].to(dev)


class GloveGRUTagger(nn.Module):
    def __init__(self, hidden: int = 128, layers: int = 2, dropout: float = 0.1):
        super().__init__()
        self.glove = text_models.load_glove()
        self.unknown = nn.Parameter(torch.zeros(self.glove.dim))
        self.gru = nn.GRU(self.glove.dim, hidden, num_layers=layers, batch_first=True, bidirectional=True,
                          dropout=dropout if layers > 1 else 0.0)
        self.out = nn.Linear(2 * hidden, len(TAGS))

    def forward(self, words: list[list[str]]) -> tuple[torch.Tensor, torch.Tensor]:
        n = max(len(w) for w in words)
        dev = self.unknown.device
        x = torch.zeros(len(words), n, self.glove.dim, device=dev)
        valid = torch.zeros(len(words), n, dtype=torch.bool, device=dev)
        for b, ws in enumerate(words):
            vecs, known = self.glove.words_matrix(ws)
            x[b, : len(ws)] = torch.from_numpy(vecs).to(dev)
            unk = torch.from_numpy(~known).to(dev)
            valid[b, : len(ws)] = True
            if unk.any():
                idx = torch.nonzero(unk).squeeze(-1)
                x[b, idx] = x[b, idx] + self.unknown
        lengths = torch.tensor([len(w) for w in words])
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths, batch_first=True, enforce_sorted=False)
        h, _ = self.gru(packed)
        h, _ = nn.utils.rnn.pad_packed_sequence(h, batch_first=True, total_length=n)
        return self.out(h), valid


# Architectures by name (``model.arch=transformer|gru`` of the tagger stage).
TAGGERS: dict[str, type[nn.Module]] = {"transformer": TransformerTagger, "gru": GloveGRUTagger}


def iob_transitions() -> torch.Tensor:
    """[K, K] bool over TAGS: may tag ``j`` follow tag ``i``? ``I-X`` only continues ``B-X`` or ``I-X``."""
    ok = torch.ones(len(TAGS), len(TAGS), dtype=torch.bool)
    for j, t in enumerate(TAGS):
        if t.startswith("I-"):
            ok[:, j] = torch.tensor([p in (f"B-{t[2:]}", t) for p in TAGS])
    return ok


def repeat_transitions() -> torch.Tensor:
    """[K, K] bool: ``B-X`` right after ``B-X`` or ``I-X`` (a second phrase of the same type, adjacent)."""
    out = torch.zeros(len(TAGS), len(TAGS), dtype=torch.bool)
    for j, t in enumerate(TAGS):
        if t.startswith("B-"):
            out[:, j] = torch.tensor([p in (t, f"I-{t[2:]}") for p in TAGS])
    return out


def decode(logits: torch.Tensor, valid: torch.Tensor, lengths: list[int], type_bonus: torch.Tensor | None = None,
           forbid_repeat: bool = True, allowed: torch.Tensor | None = None) -> list[list[str]]:
    """The most probable *well-formed* IOB tag sequence per query (Viterbi over the per-word
    log-softmax with the IOB transitions: no ``I-X`` opens a span or follows another concept); an
    invalid (truncated) word is tagged ``O``.

    ``forbid_repeat``: a phrase of type X never directly follows another phrase of type X (``B-X`` after
    ``B-X`` / ``I-X``): two adjacent phrases of one type are one phrase ("hot & spicy pringles" is one
    category, not "hot" + "spicy pringles"; "cyan" before "mug" is not a second category).
    ``type_bonus`` ``[B, W, 6]`` (columns: ``CONCEPT_TAGS``) is added to the log-probabilities of the
    ``B-``/``I-`` tags of each type, and the concept tags renormalised among themselves: the probability
    that a word is a concept at all (1 - P(O)) stays the tagger's, the type is shared with the bonus
    (:class:`nsman.models.components.concept_types.ConceptTypePrior`, for words outside the training
    questions; zero rows change nothing). ``allowed`` ``[B, W, K]`` bool (columns: ``TAGS``): the tags each word may
    take (:func:`lexicon_mask`); ``O`` always may."""
    b, n, k = logits.shape
    if n == 0:
        return [[] for _ in lengths]
    emit = logits.float().log_softmax(-1)
    if type_bonus is not None:
        extra = type_bonus.float().to(emit.device).repeat_interleave(2, -1)  # [B, W, 12]: B-X, I-X per type
        concept = emit[..., 1:]
        emit = torch.cat([emit[..., :1], (concept + extra).log_softmax(-1) + concept.logsumexp(-1, keepdim=True)], -1)
    trans, start, only_o = _viterbi_tables(bool(forbid_repeat))
    emit = torch.where(valid[..., None], emit, only_o)
    if allowed is not None:
        ok_tag = allowed.to(emit.device).clone()
        ok_tag[..., 0] = True
        emit = torch.where(ok_tag, emit, float("-inf"))
    score = emit[:, 0] + start
    back = []
    shortest = min(lengths, default=0)  # every query is still live before this word
    step = trans[None]  # [1, K_prev, K_cur]
    for t in range(1, n):
        cand = score[:, :, None] + step  # [B, K_prev, K_cur]
        best, arg = cand.max(1)
        if t < shortest:
            score = best + emit[:, t]
            back.append(arg)
            continue
        live = torch.tensor([t < m for m in lengths])[:, None]
        score = torch.where(live, best + emit[:, t], score)  # past a query's end its score stays put
        back.append(torch.where(live, arg, torch.arange(k).expand(b, k)))
    last = score.argmax(-1).tolist()
    back_ids = torch.stack(back).tolist() if back else []  # [W - 1][B][K]
    out = []
    for i, m in enumerate(lengths):
        if m == 0:
            out.append([])
            continue
        j = last[i]
        path = [j]
        for t in range(m - 1, 0, -1):
            j = back_ids[t - 1][i][j]
            path.append(j)
        out.append([TAGS[x] for x in reversed(path)])
    return out


@functools.cache
def _viterbi_tables(forbid_repeat: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`decode`'s constant tensors, built once (read only): the transition scores ``[K_prev, K_cur]``
    (0 allowed, -inf not), the start scores ``[K]`` (no ``I-X`` opens a query) and the emission row of an
    invalid word ``[K]`` (``O`` only)."""
    ok = iob_transitions()
    if forbid_repeat:
        ok = ok & ~repeat_transitions()
    trans = torch.where(ok, 0.0, float("-inf"))  # [K_prev, K_cur]
    start = torch.tensor([0.0 if not t.startswith("I-") else float("-inf") for t in TAGS])
    only_o = torch.full((len(TAGS),), float("-inf"))
    only_o[0] = 0.0
    return trans, start, only_o


# Closed-class words that open a noun phrase: an unseen word tagged O right after one of them and right before a
# category phrase is a modifier of that name ("the sherlock holmes book"), not a function word.
DETERMINERS = frozenset({"the", "a", "an", "another", "any", "each", "every", "some", "this", "that", "these",
                         "those", "other", "no", "all", "both", "my", "your", "its", "their"})
# What may follow a noun phrase's last word (punctuation aside): an unseen word tagged O between a category
# phrase and one of these is the name's head noun ("the soda product that is ...").
PHRASE_ENDS = frozenset({"that", "which", "who", "than", "and", "or", "but", "is", "are", "has", "have"})
OBJECT_TYPES, SPATIAL_TYPES = ("CAT", "COL", "MAT"), ("REL", "LOC", "HREL")
THING_MARGIN = 1.0  # z units by which an unseen word tagged O must lean to the object types to join a name
AMPERSANDS = frozenset({"&", "'n'"})  # joins two words inside one name ("hot & spicy pringles")
ATTRIBUTE_TYPES = ("COL", "MAT", "LOC")  # phrase types that may stand right before a noun
NOUN_HOMOGRAPHS = frozenset({"can", "cans"})  # function words of the templates that also head names ("soda can")
COMPOUND_GATE = 3.0  # join_compounds' default gate (z units: 3 background standard deviations, as the colour lexicon)


def join_compounds(words: list[str], tags: list[str], z: torch.Tensor, unseen: list[bool], gate: float,
                   colour_bonus: float = 0.0) -> list[str]:
    """Noun compounds around a category phrase (decoding, after the Viterbi): instance names are compounds whose
    other words are neither colours nor materials ("tall cup", "hexagonal cup", "juice package", "sour cream
    pringles"), which the tagger's context alone reads as an attribute before the noun or leaves out.

    With ``z`` ``[W, 6]`` the meaning prior's z-scores per word (columns ``CONCEPT_TAGS``) and ``unseen`` the
    words outside the training questions, a phrase of unseen words joins the category phrase it touches when
    the prior does not back the type the tagger gave it (its best word's z below ``gate``):

    - an attribute phrase (colour / material / location) right before a category phrase ("tall:COL cup:CAT");
    - an unseen word tagged O right before a category phrase, after a determiner or an ampersand ("the
      sherlock:O holmes book");
    - unseen words joined to a category phrase by an ampersand, whatever their type ("hot:COL & spicy pringles");
    - an attribute phrase right after a category phrase (no colour or material follows a noun directly in
      an English noun phrase: "juice:CAT package:MAT"), whatever the prior says when another category phrase
      follows it ("sour:CAT cream:COL pringles:CAT");
    - an unseen word tagged O between a category phrase and the noun phrase's end (punctuation, the sentence's
      end, a tagged phrase, a word of ``PHRASE_ENDS``) that the prior puts nearer the object types (category,
      colour, material) than the spatial ones by ``THING_MARGIN`` ("the soda product that ..." but not "the
      banana anywhere", "the mugs away"); the same test for an O word after a determiner, before the phrase.

    A colour phrase is weak too when the text prior alone (without the colour-name lexicon's ``colour_bonus``, the
    z it added to a name it knows) puts its words nearer the category type: a colour named after a thing names a
    kind before or after a noun ("cranberry juice", "strawberry juice", "citrus juice"; "cyan" and "magenta" have
    no such pull).
    And a noun homograph (``NOUN_HOMOGRAPHS``: "can", a modal verb in the templates) tagged O right after a
    category phrase and at the noun phrase's end is part of the name ("the soda can ?", "soda cans left of ...";
    not "how many mugs can you see").

    Other seen words are never moved, so a query of training words keeps its tags exactly."""
    from nsman.domain.colour_names import colour_rgb
    from nsman.models.components.tags import CONCEPT_TAGS, spans_of

    tags = list(tags)

    objects, spatial = [CONCEPT_TAGS.index(t) for t in OBJECT_TYPES], [CONCEPT_TAGS.index(t) for t in SPATIAL_TYPES]
    cat, col = CONCEPT_TAGS.index("CAT"), CONCEPT_TAGS.index("COL")

    def weak(s: int, e: int, kind: str) -> bool:
        if not all(unseen[s:e]):
            return False
        if kind == "O":  # a noun, by the prior: closer to the object types' words than to the spatial ones
            return all(float(z[i, objects].max()) - float(z[i, spatial].max()) >= THING_MARGIN for i in range(s, e))
        if max(float(z[i, CONCEPT_TAGS.index(kind)]) for i in range(s, e)) < gate:
            return True
        return kind == "COL" and all(  # a colour named after a thing ("cranberry", "citrus")
            float(z[i, cat]) > float(z[i, col]) - (colour_bonus if colour_rgb(words[i]) is not None else 0.0)
            for i in range(s, e))

    def phrase_start(i: int) -> int:  # the first word of the phrase word i is in
        while i > 0 and tags[i].startswith("I-"):
            i -= 1
        return i

    def retag(s: int, e: int) -> None:
        tags[s] = "B-CAT"
        for i in range(s + 1, e):
            tags[i] = "I-CAT"

    changed = True
    while changed:  # a join may make another one possible ("the sour:O cream:COL pringles:CAT")
        changed = False
        cats = [(s, e) for s, e, k in spans_of(tags) if k == "CAT"]
        for s, e in cats:
            before = s - 1
            if before >= 0:
                k = tags[before].partition("-")[2] or "O"
                b0 = phrase_start(before)
                if k in ATTRIBUTE_TYPES and weak(b0, s, k):
                    retag(b0, e)
                    changed = True
                    break
                if k == "O" and weak(before, s, "O") and before > 0 and tags[before - 1] == "O" \
                        and words[before - 1] in DETERMINERS | AMPERSANDS:
                    retag(before, e)
                    changed = True
                    break
                if k == "O" and words[before] in AMPERSANDS and before > 0 and unseen[before - 1]:
                    a0 = phrase_start(before - 1)  # "hot & spicy pringles": the conjunct before the "&"
                    if all(unseen[a0:before]):
                        retag(a0, e)
                        changed = True
                        break
            if e < len(tags):
                k = tags[e].partition("-")[2] or "O"
                e1 = e + 1
                while e1 < len(tags) and tags[e1].startswith("I-"):
                    e1 += 1
                sandwiched = e1 < len(tags) and tags[e1] == "B-CAT"  # "sour:CAT cream:COL pringles:CAT"
                if k in ("COL", "MAT") and all(unseen[e:e1]) and (sandwiched or weak(e, e1, k)):
                    e2 = e1 + 1 if sandwiched else e1
                    while sandwiched and e2 < len(tags) and tags[e2] == "I-CAT":
                        e2 += 1
                    retag(s, e2)
                    changed = True
                    break
                nxt = words[e + 1] if e + 1 < len(words) else None
                ends = nxt is None or not any(c.isalnum() for c in nxt) or tags[e + 1].startswith("B-") \
                    or nxt in PHRASE_ENDS
                if k == "O" and (weak(e, e + 1, "O") or words[e] in NOUN_HOMOGRAPHS) and ends:
                    retag(s, e + 1)
                    changed = True
                    break
    return tags


# Pro-forms: words that stand for a noun already named ("the blue ones", "the rightmost one"); never a concept.
PRO_FORMS = frozenset({"one", "ones"})
# The workspace and the viewpoint ("the objects on the table", "does the table hold ...", "closest to the camera"):
# no object of the scene, so never a concept unless the vocabulary makes it one.
SCENE_WORDS = frozenset({"table", "tabletop", "camera"})


def word_types(type_words: dict[str, list[str]]) -> dict[str, set[str]]:
    """The concept types of each one-word training concept word (``type_words``: words per concept tag)."""
    types: dict[str, set[str]] = {}
    for tag, ws in type_words.items():
        for w in ws:
            if " " not in w:
                types.setdefault(w, set()).add(tag)
    return types


def lexicon_mask(words: list[list[str]], types: dict[str, set[str]], n: int) -> torch.Tensor | None:
    """``[B, n, K]`` bool over ``TAGS``: a training concept word of one word may only carry the types the vocabulary
    gives it (``types``: :func:`word_types`; "glass" a material, "closest" a location, "orange" a category or a
    colour), a pro-form or a word for the workspace (``SCENE_WORDS``, unless the vocabulary has it) only ``O``;
    every other word any tag. In the mini questions' gold tags (train, val,
    gen_test) no word breaks it. None when no word is constrained."""
    from nsman.models.components.tags import TAGS

    out = torch.ones(len(words), n, len(TAGS), dtype=torch.bool)
    rows: dict[str, torch.Tensor] = {}  # a concept word's allowed tags, built once per call
    hit = False
    for b, ws in enumerate(words):
        for i, w in enumerate(ws):
            if w in PRO_FORMS or (w in SCENE_WORDS and w not in types):
                out[b, i, 1:] = False
                hit = True
            elif w in types:
                if w not in rows:
                    rows[w] = torch.tensor([t == "O" or t.partition("-")[2] in types[w] for t in TAGS])
                out[b, i] = rows[w]
                hit = True
    return out if hit else None


def hyper_mask(words: list[list[str]], comparatives: set[str], n: int) -> torch.Tensor | None:
    """``[B, n, K]`` bool over ``TAGS``: a hyper-relation ("closer to m than k") needs a free "than" after it, so a
    word with no "than" later in the query may not be tagged ``B-HREL`` / ``I-HREL``; a "than" right after a
    comparative of the vocabulary's relations (``comparatives``: "smaller" of "smaller than") belongs to that
    relation and is not free. Every gold hyper-relation of mini's train, val and gen_test questions has one, and
    343 of the 356 val relations "closer to" / "further from" have none. None when nothing is masked."""
    from nsman.models.components.tags import TAGS

    hyper = torch.tensor([t.endswith("-HREL") for t in TAGS])
    out = torch.ones(len(words), n, len(TAGS), dtype=torch.bool)
    hit = False
    for b, ws in enumerate(words):
        free = [j for j, w in enumerate(ws) if w == "than" and not (j > 0 and ws[j - 1] in comparatives)]
        start = free[-1] + 1 if free else 0  # no free "than" at or after this word
        if start < len(ws):
            out[b, start:len(ws), hyper] = False
            hit = True
    return out if hit else None


ARTICLES = frozenset({"the", "a", "an"})
RELATION_FUNCTION_WORDS = frozenset({"to", "of", "the", "on", "in", "from", "than", "side", "a", "an"})
ANAPHORS = frozenset({"it", "its", "them", "their", "this", "that"})  # an anchor inside the phrase: "to its right"


def relation_heads(type_words: dict[str, list[str]]) -> frozenset[str]:
    """The spatial words of the training relation phrases ("left" of "to the left of", "closer" of "closer to"):
    their words without the function words every relation phrase shares."""
    words = {w for tag in ("REL", "HREL") for p in type_words.get(tag, ()) for w in p.split()}
    return frozenset(words - RELATION_FUNCTION_WORDS)


def anchor_relations(words: list[str], tags: list[str], heads: frozenset[str] = frozenset(),
                     seen: frozenset[str] = frozenset()) -> list[str]:
    """A relation needs a spatial word and an anchor after it ("left of *the mug*", "right of *it*").

    - A relation phrase of training words (``seen``) none of which is a spatial word (``heads``:
      :func:`relation_heads`) is no relation: ``O`` ("point:O to:REL the leftmost object"). A user's own word
      (unseen: "near", "atop") may be one.
    - A relation phrase followed by nothing up to the end of its clause (the end of the query or a punctuation mark)
      is a location ("the cup on the far left.", "the red object on the left, what is it?"), and one right after a
      location phrase joins it ("furthest:LOC to the left:REL" -> one location); a phrase with a pronoun in it or
      right before it has its anchor ("to its right").

    In mini's gold tags every relation has a spatial word and a word after it."""
    from nsman.models.components.tags import spans_of

    tags = list(tags)
    if heads:
        for s, e, t in spans_of(tags):
            if t in ("REL", "HREL") and all(w in seen and w not in heads for w in words[s:e]):
                tags[s:e] = ["O"] * (e - s)
    spans = spans_of(tags)
    for k, (s, e, t) in enumerate(spans):
        if t != "REL" or (e < len(words) and words[e] not in PUNCT) or ANAPHORS & set(words[max(s - 1, 0):e]):
            continue
        joins = k > 0 and spans[k - 1][2] == "LOC" and spans[k - 1][1] == s
        tags[s:e] = ["I-LOC" if joins else "B-LOC"] + ["I-LOC"] * (e - s - 1)
    return tags


def trim_articles(words: list[str], tags: list[str]) -> list[str]:
    """No concept phrase ends in an article ("behind the" -> "behind", "on the right side of the" -> "on the right
    side of"): the article opens the noun phrase that follows. In mini's gold tags no phrase ends in one."""
    from nsman.models.components.tags import spans_of

    tags = list(tags)
    for s, e, _ in spans_of(tags):
        while e - 1 > s and words[e - 1] in ARTICLES:
            e -= 1
            tags[e] = "O"
    return tags
