"""CNN-LSTM-RN (Santoro et al. 2017) in the CLEVR-from-pixels setting of mesnico/RelationNetworks-CLEVR.

Objects: the cells of the feature map after a trainable 1x1 conv stem (C -> ``object_dim``, BN, ReLU),
average-pooled to ``pool`` cells, each with its (x, y) coordinates in [-1, 1]. For every ordered pair
of objects (self-pairs included) g sees [o_i; o_j; q] (q: the LSTM's final state); the pair outputs are
summed and f maps the sum to the answers (its last hidden layer with dropout 0.5).

g's first layer is linear, so W [o_i; o_j; q] = W_i o_i + W_j o_j + W_q q is computed per object and
broadcast over the pairs (the same function, N^2 / N times fewer multiplications in that layer).
"""

from __future__ import annotations

import torch
from torch import nn

from nsman.models.components.baselines.mlp import mlp
from nsman.models.components.baselines.question_rnn import QuestionRNN


def coordinates(h: int, w: int, device=None) -> torch.Tensor:
    """(2, h, w) x and y of every cell in [-1, 1]."""
    ys = torch.linspace(-1, 1, h, device=device)[:, None].expand(h, w)
    xs = torch.linspace(-1, 1, w, device=device)[None, :].expand(h, w)
    return torch.stack([xs, ys])


class RN(nn.Module):
    def __init__(self, n_words: int, n_answers: int, in_channels: int, grid=(15, 20), pool=(5, 5),
                 object_dim: int = 24, embed: int = 32, hidden: int = 128, g=(256, 256, 256, 256),
                 f=(256, 256), dropout: float = 0.5, reverse_question: bool = True):
        super().__init__()
        self.question = QuestionRNN(n_words, embed, hidden, 1, "lstm", reverse=reverse_question)
        self.stem = nn.Sequential(nn.Conv2d(in_channels, object_dim, 1), nn.BatchNorm2d(object_dim), nn.ReLU(inplace=True))
        self.pool = nn.AdaptiveAvgPool2d(tuple(pool)) if pool else nn.Identity()
        d = object_dim + 2
        self.g_i, self.g_j = nn.Linear(d, g[0]), nn.Linear(d, g[0], bias=False)
        self.g_q = nn.Linear(hidden, g[0], bias=False)
        self.g_rest = nn.Sequential(nn.ReLU(inplace=True), *(list(mlp(list(g)))), nn.ReLU(inplace=True))
        self.f = mlp([g[-1], *f, n_answers], dropout=dropout, last_dropout=True)

    def forward(self, feats: torch.Tensor, words: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        q = self.question(words, lengths)
        x = self.pool(self.stem(feats))
        b, _, h, w = x.shape
        x = torch.cat([x, coordinates(h, w, x.device)[None].expand(b, -1, -1, -1)], 1).flatten(2).transpose(1, 2)  # (B, N, d)
        pre = self.g_i(x)[:, :, None] + self.g_j(x)[:, None, :] + self.g_q(q)[:, None, None]  # (B, N, N, g0)
        pairs = self.g_rest(pre)
        return self.f(pairs.sum((1, 2)))
