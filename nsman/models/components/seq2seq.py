"""Seq2seq over the tag-abstracted query: 2-layer Bi-GRU encoder, 2-layer GRU decoder with attention.

Input: the abstract query (``how many COL CAT are REL the CAT ?``). Output: the primitive
sequence with tag slots (``scene filter_category[CAT] unique relate[REL] filter_color[COL] ...``),
one token per primitive. At decoder step tau the attention over encoder states is

    alpha[tau, t] = softmax_t( h_enc[t] . W_attn . h_dec[tau] ),   a[tau] = sum_t alpha[tau, t] h_enc[t]

and the primitive is ``softmax(Theta [h_dec[tau]; a[tau]])`` (greedy decoding). The attention rows
are returned too: the argument binder reads them to bind each slot to a tagged word.
"""

from __future__ import annotations

import torch
from torch import nn

from nsman.dsl.primitives import PRIMITIVES
from nsman.dsl.program import Step

PAD, START, END, UNK = 0, 1, 2, 3
SPECIALS: tuple[str, ...] = ("<PAD>", "<START>", "<END>", "<UNK>")


def program_vocabulary() -> list[str]:
    """Output tokens: the specials, then every primitive with its tag slot (data-independent)."""
    return list(SPECIALS) + sorted(Step(name, "x" if p.takes_arg else None).abstract() for name, p in PRIMITIVES.items())


class Vocab:
    """Token <-> id with the four specials first; unknown tokens map to ``<UNK>``."""

    def __init__(self, tokens: list[str]):
        if list(tokens[:4]) != list(SPECIALS):
            raise ValueError(f"a vocabulary starts with {SPECIALS}, got {tokens[:4]}")
        self.tokens = list(tokens)
        self.index = {t: i for i, t in enumerate(self.tokens)}
        if len(self.index) != len(self.tokens):
            raise ValueError("duplicate tokens in vocabulary")

    def __len__(self) -> int:
        return len(self.tokens)

    def encode(self, tokens: list[str] | tuple[str, ...]) -> list[int]:
        return [self.index.get(t, UNK) for t in tokens]

    def decode(self, ids: list[int]) -> list[str]:
        out = []
        for i in ids:
            if i == END:
                break
            if i in (PAD, START):
                continue
            out.append(self.tokens[i])
        return out


class Seq2Seq(nn.Module):
    def __init__(self, n_in: int, n_out: int, hidden: int = 256, embed: int = 128, layers: int = 2,
                 dropout: float = 0.1):
        super().__init__()
        if hidden % 2:
            raise ValueError("hidden must be even (the Bi-GRU has hidden/2 per direction)")
        self.layers = layers
        self.hidden = hidden
        self.embed_in = nn.Embedding(n_in, embed, padding_idx=PAD)
        self.embed_out = nn.Embedding(n_out, embed, padding_idx=PAD)
        self.encoder = nn.GRU(embed, hidden // 2, num_layers=layers, batch_first=True, bidirectional=True,
                              dropout=dropout if layers > 1 else 0.0)
        self.decoder = nn.GRU(embed, hidden, num_layers=layers, batch_first=True,
                              dropout=dropout if layers > 1 else 0.0)
        self.attn = nn.Linear(hidden, hidden, bias=False)  # Theta_attn
        self.out = nn.Linear(2 * hidden, n_out)  # Theta_pi over [h_dec; a]
        self.drop = nn.Dropout(dropout)

    def _drop(self, x: torch.Tensor) -> torch.Tensor:
        """``self.drop(x)``; in eval mode ``x`` itself without the module call (what dropout returns then)."""
        return self.drop(x) if self.drop.training else x

    def encode(self, src: torch.Tensor, lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(encoder states [B, S, H], decoder initial state [layers, B, H])."""
        x = self._drop(self.embed_in(src))
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu(), batch_first=True, enforce_sorted=False)
        h, last = self.encoder(packed)
        h, _ = nn.utils.rnn.pad_packed_sequence(h, batch_first=True, total_length=src.shape[1])
        last = last.view(self.layers, 2, src.shape[0], self.hidden // 2)
        init = torch.cat([last[:, 0], last[:, 1]], dim=-1).contiguous()
        return h, init

    def _step(self, enc: torch.Tensor, mask: torch.Tensor, tgt_in: torch.Tensor, state: torch.Tensor):
        dec, state = self.decoder(self._drop(self.embed_out(tgt_in)), state)  # [B, T, H]
        scores = torch.einsum("bsh,bth->bts", enc, self.attn(dec))
        scores = scores.masked_fill(~mask.unsqueeze(1), float("-inf"))
        alpha = scores.softmax(-1)  # [B, T, S]
        ctx = torch.einsum("bts,bsh->bth", alpha, enc)
        logits = self.out(self._drop(torch.cat([dec, ctx], dim=-1)))
        return logits, alpha, state

    def _rows_step(self, enc, mask, tok, state, live: torch.Tensor | None):
        """One decoding step of the rows ``live`` only (their indices; None: every row; a finished beam's
        row costs nothing): (logits [N, V], attention [N, 1, S], state); the other rows get -inf logits,
        zero attention and their state unchanged (every decoding ignores them: they continue with PAD)."""
        if live is None:
            logits, alpha, state = self._step(enc, mask, tok, state)
            return logits.squeeze(1), alpha, state
        n, s = enc.shape[0], enc.shape[1]
        out_logits = torch.full((n, self.out.out_features), float("-inf"), device=enc.device, dtype=enc.dtype)
        out_alpha = torch.zeros((n, 1, s), device=enc.device, dtype=enc.dtype)
        state = state.clone()
        if len(live):
            lg, al, st = self._step(enc[live], mask[live], tok[live], state[:, live].contiguous())
            out_logits[live], out_alpha[live] = lg.squeeze(1), al
            state[:, live] = st
        return out_logits, out_alpha, state

    def forward(self, src: torch.Tensor, lengths: torch.Tensor, tgt_in: torch.Tensor):
        """Teacher forcing: (logits [B, T, V], attention [B, T, S])."""
        enc, state = self.encode(src, lengths)
        mask = src != PAD
        logits, alpha, _ = self._step(enc, mask, tgt_in, state)
        return logits, alpha

    @torch.no_grad()
    def greedy(self, src: torch.Tensor, lengths: torch.Tensor, max_len: int = 40, constraint=None):
        """Greedy decoding: (token ids [B, T] ending at <END>/padding, attention [B, T, S]).

        ``constraint`` (a :class:`nsman.models.components.grammar.DecodeConstraint`) restricts every
        step to the tokens it allows.
        """
        enc, state = self.encode(src, lengths)
        mask = src != PAD
        b, dev = src.shape[0], src.device
        tok = torch.full((b, 1), START, dtype=torch.long, device=dev)
        ids, alphas = [], []
        done = [False] * b
        for _ in range(max_len):
            live = (torch.tensor([i for i, d in enumerate(done) if not d], dtype=torch.long, device=dev)
                    if any(done) else None)
            logits, alpha, state = self._rows_step(enc, mask, tok, state, live)
            logits[:, PAD:START + 1] = float("-inf")  # PAD, START
            if constraint is not None:
                logits = logits.masked_fill(constraint.forbidden(logits.device), float("-inf"))
            t = [PAD if d else x for x, d in zip(logits.argmax(-1).tolist(), done)]
            if constraint is not None:
                constraint.advance(t)
            ids.append(t)
            alphas.append(alpha)
            done = [d or x == END for d, x in zip(done, t)]
            tok = torch.tensor(t, dtype=torch.long, device=dev)[:, None]
            if all(done):
                break
        alpha = torch.cat(alphas, 1)
        return torch.tensor(ids, dtype=torch.long, device=dev).t().contiguous(), alpha

    @torch.no_grad()
    def beam(self, src: torch.Tensor, lengths: torch.Tensor, k: int, max_len: int = 40, constraint=None):
        """Beam search of width ``k``: (token ids [B, k, T], total log-probs [B, k], attention [B, k, T, S]),
        the beams of each input best first. Log-probs are of the softmax over the allowed tokens.

        ``constraint`` must hold ``B * k`` rows (each query repeated ``k`` times, input-major); it is
        reordered along with the beams. With k = 1 the result is the greedy decoding.

        The bookkeeping is in Python lists (a step's parents and tokens are read once): the token ids and
        attention rows of the kept beams are gathered once at the end, walking back along the parents.
        """
        enc, state = self.encode(src, lengths)
        b, s = src.shape
        n, dev = b * k, src.device
        enc = enc.repeat_interleave(k, 0)
        mask = (src != PAD).repeat_interleave(k, 0)
        state = state.repeat_interleave(k, 1)
        scores = torch.full((b, k), float("-inf"), device=dev)
        scores[:, 0] = 0.0  # one live beam per input at the start
        tok = torch.full((n, 1), START, dtype=torch.long, device=dev)
        done = [False] * n
        finished = None  # [1, V] the log-probs of a finished beam's step: PAD at no cost, nothing else
        steps: list[tuple[list[int], list[int], torch.Tensor]] = []  # per step: parents, tokens, attention [N, 1, S]
        for _ in range(max_len):
            live = (torch.tensor([i for i, d in enumerate(done) if not d], dtype=torch.long, device=dev)
                    if any(done) else None)
            logits, alpha, state = self._rows_step(enc, mask, tok, state, live)
            logits[:, PAD:START + 1] = float("-inf")  # PAD, START
            if constraint is not None:
                logits = logits.masked_fill(constraint.forbidden(logits.device), float("-inf"))
            logp = logits.log_softmax(-1)
            v = logp.shape[-1]
            if any(done):  # a finished beam continues with PAD at no cost
                if finished is None:
                    finished = torch.full((1, v), float("-inf"), device=logp.device, dtype=logp.dtype)
                    finished[0, PAD] = 0.0
                logp = torch.where(torch.tensor(done, device=logp.device)[:, None], finished, logp)
            total = (scores.reshape(n, 1) + logp).reshape(b, k * v)
            scores, flat = total.topk(k, dim=-1)
            flat_ids = flat.reshape(-1).tolist()
            dead = torch.isinf(scores).reshape(-1).tolist()  # fewer than k allowed continuations: no beam here
            parent = [f // v + (i // k) * k for i, f in enumerate(flat_ids)]
            t = [PAD if d else f % v for f, d in zip(flat_ids, dead)]
            state = state[:, torch.tensor(parent, dtype=torch.long, device=dev)]
            steps.append((parent, t, alpha))
            done = [done[p] or x == END or x == PAD or d for p, x, d in zip(parent, t, dead)]
            if constraint is not None:
                constraint.reorder(parent)
                constraint.advance(t)
            tok = torch.tensor(t, dtype=torch.long, device=dev)[:, None]
            if all(done):
                break
        if not steps:
            return (torch.zeros((b, k, 0), dtype=torch.long, device=dev), scores,
                    torch.zeros((b, k, 0, s), device=dev))
        # walk back from the kept beams: at step j, row r took token t[r] after the beam of row parent[r],
        # whose attention that step was
        rows, tokens, at = list(range(n)), [], []
        for parent, t, _ in reversed(steps):
            tokens.append([t[r] for r in rows])
            rows = [parent[r] for r in rows]
            at.append(rows)
        tokens.reverse()
        at.reverse()
        ids = torch.tensor(tokens, dtype=torch.long, device=dev).t().contiguous()  # [N, T]
        alphas = torch.cat([a for _, _, a in steps], 1)  # [N, T, S], row by the step's own rows
        alphas = alphas[torch.tensor(at, dtype=torch.long, device=dev).t().contiguous(), torch.arange(len(steps), device=dev)]
        return ids.reshape(b, k, -1), scores, alphas.reshape(b, k, len(steps), s)

    def sample(self, src: torch.Tensor, lengths: torch.Tensor, max_len: int = 40, constraint=None, repeats: int = 1):
        """Sampled decoding for REINFORCE: (token ids [B * repeats, T], log-probs [B * repeats, T],
        attention [B * repeats, T, S]); ``repeats`` draws per input, input-major (the input is encoded
        once for all of its draws; ``constraint`` holds ``B * repeats`` rows in that order).

        Positions after <END> are PAD with log-prob 0. With ``constraint`` the policy is the
        softmax over the allowed tokens (log-probs are of that distribution). The tokens are drawn
        without a graph (one decoder step at a time); the log-probs, which carry the gradient, come
        from one teacher-forced decoder pass over the drawn sequences (:meth:`log_probs`, the same
        values: a step-by-step graph cost as much again in the backward pass). The attention is the
        drawing pass's, detached. Both passes run the module as it is: in training mode their dropout
        masks differ (REINFORCE samples in eval mode).
        """
        enc, state = self.encode(src, lengths)
        mask = src != PAD
        if repeats > 1:
            enc, state, mask = enc.repeat_interleave(repeats, 0), state.repeat_interleave(repeats, 1), mask.repeat_interleave(repeats, 0)
        with torch.no_grad():
            ids, allowed, alpha = self._draw(enc.detach(), mask, state.detach(), max_len, constraint)
        return ids, self.log_probs(enc, mask, state, ids, allowed), alpha

    def _draw(self, enc: torch.Tensor, mask: torch.Tensor, state: torch.Tensor, max_len: int, constraint):
        """(token ids [B, T], allowed tokens per step [B, T, V] bool or None, attention [B, T, S])."""
        b = enc.shape[0]
        tok = torch.full((b, 1), START, dtype=torch.long, device=enc.device)
        ids, masks, alphas = [], [], []
        done = torch.zeros(b, dtype=torch.bool, device=enc.device)
        for _ in range(max_len):
            logits, alpha, state = self._step(enc, mask, tok, state)
            logits = logits.squeeze(1).clone()
            logits[:, PAD] = float("-inf")
            logits[:, START] = float("-inf")
            if constraint is not None:
                ok = constraint.mask(logits.device)
                masks.append(ok)
                logits = logits.masked_fill(~ok, float("-inf"))
            t = torch.distributions.Categorical(logits=logits).sample().masked_fill(done, PAD)
            ids.append(t.unsqueeze(1))
            alphas.append(alpha)
            if constraint is not None:
                constraint.advance(t.tolist())
            done = done | (t == END)
            tok = t.unsqueeze(1)
            if bool(done.all()):
                break
        allowed = torch.stack(masks, 1) if masks else None
        return torch.cat(ids, 1), allowed, torch.cat(alphas, 1)

    def log_probs(self, enc: torch.Tensor, mask: torch.Tensor, state: torch.Tensor, ids: torch.Tensor,
                  allowed: torch.Tensor | None = None) -> torch.Tensor:
        """[B, T] log-probability of each token of ``ids`` (decodings: PAD after <END>) under teacher
        forcing from an encoding (``encode``'s states, ``mask`` the non-PAD inputs), of the softmax over
        the tokens ``allowed`` at that step ([B, T, V] bool; None: every token but PAD and START); 0 at
        the PAD positions. Differentiable."""
        return self._teacher(enc, mask, state, ids, allowed)[0]

    def _teacher(self, enc, mask, state, ids, allowed):
        """:meth:`log_probs` and the attention of that pass ([B, T, S])."""
        start = torch.full((ids.shape[0], 1), START, dtype=torch.long, device=ids.device)
        logits, alpha, _ = self._step(enc, mask, torch.cat([start, ids[:, :-1]], 1), state)
        ok = torch.ones(logits.shape[-1], dtype=torch.bool, device=logits.device)
        ok[PAD] = ok[START] = False
        ok = ok.expand_as(logits) if allowed is None else allowed & ok
        live = ids != PAD
        # a finished row's step may allow nothing: its logits are zeroed, not -inf everywhere (no NaN in backward)
        logits = logits.masked_fill(~ok, float("-inf")).masked_fill(~live.unsqueeze(-1), 0.0)
        lp = logits.log_softmax(-1).gather(-1, ids.unsqueeze(-1)).squeeze(-1)
        return lp.masked_fill(~live, 0.0), alpha

    @torch.no_grad()
    def score(self, src: torch.Tensor, lengths: torch.Tensor, ids: torch.Tensor, allowed: torch.Tensor | None = None):
        """Teacher-forced scoring of given decodings (``ids`` [B, T], <END> included, PAD after; ``allowed``
        as :meth:`log_probs`): (total log-probs [B], attention [B, T, S]), the figures :meth:`beam` gives
        a decoding it finds."""
        enc, state = self.encode(src, lengths)
        lp, alpha = self._teacher(enc, src != PAD, state, ids, allowed)
        return lp.sum(1), alpha
