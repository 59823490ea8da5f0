"""Benchmark of the whole model on new scenes: ``python scripts/benchmark.py end_to_end [--data mini]
[--split val] [--scenes 20] [--queries 10] [--threads 1]``.

Each scene is perceived anew from its RGB-D (``rgb.png``, ``depth.png``, the camera of meta.json;
never the feature cache): ``SceneEncoder.encode`` (depth segmentation, masked crops through the
frozen CNN, analytic grasps), then its questions are answered one at a time with ``NSMAN.answer`` on
the perceived scene (tagger -> seq2seq beam -> binder -> NeuralBackend execution, execution-guided
over the beam). The model and the encoder config are the ones the robot and ``scripts/interact.py``
use for a freshly perceived scene (:func:`nsman.robot.trials.load_model`), with the parser eval
decodes with (``reinforce.ckpt``) and eval's beam (``configs/task/vqa.yaml`` ``n_best``).

Two modes: ``scene + 1 query`` (a new scene for every query: latency of perception + the answer) and
``scene + Q queries`` (``--queries`` per perceived scene: latency of each answer, queries/s with the
perception spread over them). Accuracy: answers vs gold, detection ids mapped to ground-truth ids by
the feature extractor's mask matching (IoU >= 0.5; scoring only, outside the timed calls). Where the
time goes: perf_counter around the segmenter, the CNN and the grasper inside ``encode`` and around
``parse_batch`` / ``run`` inside ``answer`` (wrappers on the instances; the calls are unchanged).
Checkpoints: ``--ckpt-dir`` (default ``checkpoints/<data>``: tagger.ckpt, grounders.ckpt) and
``--parser-ckpt`` (default ``<ckpt-dir>/reinforce.ckpt``).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import torch

from benchmarks.inference import _percentiles
from nsman.checkpoint import MissingInput


class _Timed:
    """``fn`` with its wall time added to ``acc[key]`` per call."""

    def __init__(self, fn, acc: dict[str, float], key: str):
        self.fn, self.acc, self.key = fn, acc, key

    def __call__(self, *a, **kw):
        t = time.perf_counter()
        try:
            return self.fn(*a, **kw)
        finally:
            self.acc[self.key] += time.perf_counter() - t

    def __getattr__(self, name):  # the wrapped callable's attributes (e.g. DepthSegmenter.accepts_points)
        if name == "fn":  # (not set yet: no recursion)
            raise AttributeError(name)
        return getattr(self.fn, name)


class _TimedEncoder:
    """A visual encoder whose ``encode`` is timed; every other attribute is the encoder's."""

    def __init__(self, enc, acc: dict[str, float]):
        self._enc = enc
        self.encode = _Timed(enc.encode, acc, "cnn")

    def __getattr__(self, name):
        return getattr(self._enc, name)


def _to_gt(answer: Any, kind: str, ids: dict[int, int]) -> Any:
    """A perceived-scene answer with detection ids replaced by the matched ground-truth ids."""
    def one(i):
        return ids.get(int(i), -1 - int(i))  # an unmatched detection: never a ground-truth id

    if kind == "object":
        return sorted(one(i) for i in answer) if isinstance(answer, list) else one(answer)
    if kind == "action" and isinstance(answer, dict):
        return {**answer, "targets": [one(i) for i in answer.get("targets", [])]}
    return answer


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py end_to_end")
    ap.add_argument("--data", default="mini")
    ap.add_argument("--data-dir", default=None, help="dataset directory (default data/<data>)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--scenes", type=int, default=20, help="scenes perceived per mode")
    ap.add_argument("--queries", type=int, default=10, help="queries per perceived scene (second mode)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--ckpt-dir", default=None, help="tagger.ckpt + grounders.ckpt (default checkpoints/<data>)")
    ap.add_argument("--parser-ckpt", default=None, help="default <ckpt-dir>/reinforce.ckpt")
    ap.add_argument("--n-best", type=int, default=None, help="beam width (default: configs/task/vqa.yaml, as eval)")
    ap.add_argument("--prior-gate", type=float, default=None,
                    help="the program prior's gate (default: the checkpoint's; 1: every beam consulted)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    from nsman.dsl.answers import answers_match
    from nsman.eval.vqa import eval_beam
    from nsman.perception.matching import gt_masks, match
    from nsman.perception.scene_encoder import SceneEncoder
    from nsman.robot.trials import load_model
    from nsman.scene.dataset import (
        camera_from_meta,
        load_meta,
        load_questions,
        load_scene,
        read_image,
        scene_dir,
        workspace_from_meta,
    )

    root = Path(args.data_dir or Path("data") / args.data)
    ck = Path(args.ckpt_dir or Path("checkpoints") / args.data)
    parser_ckpt = Path(args.parser_ckpt or ck / "reinforce.ckpt")
    n_best = args.n_best or eval_beam()
    try:
        model, enc_cfg, _ = load_model(ck, n_best=n_best, parser=parser_ckpt)
        if args.prior_gate is not None:
            model.parser.set_prior(gate=args.prior_gate)
        meta = load_meta(root)
        records = load_questions(root, args.split)
    except (MissingInput, ValueError) as e:
        print(f"error: {e}")
        return 2
    by_scene: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        by_scene[r["scene_id"]].append(r)
    sids = sorted(by_scene)[: args.scenes]
    if not sids:
        print(f"error: no questions in {root}/questions/{args.split}.jsonl")
        return 2
    camera = camera_from_meta(meta)
    encoder = SceneEncoder(enc_cfg, workspace=workspace_from_meta(meta))
    acc: dict[str, float] = defaultdict(float)
    encoder.segmenter = _Timed(encoder.segmenter, acc, "segmentation")
    if encoder.encoder is not None:
        encoder.encoder = _TimedEncoder(encoder.encoder, acc)
    encoder.grasper = _Timed(encoder.grasper, acc, "grasps")
    model.parse_batch = _Timed(model.parse_batch, acc, "parse")  # what answer() calls, on the instance
    model.run = _Timed(model.run, acc, "execute")

    inputs = {}  # images read once, outside the timed region (perception from RGB-D, not PNG decoding)
    for sid in sids:
        d = scene_dir(root, args.split, sid)
        gt = load_scene(d / "scene.json")
        inputs[sid] = (read_image(d / "rgb.png", "rgb"), read_image(d / "depth.png", "depth"),
                       read_image(d / "mask.png", "mask"), gt.ids)

    def perceive(sid: str):
        rgb, depth, _, _ = inputs[sid]
        return encoder.encode(rgb, depth, camera, scene_id=sid)

    def gt_ids_of(sid: str, perceived) -> dict[int, int]:
        _, _, mask, ids = inputs[sid]
        obj_ids, _, _ = match(perceived.masks, gt_masks(mask, ids), ids)  # as the feature extractor matches
        return {o.id: int(g) for o, g in zip(perceived.objects, obj_ids) if g >= 0}

    for sid in sids[:2]:  # warm-up
        model.answer(perceive(sid), by_scene[sid][0]["question"])
    acc.clear()

    print(f"end-to-end benchmark: {len(sids)} {args.data}/{args.split} scenes perceived from RGB-D "
          f"({enc_cfg['segmentation']['name']} segmentation, {enc_cfg['encoder']['name']}"
          f"{' bf16' if enc_cfg['encoder'].get('bf16') else ''}, {enc_cfg['grasp']['name']} grasps), "
          f"NSMAN.answer (parser {parser_ckpt.name}, beam {n_best}, NeuralBackend), {args.threads} thread(s)")
    print("| mode | queries | queries/s | p50 ms | p95 ms | latency of | perception p50 / p95 ms | accuracy | answered |")
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|")
    breakdowns = []
    for mode, q in (("scene + 1 query", 1), (f"scene + {args.queries} quer{'y' if args.queries == 1 else 'ies'}", args.queries)):
        acc.clear()
        lat, percep, n, right, answered = [], [], 0, 0, 0
        t0 = time.perf_counter()
        for sid in sids:
            t1 = time.perf_counter()
            perceived = perceive(sid)
            tp = time.perf_counter() - t1
            percep.append(tp)
            results = []
            for rec in by_scene[sid][:q]:
                t2 = time.perf_counter()
                results.append((model.answer(perceived, rec["question"]), rec))
                lat.append(time.perf_counter() - t2 + (tp if q == 1 else 0.0))
            t_scored = time.perf_counter()  # scoring: not part of the figures
            ids = gt_ids_of(sid, perceived)
            for result, rec in results:
                n += 1
                answered += result.ok
                right += result.ok and answers_match(_to_gt(result.answer, result.kind, ids), rec["answer"])
            t0 += time.perf_counter() - t_scored  # the clock of queries/s leaves it out
        dt = time.perf_counter() - t0
        p50, p95 = _percentiles(lat)
        pp50, pp95 = _percentiles(percep)
        what = "scene + query" if q == 1 else "one query"
        print(f"| {mode} | {n} | {n / dt:,.1f} | {p50:.1f} | {p95:.1f} | {what} | {pp50:.1f} / {pp95:.1f} | "
              f"{right / n:.1%} | {answered / n:.1%} |")
        total = sum(percep)
        other = total - acc["segmentation"] - acc["cnn"] - acc["grasps"]
        breakdowns.append(
            f"{mode}: {dt:.2f} s = perception {total:.2f} s (segmentation {acc['segmentation']:.2f}, CNN "
            f"{acc['cnn']:.2f}, grasps {acc['grasps']:.2f}, boxes/heightmaps/crops {other:.2f}) + parse "
            f"{acc['parse']:.2f} s + execute {acc['execute']:.2f} s ({1e3 * acc['parse'] / n:.1f} + "
            f"{1e3 * acc['execute'] / n:.1f} ms per query)")
    print("\nwhere the time goes:")
    for line in breakdowns:
        print(f"  {line}")
    return 0
