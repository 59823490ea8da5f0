"""Concept taggers: word -> concept tag (IOB, 13 tags), as named-entity recognition.

Both taggers take pre-split lower-case words and return word-level logits ``[B, W, 13]``:

- :class:`TransformerTagger` fine-tunes a pretrained model (``text_model=minilm`` offline default,
  ``distilbert-base-uncased`` by name) for token classification over WordPiece; a word's logits are
  those of its first sub-token (the IOB alignment of the paper: the other sub-tokens carry no label).
- :class:`GloveGRUTagger` is the from-scratch baseline: frozen GloVe 50d vectors (zeros + a learned
  unknown-word vector for words GloVe lacks) into a 2-layer Bi-GRU and a linear layer.
"""

from __future__ import annotations

import torch
from torch import nn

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
        first = torch.zeros(len(words), n_words, dtype=torch.long)
        valid = torch.zeros(len(words), n_words, dtype=torch.bool)
        for b in range(len(words)):
            seen = set()
            for pos, wid in enumerate(enc.word_ids(b)):
                if wid is not None and wid not in seen:
                    seen.add(wid)
                    first[b, wid] = pos
                    valid[b, wid] = True
        return {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"], "first": first, "valid": valid}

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
           forbid_repeat: bool = True) -> list[list[str]]:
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
    questions; zero rows change nothing)."""
    b, n, k = logits.shape
    if n == 0:
        return [[] for _ in lengths]
    emit = logits.float().log_softmax(-1)
    if type_bonus is not None:
        extra = type_bonus.float().to(emit.device).repeat_interleave(2, -1)  # [B, W, 12]: B-X, I-X per type
        concept = emit[..., 1:]
        emit = torch.cat([emit[..., :1], (concept + extra).log_softmax(-1) + concept.logsumexp(-1, keepdim=True)], -1)
    only_o = torch.full((k,), float("-inf"))
    only_o[0] = 0.0
    emit = torch.where(valid[..., None], emit, only_o)
    ok = iob_transitions()
    if forbid_repeat:
        ok = ok & ~repeat_transitions()
    trans = torch.where(ok, 0.0, float("-inf"))  # [K_prev, K_cur]
    start = torch.tensor([0.0 if not t.startswith("I-") else float("-inf") for t in TAGS])
    score = emit[:, 0] + start
    back = []
    for t in range(1, n):
        cand = score[:, :, None] + trans[None]  # [B, K_prev, K_cur]
        best, arg = cand.max(1)
        live = torch.tensor([t < m for m in lengths])[:, None]
        score = torch.where(live, best + emit[:, t], score)  # past a query's end its score stays put
        back.append(torch.where(live, arg, torch.arange(k).expand(b, k)))
    out = []
    for i, m in enumerate(lengths):
        if m == 0:
            out.append([])
            continue
        j = int(score[i].argmax())
        path = [j]
        for t in range(m - 1, 0, -1):
            j = int(back[t - 1][i, j])
            path.append(j)
        out.append([TAGS[x] for x in reversed(path)])
    return out
