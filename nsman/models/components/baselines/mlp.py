"""A plain MLP (Linear + ReLU [+ BatchNorm] [+ Dropout]) for the baselines' heads."""

from __future__ import annotations

from torch import nn


def mlp(dims, batchnorm: bool = False, dropout: float = 0.0, last_dropout: bool = False) -> nn.Sequential:
    """Linear layers dims[0] -> dims[1] -> ... -> dims[-1], ReLU between (none after the last)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(dims) - 2:
            if batchnorm:
                layers.append(nn.BatchNorm1d(b))
            layers.append(nn.ReLU(inplace=True))
            if dropout and (last_dropout and i == len(dims) - 3 or not last_dropout):
                layers.append(nn.Dropout(dropout))
    return nn.Sequential(*layers)
