"""Question encoder of the holistic baselines: word embedding + LSTM / GRU, state at the last real word."""

from __future__ import annotations

import torch
from torch import nn

PAD = 0  # word id 0 pads; 1 is <UNK> (nsman.data.holistic)


class QuestionRNN(nn.Module):
    def __init__(self, n_words: int, embed: int = 300, hidden: int = 128, layers: int = 1, cell: str = "lstm",
                 reverse: bool = False):
        super().__init__()
        if cell not in ("lstm", "gru"):
            raise ValueError(f"cell: 'lstm' or 'gru', got {cell!r}")
        self.embed = nn.Embedding(n_words, embed, padding_idx=PAD)
        self.rnn = (nn.LSTM if cell == "lstm" else nn.GRU)(embed, hidden, num_layers=layers, batch_first=True)
        self.hidden, self.reverse = hidden, reverse

    def forward(self, words: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """(B, T) word ids, (B,) lengths -> (B, hidden): the top layer's state after the last word."""
        if self.reverse:  # RN (mesnico) reads the question backwards
            t = torch.arange(words.shape[1], device=words.device)[None]
            words = words.gather(1, torch.where(t < lengths[:, None], lengths[:, None] - 1 - t, t))
        x = self.embed(words)
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu().clamp_min(1), batch_first=True, enforce_sorted=False)
        _, state = self.rnn(packed)
        h = state[0] if isinstance(state, tuple) else state
        return h[-1]
