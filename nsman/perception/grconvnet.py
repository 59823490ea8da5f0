"""GR-ConvNet (Kumra et al., "Antipodal robotic grasping using generative residual convolutional
neural network", 2020): heightmap -> pixel-wise grasp quality, angle (as cos 2phi, sin 2phi) and width.

Encoder: 9x9 conv, two strided 4x4 convs; 5 residual blocks; decoder: two transposed convs and a
9x9 conv; four 2x2-conv heads. Input side must be a multiple of 4; outputs have the input's size.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class ResidualBlock(nn.Module):
    def __init__(self, c: int):
        super().__init__()
        self.conv1, self.bn1 = nn.Conv2d(c, c, 3, padding=1), nn.BatchNorm2d(c)
        self.conv2, self.bn2 = nn.Conv2d(c, c, 3, padding=1), nn.BatchNorm2d(c)

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        return x + self.bn2(self.conv2(y))


class GRConvNet(nn.Module):
    def __init__(self, in_channels: int = 1, channels: int = 32, n_res: int = 5, dropout: float = 0.1):
        super().__init__()
        c = channels
        self.enc = nn.Sequential(
            nn.Conv2d(in_channels, c, 9, padding=4), nn.BatchNorm2d(c), nn.ReLU(inplace=True),
            nn.Conv2d(c, 2 * c, 4, stride=2, padding=1), nn.BatchNorm2d(2 * c), nn.ReLU(inplace=True),
            nn.Conv2d(2 * c, 4 * c, 4, stride=2, padding=1), nn.BatchNorm2d(4 * c), nn.ReLU(inplace=True),
        )
        self.res = nn.Sequential(*[ResidualBlock(4 * c) for _ in range(n_res)])
        self.dec = nn.Sequential(
            nn.ConvTranspose2d(4 * c, 2 * c, 4, stride=2, padding=1), nn.BatchNorm2d(2 * c), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(2 * c, c, 4, stride=2, padding=1), nn.BatchNorm2d(c), nn.ReLU(inplace=True),
            nn.Conv2d(c, c, 9, padding=4), nn.BatchNorm2d(c), nn.ReLU(inplace=True),
        )
        self.drop = nn.Dropout(dropout)
        self.heads = nn.ModuleDict({k: nn.Conv2d(c, 1, 2, padding="same") for k in ("quality", "cos", "sin", "width")})

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        if x.shape[-1] % 4 or x.shape[-2] % 4:
            raise ValueError(f"GRConvNet: input size {tuple(x.shape[-2:])} must be a multiple of 4")
        y = self.drop(self.dec(self.res(self.enc(x))))
        return {k: h(y).squeeze(1) for k, h in self.heads.items()}

    @staticmethod
    def decode(out: dict[str, torch.Tensor], blur: float = 1.0):
        """-> per map: best cell (row, col), angle phi in [0, pi) of the (col, row) plane, width (normalised), quality."""
        q = torch.sigmoid(out["quality"])
        if blur > 0:
            import torchvision.transforms.functional as TF

            q = TF.gaussian_blur(q[:, None], kernel_size=5, sigma=blur)[:, 0]
        B, H, W = q.shape
        flat = q.reshape(B, -1).argmax(1)
        r, c = flat // W, flat % W
        idx = torch.arange(B)
        phi = 0.5 * torch.atan2(out["sin"][idx, r, c], out["cos"][idx, r, c])
        return r, c, torch.remainder(phi, torch.pi), out["width"][idx, r, c], q[idx, r, c]
