"""CNN-LSTM-SAN (Yang et al. 2016) as clevr-iep's CNN+LSTM+SA baseline (``iep/models/baselines.py``).

Over a cached feature map (B, C, h, w): v = 1x1 conv C -> D; an LSTM encodes the question into u (D).
Each of ``hops`` attention hops: h = tanh(1x1conv(v) + W u) in R^A per cell, p = softmax over cells of
a 1x1 conv A -> 1, u <- u + sum_cells p v. A ReLU MLP maps u to the answers (no BN, no dropout).
"""

from __future__ import annotations

import torch
from torch import nn

from nsman.models.components.baselines.mlp import mlp
from nsman.models.components.baselines.question_rnn import QuestionRNN


class SAN(nn.Module):
    def __init__(self, n_words: int, n_answers: int, in_channels: int, grid=(15, 20), embed: int = 300,
                 hidden: int = 128, rnn_layers: int = 1, attention: int = 128, hops: int = 2,
                 classifier=(1024,)):
        super().__init__()
        self.question = QuestionRNN(n_words, embed, hidden, rnn_layers, "lstm")
        self.image_proj = nn.Conv2d(in_channels, hidden, 1)
        self.hops = nn.ModuleList(nn.ModuleDict({
            "v": nn.Conv2d(hidden, attention, 1), "u": nn.Linear(hidden, attention), "p": nn.Conv2d(attention, 1, 1),
        }) for _ in range(hops))
        self.classifier = mlp([hidden, *classifier, n_answers])
        self.last_attention: torch.Tensor | None = None

    def forward(self, feats: torch.Tensor, words: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        u = self.question(words, lengths)
        v = self.image_proj(feats)  # (B, D, h, w)
        maps = []
        for hop in self.hops:
            h = torch.tanh(hop["v"](v) + hop["u"](u)[:, :, None, None])
            p = hop["p"](h).flatten(1).softmax(-1)  # (B, h*w)
            u = u + torch.einsum("bn,bdn->bd", p, v.flatten(2))
            maps.append(p.view(-1, *v.shape[-2:]))
        self.last_attention = torch.stack(maps, 1).detach()
        return self.classifier(u)
