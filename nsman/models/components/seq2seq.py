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

    def encode(self, src: torch.Tensor, lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(encoder states [B, S, H], decoder initial state [layers, B, H])."""
        x = self.drop(self.embed_in(src))
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu(), batch_first=True, enforce_sorted=False)
        h, last = self.encoder(packed)
        h, _ = nn.utils.rnn.pad_packed_sequence(h, batch_first=True, total_length=src.shape[1])
        last = last.view(self.layers, 2, src.shape[0], self.hidden // 2)
        init = torch.cat([last[:, 0], last[:, 1]], dim=-1).contiguous()
        return h, init

    def _step(self, enc: torch.Tensor, mask: torch.Tensor, tgt_in: torch.Tensor, state: torch.Tensor):
        dec, state = self.decoder(self.drop(self.embed_out(tgt_in)), state)  # [B, T, H]
        scores = torch.einsum("bsh,bth->bts", enc, self.attn(dec))
        scores = scores.masked_fill(~mask.unsqueeze(1), float("-inf"))
        alpha = scores.softmax(-1)  # [B, T, S]
        ctx = torch.einsum("bts,bsh->bth", alpha, enc)
        logits = self.out(self.drop(torch.cat([dec, ctx], dim=-1)))
        return logits, alpha, state

    def _live_step(self, enc, mask, tok, state, done):
        """One decoding step of the rows not ``done`` only (a finished beam's row costs nothing):
        (logits [N, V], attention [N, 1, S], state); finished rows get -inf logits, zero attention and
        their state unchanged (every decoding ignores them: they continue with PAD)."""
        live = (~done).nonzero().squeeze(1)
        if len(live) == len(done):
            logits, alpha, state = self._step(enc, mask, tok, state)
            return logits.squeeze(1), alpha, state
        n, s = len(done), enc.shape[1]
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
        b = src.shape[0]
        tok = torch.full((b, 1), START, dtype=torch.long, device=src.device)
        ids, alphas = [], []
        done = torch.zeros(b, dtype=torch.bool, device=src.device)
        for _ in range(max_len):
            logits, alpha, state = self._live_step(enc, mask, tok, state, done)
            logits = logits.unsqueeze(1)
            logits[:, :, PAD] = float("-inf")
            logits[:, :, START] = float("-inf")
            if constraint is not None:
                logits = logits.masked_fill(~constraint.mask(logits.device).unsqueeze(1), float("-inf"))
            tok = logits.argmax(-1)
            tok = tok.masked_fill(done.unsqueeze(1), PAD)
            if constraint is not None:
                constraint.advance(tok.squeeze(1).tolist())
            ids.append(tok)
            alphas.append(alpha)
            done = done | (tok.squeeze(1) == END)
            if bool(done.all()):
                break
        return torch.cat(ids, 1), torch.cat(alphas, 1)

    @torch.no_grad()
    def beam(self, src: torch.Tensor, lengths: torch.Tensor, k: int, max_len: int = 40, constraint=None):
        """Beam search of width ``k``: (token ids [B, k, T], total log-probs [B, k], attention [B, k, T, S]),
        the beams of each input best first. Log-probs are of the softmax over the allowed tokens.

        ``constraint`` must hold ``B * k`` rows (each query repeated ``k`` times, input-major); it is
        reordered along with the beams. With k = 1 the result is the greedy decoding.
        """
        enc, state = self.encode(src, lengths)
        b, s = src.shape
        enc = enc.repeat_interleave(k, 0)
        mask = (src != PAD).repeat_interleave(k, 0)
        state = state.repeat_interleave(k, 1)
        scores = torch.full((b, k), float("-inf"), device=src.device)
        scores[:, 0] = 0.0  # one live beam per input at the start
        tok = torch.full((b * k, 1), START, dtype=torch.long, device=src.device)
        done = torch.zeros(b * k, dtype=torch.bool, device=src.device)
        ids = torch.zeros((b * k, 0), dtype=torch.long, device=src.device)
        alphas = torch.zeros((b * k, 0, s), device=src.device)
        for _ in range(max_len):
            logits, alpha, state = self._live_step(enc, mask, tok, state, done)
            logits[:, PAD] = float("-inf")
            logits[:, START] = float("-inf")
            if constraint is not None:
                logits = logits.masked_fill(~constraint.mask(logits.device), float("-inf"))
            logp = logits.log_softmax(-1)
            # a finished beam continues with PAD at no cost
            logp[done] = float("-inf")
            logp[done, PAD] = 0.0
            v = logp.shape[-1]
            total = (scores.reshape(b * k, 1) + logp).reshape(b, k * v)
            scores, flat = total.topk(k, dim=-1)
            parent = (flat // v + torch.arange(b, device=src.device)[:, None] * k).reshape(-1)
            dead = torch.isinf(scores).reshape(-1)  # fewer than k allowed continuations: no beam here
            t = (flat % v).reshape(-1).masked_fill(dead, PAD)
            state = state[:, parent]
            ids = torch.cat([ids[parent], t[:, None]], 1)
            alphas = torch.cat([alphas[parent], alpha[parent]], 1)
            done = done[parent]
            if constraint is not None:
                constraint.reorder(parent.tolist())
                constraint.advance(t.tolist())
            done = done | (t == END) | (t == PAD) | dead
            tok = t[:, None]
            if bool(done.all()):
                break
        return ids.reshape(b, k, -1), scores, alphas.reshape(b, k, ids.shape[1], s)

    def sample(self, src: torch.Tensor, lengths: torch.Tensor, max_len: int = 40, constraint=None):
        """Sampled decoding for REINFORCE: (token ids [B, T], log-probs [B, T], attention [B, T, S]).

        Positions after <END> are PAD with log-prob 0. With ``constraint`` the policy is the
        softmax over the allowed tokens (log-probs are of that distribution).
        """
        enc, state = self.encode(src, lengths)
        mask = src != PAD
        b = src.shape[0]
        tok = torch.full((b, 1), START, dtype=torch.long, device=src.device)
        ids, logps, alphas = [], [], []
        done = torch.zeros(b, dtype=torch.bool, device=src.device)
        for _ in range(max_len):
            logits, alpha, state = self._step(enc, mask, tok, state)
            logits = logits.clone()
            logits[:, :, PAD] = float("-inf")
            logits[:, :, START] = float("-inf")
            if constraint is not None:
                logits = logits.masked_fill(~constraint.mask(logits.device).unsqueeze(1), float("-inf"))
            dist = torch.distributions.Categorical(logits=logits.squeeze(1))
            t = dist.sample()
            lp = dist.log_prob(t).masked_fill(done, 0.0)
            t = t.masked_fill(done, PAD)
            ids.append(t.unsqueeze(1))
            logps.append(lp.unsqueeze(1))
            alphas.append(alpha)
            if constraint is not None:
                constraint.advance(t.tolist())
            done = done | (t == END)
            tok = t.unsqueeze(1)
            if bool(done.all()):
                break
        return torch.cat(ids, 1), torch.cat(logps, 1), torch.cat(alphas, 1)
