"""``python scripts/benchmark.py features [--n 256] [--batch 64] [--threads 1] [--encoders a,b]``:
visual-encoder throughput (crops per second), fp32 and bf16 autocast, on random crops at each
encoder's default crop size. resnet50 runs with random weights when its ImageNet weights are not
available (same speed)."""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from nsman.perception.encoders import WeightsError, make_encoder


def _encoder(name: str, bf16: bool):
    try:
        return make_encoder(name, bf16=bf16), "imagenet" if name != "cnn" else "random"
    except WeightsError:
        return make_encoder(name, bf16=bf16, pretrained=False), "random (no weights offline)"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py features", description=__doc__)
    ap.add_argument("--n", type=int, default=256, help="crops per measurement")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--encoders", default="efficientnet_lite0,resnet50,cnn")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    rng = np.random.default_rng(0)
    print(f"| encoder | weights | crop | dim | fp32 crops/s | bf16 crops/s | speed-up |  (threads={a.threads}, batch={a.batch}, n={a.n})")
    print("|---|---|---|---|---|---|---|")
    for name in a.encoders.split(","):
        rates = {}
        for bf16 in (False, True):
            enc, weights = _encoder(name, bf16)
            crops = rng.integers(0, 256, (a.n, enc.crop_size, enc.crop_size, 3), dtype=np.uint8)
            enc.encode(crops[: a.batch], a.batch)  # warm-up
            t = time.perf_counter()
            enc.encode(crops, a.batch)
            rates[bf16] = a.n / (time.perf_counter() - t)
        print(f"| {name} | {weights} | {enc.crop_size} | {enc.dim} | {rates[False]:.0f} | {rates[True]:.0f} | {rates[True] / rates[False]:.1f}x |")
    return 0
