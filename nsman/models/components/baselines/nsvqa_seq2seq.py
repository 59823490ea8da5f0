"""NS-VQA's program generator (kexinyi/ns-vqa ``reason/models``): word-level seq2seq, no tagger.

Encoder: word embedding + bidirectional LSTM over the raw question (packed). Decoder: an LSTM of twice
the encoder width, initialised from the concatenated forward / backward final states; at each step dot
attention over the encoder states, ``tanh(Linear([context; h]))``, a linear layer to the program
vocabulary (one token per primitive *with its argument*, e.g. ``filter_color[red]``), log-softmax.
Concept words are ordinary input words: a word never seen in training is ``<UNK>``.
"""

from __future__ import annotations

import torch
from torch import nn

PAD, START, END, UNK = 0, 1, 2, 3
SPECIALS: tuple[str, ...] = ("<PAD>", "<START>", "<END>", "<UNK>")


class WordSeq2Seq(nn.Module):
    def __init__(self, n_in: int, n_out: int, embed: int = 64, hidden: int = 128, layers: int = 1):
        super().__init__()
        self.layers, self.hidden = layers, hidden
        self.embed_in = nn.Embedding(n_in, embed, padding_idx=PAD)
        self.embed_out = nn.Embedding(n_out, embed, padding_idx=PAD)
        self.encoder = nn.LSTM(embed, hidden, num_layers=layers, batch_first=True, bidirectional=True)
        self.decoder = nn.LSTM(embed, 2 * hidden, num_layers=layers, batch_first=True)
        self.combine = nn.Linear(4 * hidden, 2 * hidden)
        self.out = nn.Linear(2 * hidden, n_out)

    def encode(self, src: torch.Tensor, lengths: torch.Tensor):
        x = self.embed_in(src)
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu().clamp_min(1), batch_first=True, enforce_sorted=False)
        out, (h, c) = self.encoder(packed)
        out, _ = nn.utils.rnn.pad_packed_sequence(out, batch_first=True, total_length=src.shape[1])

        def cat(s):  # (layers * 2, B, H) -> (layers, B, 2H): forward and backward states side by side
            s = s.view(self.layers, 2, s.shape[1], self.hidden)
            return torch.cat([s[:, 0], s[:, 1]], -1).contiguous()
        mask = torch.arange(src.shape[1], device=src.device)[None] < lengths.to(src.device)[:, None]
        return out, (cat(h), cat(c)), mask

    def step_logits(self, enc, mask, dec_out):
        scores = torch.einsum("btd,bsd->bts", dec_out, enc).masked_fill(~mask[:, None], float("-inf"))
        ctx = torch.einsum("bts,bsd->btd", scores.softmax(-1), enc)
        return self.out(torch.tanh(self.combine(torch.cat([ctx, dec_out], -1))))

    def forward(self, src, lengths, tgt_in):
        """Teacher forcing: logits (B, T, V) for the targets after ``tgt_in``."""
        enc, state, mask = self.encode(src, lengths)
        dec, _ = self.decoder(self.embed_out(tgt_in), state)
        return self.step_logits(enc, mask, dec)

    def _decode(self, src, lengths, max_len: int, sample: bool):
        enc, state, mask = self.encode(src, lengths)
        b = src.shape[0]
        tok = torch.full((b, 1), START, dtype=torch.long, device=src.device)
        ids, logps = [], []
        done = torch.zeros(b, dtype=torch.bool, device=src.device)
        for _ in range(max_len):
            dec, state = self.decoder(self.embed_out(tok), state)
            logp = self.step_logits(enc, mask, dec)[:, 0].log_softmax(-1)
            nxt = torch.multinomial(logp.exp(), 1)[:, 0] if sample else logp.argmax(-1)
            nxt = nxt.masked_fill(done, PAD)
            ids.append(nxt)
            logps.append(logp.gather(1, nxt[:, None])[:, 0].masked_fill(done, 0.0))
            done = done | (nxt == END)
            tok = nxt[:, None]
            if bool(done.all()):
                break
        return torch.stack(ids, 1), torch.stack(logps, 1)

    @torch.no_grad()
    def greedy(self, src, lengths, max_len: int = 30) -> torch.Tensor:
        return self._decode(src, lengths, max_len, sample=False)[0]

    def sample(self, src, lengths, max_len: int = 30):
        """(ids (B, T), log-probabilities of the sampled tokens (B, T), 0 after <END>)."""
        return self._decode(src, lengths, max_len, sample=True)
