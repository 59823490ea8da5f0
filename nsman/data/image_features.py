"""Whole-image CNN feature maps, cached per split: what the holistic VQA baselines (SAN, RN, FiLM) see.

One file per (dataset, encoder, split): ``data/<name>/features/image-<encoder>/<split>.pt`` holding
``maps`` (N, C, h, w) float16 and the scene id of every row. The encoder is a frozen ImageNet CNN cut
at stride 16 (the analogue of clevr-iep's ResNet-101 ``layer3``, 1024 x 14 x 14 at 224 px):

- ``efficientnet_lite0`` (offline default): the stem and the first 11 MBConv blocks, 112 channels; on
  the 320 x 240 mini images the grid is **15 x 20** (measured: ``python -m nsman.data.image_features``
  prints it);
- ``resnet50``: ``conv1 .. layer3``, 1024 channels, the same 15 x 20 grid (weights as in
  :func:`nsman.perception.encoders.build_resnet50`: a local ``.pth`` or torchvision's download).

Images are resized to ``image_size`` (height, width; default 240 x 320) so every split shares one
grid. :func:`ensure_image_features` extracts a missing cache, so a datamodule can build it on demand.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from nsman.checkpoint import InputError, atomic_torch_save, load_torch_file
from nsman.scene.dataset import read_image, scene_dirs

FORMAT_VERSION = 1
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class ImageFeatureError(InputError, ValueError):
    """An image feature cache is missing or malformed; the message names the file and field."""


class _LiteStride16(nn.Module):
    def __init__(self, net, n_blocks: int = 11):
        super().__init__()
        self.net, self.n_blocks = net, n_blocks

    def forward(self, x):
        net = self.net
        x = net._swish(net._bn0(net._conv_stem(x)))
        for block in list(net._blocks)[: self.n_blocks]:
            x = block(x, drop_connect_rate=0.0)
        return x


class _ResNetLayer3(nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        n = self.net
        x = n.maxpool(n.relu(n.bn1(n.conv1(x))))
        return n.layer3(n.layer2(n.layer1(x)))


class FeatureMapEncoder(nn.Module):
    """Frozen backbone: uint8 images (B, H, W, 3) -> (B, C, h, w) float32 feature maps."""

    def __init__(self, name: str, backbone: nn.Module, channels: int, image_size=(240, 320), bf16: bool = True):
        super().__init__()
        self.name, self.backbone, self.channels, self.bf16 = name, backbone, channels, bf16
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1))
        self.requires_grad_(False)
        self.eval()

    def train(self, mode: bool = True):  # frozen: BatchNorm statistics fixed
        return super().train(False)

    @torch.no_grad()
    def forward(self, images) -> torch.Tensor:
        x = torch.as_tensor(np.asarray(images)).permute(0, 3, 1, 2).float().div_(255.0)
        if tuple(x.shape[-2:]) != self.image_size:
            x = nn.functional.interpolate(x, size=self.image_size, mode="bilinear", align_corners=False, antialias=True)
        x = (x - self.mean) / self.std
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16 and x.device.type == "cpu"):
            y = self.backbone(x)
        return y.float()


def build_feature_map_encoder(name: str = "efficientnet_lite0", weights_path: str | None = None,
                              image_size=(240, 320), bf16: bool = True) -> FeatureMapEncoder:
    from nsman.perception.encoders import build_efficientnet_lite0, build_resnet50

    if name == "efficientnet_lite0":
        enc = build_efficientnet_lite0(weights_path=weights_path, bf16=bf16)
        return FeatureMapEncoder(name, _LiteStride16(enc.backbone.net), 112, image_size, bf16)
    if name == "resnet50":
        enc = build_resnet50(weights_path=weights_path, bf16=bf16)
        return FeatureMapEncoder(name, _ResNetLayer3(enc.backbone), 1024, image_size, bf16)
    raise ValueError(f"image encoder: unknown {name!r}; choose efficientnet_lite0 or resnet50")


def image_feature_path(dataset_dir: str | Path, encoder: str, split: str) -> Path:
    return Path(dataset_dir) / "features" / f"image-{encoder}" / f"{split}.pt"


@dataclass
class ImageFeatures:
    meta: dict[str, Any]
    scene_ids: list[str]
    maps: torch.Tensor  # (N, C, h, w) float16

    def __post_init__(self):
        self.row = {sid: i for i, sid in enumerate(self.scene_ids)}

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.maps.shape[1:])  # type: ignore[return-value]


def save_image_features(feats: ImageFeatures, path: str | Path) -> None:
    atomic_torch_save({"version": FORMAT_VERSION, "meta": feats.meta, "scene_ids": list(feats.scene_ids),
                       "maps": feats.maps.to(torch.float16)}, path)


def load_image_features(path: str | Path) -> ImageFeatures:
    path = Path(path)
    raw = load_torch_file(path, ImageFeatureError,
                          "no such image feature cache (python -m nsman.data.image_features data_dir=...)")
    if not isinstance(raw, dict) or raw.get("version") != FORMAT_VERSION:
        raise ImageFeatureError(f"{path}: version: expected {FORMAT_VERSION}")
    maps, ids = raw.get("maps"), raw.get("scene_ids")
    if not isinstance(maps, torch.Tensor) or maps.ndim != 4 or not isinstance(ids, list) or len(ids) != maps.shape[0]:
        raise ImageFeatureError(f"{path}: maps: expected (N, C, h, w) with one scene id per row")
    return ImageFeatures(dict(raw.get("meta") or {}), ids, maps)


def extract_image_features(dataset_dir: str | Path, split: str, encoder: FeatureMapEncoder, batch_size: int = 16,
                           limit: int | None = None) -> ImageFeatures:
    dirs = scene_dirs(dataset_dir, split, limit)
    ids, maps = [], []
    for i in range(0, len(dirs), batch_size):
        chunk = dirs[i:i + batch_size]
        imgs = [read_image(d / "rgb.png", "rgb") for d in chunk]
        if len({im.shape for im in imgs}) > 1:  # mixed sizes: resize one by one
            maps.extend(encoder(im[None])[0] for im in imgs)
        else:
            maps.extend(encoder(np.stack(imgs)))
        ids.extend(d.name for d in chunk)
    stacked = torch.stack(maps).to(torch.float16) if maps else torch.zeros(0, encoder.channels, 1, 1, dtype=torch.float16)
    meta = {"encoder": encoder.name, "channels": int(stacked.shape[1]), "grid": list(stacked.shape[2:]),
            "image_size": list(encoder.image_size), "split": split, "dataset": Path(dataset_dir).name}
    return ImageFeatures(meta, ids, stacked)


def ensure_image_features(dataset_dir: str | Path, encoder: str, splits, image_size=(240, 320),
                          weights_path: str | None = None, verbose: bool = True) -> dict[str, Path]:
    """The cache path of every split, extracting those that are missing (one encoder for all)."""
    out, enc = {}, None
    for split in splits:
        path = image_feature_path(dataset_dir, encoder, split)
        if not path.is_file():
            enc = enc or build_feature_map_encoder(encoder, weights_path, image_size)
            t0 = time.perf_counter()
            feats = extract_image_features(dataset_dir, split, enc)
            save_image_features(feats, path)
            if verbose:
                print(f"image features {split}: {len(feats.scene_ids)} scenes, {feats.meta['channels']} x "
                      f"{' x '.join(map(str, feats.meta['grid']))} -> {path} ({time.perf_counter() - t0:.1f} s)", flush=True)
        out[split] = path
    return out


def main(argv: list[str] | None = None) -> None:
    """``python -m nsman.data.image_features data/mini [encoder] [splits...]``: extract the caches."""
    import sys

    from nsman.checkpoint import exit_on_input_error

    args = list(sys.argv[1:] if argv is None else argv)
    torch.set_num_threads(1)
    dataset = args[0] if args else "data/mini"
    encoder = args[1] if len(args) > 1 else "efficientnet_lite0"
    splits = args[2:] or ["train", "val", "gen_test"]
    with exit_on_input_error():
        for split, path in ensure_image_features(dataset, encoder, splits).items():
            f = load_image_features(path)
            print(f"{split}: {len(f.scene_ids)} scenes, feature map {f.shape} (C, h, w) at {path}")


if __name__ == "__main__":
    main()
