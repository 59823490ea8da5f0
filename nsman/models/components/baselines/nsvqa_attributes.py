"""NS-VQA's scene parser, attribute part: per-object classifiers over a detection's frozen features.

Input: the detection's visual feature (the same feature cache the NS-MAN grounders read) and its
estimated normalised 3-D box; a shared ReLU MLP, then one linear head per attribute (instance,
category, colour, material). NS-VQA's own attribute net is a ResNet-34 over the masked object and the
image (and its detector supplies colour / material / shape); docs/baselines.md says what differs.
"""

from __future__ import annotations

import torch
from torch import nn


class AttributeNet(nn.Module):
    def __init__(self, in_dim: int, classes: dict[str, int], hidden: int = 256, dropout: float = 0.1):
        super().__init__()
        self.trunk = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Dropout(dropout),
                                   nn.Linear(hidden, hidden), nn.ReLU(inplace=True))
        self.heads = nn.ModuleDict({a: nn.Linear(hidden, n) for a, n in classes.items()})

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        h = self.trunk(x)
        return {a: head(h) for a, head in self.heads.items()}
