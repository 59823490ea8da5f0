"""CNN-GRU-FiLM (Perez et al. 2018) after ethanjperez/film (``vr/models/film_gen.py``, ``filmed_net.py``).

Generator: word embedding + one-way GRU, the state at the last word; one linear layer to
``blocks`` x (gamma, beta) of ``module_dim`` each, gamma = 1 + output. Network over the cached feature
map, with (x, y) coordinate maps in [-1, 1] appended to the stem, every block and the classifier input:
stem 3x3 conv -> ``module_dim``, BN, ReLU; each residual block: 1x1 conv + ReLU (r), 3x3 conv, BN
without affine, FiLM (gamma * . + beta), ReLU, + r; classifier: 1x1 conv -> ``proj_dim``, BN, ReLU,
global max-pool, FC ``fc_dim`` + BN + ReLU, answers. Kaiming-uniform initialisation.
"""

from __future__ import annotations

import torch
from torch import nn

from nsman.models.components.baselines.question_rnn import QuestionRNN
from nsman.models.components.baselines.rn import coordinates


class FiLMedBlock(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.proj = nn.Conv2d(dim + 2, dim, 1)
        self.conv = nn.Conv2d(dim, dim, 3, padding=1)
        self.bn = nn.BatchNorm2d(dim, affine=False)

    def forward(self, x, coords, gamma, beta):
        r = torch.relu(self.proj(torch.cat([x, coords], 1)))
        y = self.bn(self.conv(r))
        y = torch.relu(gamma[:, :, None, None] * y + beta[:, :, None, None])
        return r + y


class FiLM(nn.Module):
    def __init__(self, n_words: int, n_answers: int, in_channels: int, grid=(15, 20), pool=None,
                 embed: int = 200, gru: int = 512, module_dim: int = 64, blocks: int = 4,
                 proj_dim: int = 256, fc_dim: int = 512):
        super().__init__()
        self.question = QuestionRNN(n_words, embed, gru, 1, "gru")
        self.film = nn.Linear(gru, blocks * 2 * module_dim)
        self.module_dim, self.n_blocks = module_dim, blocks
        self.pool = nn.AdaptiveAvgPool2d(tuple(pool)) if pool else nn.Identity()
        self.stem = nn.Sequential(nn.Conv2d(in_channels + 2, module_dim, 3, padding=1), nn.BatchNorm2d(module_dim),
                                  nn.ReLU(inplace=True))
        self.blocks = nn.ModuleList(FiLMedBlock(module_dim) for _ in range(blocks))
        self.cls_proj = nn.Sequential(nn.Conv2d(module_dim + 2, proj_dim, 1), nn.BatchNorm2d(proj_dim), nn.ReLU(inplace=True))
        self.cls_fc = nn.Sequential(nn.Linear(proj_dim, fc_dim), nn.BatchNorm1d(fc_dim), nn.ReLU(inplace=True),
                                    nn.Linear(fc_dim, n_answers))
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)) and m is not self.film:
                nn.init.kaiming_uniform_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def forward(self, feats: torch.Tensor, words: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        film = self.film(self.question(words, lengths)).view(-1, self.n_blocks, 2, self.module_dim)
        x = self.pool(feats)
        coords = coordinates(*x.shape[-2:], device=x.device)[None].expand(x.shape[0], -1, -1, -1)
        x = self.stem(torch.cat([x, coords], 1))
        for k, block in enumerate(self.blocks):
            x = block(x, coords, 1 + film[:, k, 0], film[:, k, 1])
        x = self.cls_proj(torch.cat([x, coords], 1)).amax((2, 3))
        return self.cls_fc(x)
