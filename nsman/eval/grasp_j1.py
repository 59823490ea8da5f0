"""Table 9 on SynHOTS (``python scripts/reproduce.py table=9 data=mini``): J@1 of the referred object's grasp.

The paper's Table 9 scores, on OCID-VLG, whether the top-1 grasp a method proposes for the object a
sentence refers to is a good grasp of that object. The SynHOTS analogue here, per REF-column question
(ref + grasp questions, the question set of Tables 7 / 8) of a split:

1. the model grounds the question on the split's cached detections (NS-MAN: the full pipeline of
   :mod:`nsman.eval.vqa`, the inference path of Table 8; NS-VQA: its predictor of
   :mod:`nsman.eval.baselines` on the same detections);
2. the grasp is our perception's top-1 grasp of the detection it names: the ``grasps`` the feature
   cache stores per detection (the SceneEncoder's grasp backend at extraction, recorded in the cache's
   ``meta["grasp"]``; analytic for mini), in the robot-base frame (x, y, phi, width, quality);
3. it counts (J@1) when the grounding names the detection matched to the gold object *and* that grasp
   matches a ground-truth grasp annotation of the gold object (scene.json ``grasp``, read as
   :func:`nsman.perception.grasping.annotated_grasp` reads it for GR-ConvNet's training data): angle within
   :data:`ANGLE_THRESHOLD_DEG` (mod 180) and rectangle Jaccard index > :data:`IOU_THRESHOLD` (the Cornell /
   OCID-Grasp criterion). A wrong referred object is a miss.

The "GT object" row takes the grasp of the detection matched to the gold object whatever the model says
(perception's grasp quality alone; an undetected gold object is a miss). A question whose gold object has
no feasible annotation (none, or quality 0: the planner found no grasp of the whole object) is left out of
every row's J@1 and counted in ``no_gt_grasp``.

Rectangles lie in the table plane: :data:`JAW_M` across the closing direction, the grasp's opening width
along it; their intersection is exact (convex polygons, :func:`nsman.perception.grasping.rectangle_iou`).

Caveat: scene.json's annotation is :func:`nsman.world.grasp.plan_topdown` on the object's full simulated
surface, and the mini cache's grasps are the same planner on the detection's visible depth points, so
the GT-object row measures how far partial, noisy depth moves the planner's answer, not an independent
grasp detector as on OCID-VLG.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from nsman.dsl.answers import answers_match
from nsman.eval.question_types import column_of
from nsman.perception.grasping import annotated_grasp, grasp_rectangle, rectangle_iou
from nsman.world.grasp import GripperSpec

# The rectangle's side across the closing direction (m). OCID-Grasp / Cornell rectangles have a jaw
# extent; our grasps are (centre, phi, opening width) only, so every rectangle (predicted and ground
# truth) gets the Panda finger pad's extent along the jaw, the planner's own pad width (2 cm).
JAW_M = GripperSpec().pad_width
IOU_THRESHOLD = 0.25  # Jaccard index must exceed this
ANGLE_THRESHOLD_DEG = 30.0  # |phi_pred - phi_gt| (mod 180 degrees) must be under this

GraspKey = tuple[str, int]  # (scene id, ground-truth object id)


# -- the criterion ----------------------------------------------------------------------------------

def angle_difference_deg(phi_a: float, phi_b: float) -> float:
    """Angle between two closing directions (radians in), mod 180 degrees: in [0, 90]."""
    d = (phi_a - phi_b) % math.pi
    return math.degrees(min(d, math.pi - d))


def rectangle_of(grasp: Sequence[float], jaw: float = JAW_M) -> np.ndarray:
    """Corners (4, 2) in the table plane of a grasp (x, y, phi, width, ...): ``width`` along phi, ``jaw`` across."""
    return grasp_rectangle(float(grasp[0]), float(grasp[1]), float(grasp[2]), max(float(grasp[3]), 0.0), jaw)


def grasp_iou(pred: Sequence[float], gt: Sequence[float], jaw: float = JAW_M) -> float:
    """Jaccard index of two grasps' rectangles (0 when either is degenerate)."""
    return rectangle_iou(rectangle_of(pred, jaw), rectangle_of(gt, jaw))


def grasp_correct(pred: Sequence[float], gt: Sequence[float], jaw: float = JAW_M) -> bool:
    """Rectangle criterion: angle within 30 degrees (mod 180) and IoU > 0.25."""
    return (angle_difference_deg(float(pred[2]), float(gt[2])) < ANGLE_THRESHOLD_DEG
            and grasp_iou(pred, gt, jaw) > IOU_THRESHOLD)


def j1_correct(pred: Sequence[float] | None, gts: Sequence[Sequence[float]], jaw: float = JAW_M) -> bool:
    """J@1: the top-1 predicted grasp matches any ground-truth grasp (None: no grasp, a miss)."""
    return pred is not None and any(grasp_correct(pred, g, jaw) for g in gts)


# -- questions, annotations, perceived grasps ---------------------------------------------------------

def ref_records(records: Sequence[dict]) -> list[dict]:
    """The REF-column records (ref + grasp questions), in order."""
    return [r for r in records if column_of(r["task"]) == "REF"]


def gold_object(answer: Any) -> int:
    """The referred object's id: a ref answer's id, a grasp action's single target."""
    if isinstance(answer, dict):
        targets = answer.get("targets") or []
        if len(targets) != 1:
            raise ValueError(f"a REF answer with {len(targets)} targets ({answer!r}); expected one object")
        return int(targets[0])
    return int(answer)


def gt_grasps(scenes: Mapping[str, Any], camera) -> dict[GraspKey, list[np.ndarray]]:
    """(scene id, object id) -> the object's feasible ground-truth grasps (x, y, phi_world, width, quality)
    from its scene graph; an object without a feasible annotation gets an empty list."""
    out: dict[GraspKey, list[np.ndarray]] = {}
    for sid, g in scenes.items():
        for o in g.objects:
            ann = annotated_grasp(camera, o)
            out[(sid, int(o.id))] = [] if ann is None or ann[4] <= 0 else [ann]
    return out


def perceived_grasps(features: Mapping[str, Any]) -> dict[GraspKey, np.ndarray]:
    """(scene id, matched ground-truth id) -> the top-1 grasp perception gave that detection (the feature
    cache's ``grasps``); unmatched detections (id -1) are left out. A cache without grasps is a ValueError."""
    out: dict[GraspKey, np.ndarray] = {}
    for sid, f in features.items():
        if f.grasps is None:
            raise ValueError(f"scene {sid}: the feature cache holds no grasps (extracted with grasp=none?)")
        for i, oid in enumerate(f.object_ids.tolist()):
            if oid >= 0:
                out[(sid, int(oid))] = f.grasps[i].numpy().astype(np.float64)
    return out


# -- scoring -------------------------------------------------------------------------------------------

def score(records: Sequence[dict], grounded: Mapping[str, Sequence[bool]], perceived: Mapping[GraspKey, np.ndarray],
          annotations: Mapping[GraspKey, Sequence[np.ndarray]], jaw: float = JAW_M) -> dict[str, Any]:
    """J@1 per row over REF ``records``: ``grounded[name][i]`` says whether that model named the gold object
    of record i; the row "GT object" (always there) is the matched detection's grasp alone.
    -> {"n_ref", "n" (with a feasible GT grasp), "no_gt_grasp", "gold_undetected", "perceived_infeasible" (of n:
    the gold detection's grasp has quality 0), "rows": {name: {"j1", "hits", "grounded"}}} (j1 in %, None when n
    is 0; ``grounded``: questions of n the model grounded right and whose gold object was detected)."""
    for name, flags in grounded.items():
        if len(flags) != len(records):
            raise ValueError(f"{name}: {len(flags)} grounding flags for {len(records)} records")
    names = [*grounded, "GT object"]
    hits = dict.fromkeys(names, 0)
    right = dict.fromkeys(names, 0)
    n = no_gt = undetected = infeasible = 0
    for i, rec in enumerate(records):
        key = (rec["scene_id"], gold_object(rec["answer"]))
        gts = annotations.get(key, [])
        if not gts:
            no_gt += 1
            continue
        n += 1
        pred = perceived.get(key)
        undetected += pred is None
        infeasible += pred is not None and float(pred[4]) <= 0
        ok = j1_correct(pred, gts, jaw)
        for name in names:
            g = True if name == "GT object" else bool(grounded[name][i])
            right[name] += g and pred is not None
            hits[name] += g and ok
    return {"n_ref": len(records), "n": n, "no_gt_grasp": no_gt, "gold_undetected": undetected,
            "perceived_infeasible": infeasible,
            "rows": {k: {"j1": 100.0 * hits[k] / n if n else None, "hits": hits[k], "grounded": right[k]} for k in names}}


# -- the models ----------------------------------------------------------------------------------------

def nsman_grounding(cfg, records: list[dict]) -> tuple[list[bool], Mapping[str, Any], dict]:
    """NS-MAN's full pipeline (:func:`nsman.eval.vqa.build_model`, execution-guided as in Table 8) on
    ``records``: (correct per record, the feature cache's scenes it ran on, a description)."""
    from nsman.eval.parser import run_parsed
    from nsman.eval.vqa import build_model

    model, feats_name = build_model(cfg, cfg.split)
    parsed = model.parse_batch([r["words"] for r in records])
    correct, failed = run_parsed(model, records, parsed)
    t = cfg.task
    return correct, model.features, {"features": feats_name, "failed": failed,
                                     "checkpoint": f"{t.tagger_ckpt} + {t.parser_ckpt} + {t.grounders_ckpt}"}


def nsvqa_grounding(cfg, records: list[dict]) -> tuple[list[bool], Mapping[str, Any], dict]:
    """NS-VQA (``model=nsvqa_reinforce``): its parsed programs on its scene parser's graphs of the cached
    detections (the first row of :class:`nsman.models.lit_nsvqa_parser.NSVQAPredictor`)."""
    from hydra.utils import get_class

    from nsman.data.features import feature_cache_path, load_feature_cache

    predictor = get_class(cfg.model._target_).vqa_predictor(cfg)
    name, checkpoint, answers, _ = next(iter(predictor.rows(records, cfg.split)))
    enc, seg = predictor.scene_module.feature_source()
    cache = load_feature_cache(feature_cache_path(cfg.paths.dataset_dir, enc, seg, cfg.split))
    correct = [a is not None and answers_match(a, r["answer"]) for a, r in zip(answers, records)]
    return correct, cache.scenes, {"features": f"{enc}-{seg}", "checkpoint": checkpoint,
                                   "failed": sum(a is None for a in answers)}


JAW_SENSITIVITY_M = (0.01, 0.04)  # the GT-object row is also scored with these jaws (how much JAW_M decides)
MODELS = ("nsman", "nsvqa")
ROW_NAME = {"nsman": "NS-MAN", "nsvqa": "NS-VQA"}


def run(make_cfg: Callable[..., Any], dataset_dir, splits: Sequence[str] = ("val", "gen_test"),
        n_questions: int | None = None, models: Sequence[str] = MODELS,
        log: Callable[[str], None] = print) -> dict[str, Any]:
    """Per split: the REF records of the split's first ``n_questions`` question records, each model's grounding
    (``models``: nsman, nsvqa) and J@1 by :func:`score`, with the "GT object" row on the first model's detections.
    ``make_cfg(split, *overrides)`` composes ``eval.yaml`` (the evaluation configs of Table 8).
    -> {"splits": {split: score + "models" (per row: features, checkpoint, failed, grounding_acc over every REF
    question, as Table 8 counts it), "gt_object_jaw_sensitivity", "seconds"}, the criterion's constants}."""
    from nsman.scene.dataset import camera_from_meta, load_meta, load_questions, load_scenes

    unknown = sorted(set(models) - set(MODELS))
    if unknown or not models:
        raise ValueError(f"models: {', '.join(unknown) or 'none given'}; expected some of {', '.join(MODELS)}")
    grounders = {"nsman": (nsman_grounding, ("task=vqa",)), "nsvqa": (nsvqa_grounding, ("task=vqa", "model=nsvqa_reinforce"))}
    camera = camera_from_meta(load_meta(dataset_dir))
    out: dict[str, Any] = {"splits": {}, "jaw_m": JAW_M, "iou_threshold": IOU_THRESHOLD,
                           "angle_threshold_deg": ANGLE_THRESHOLD_DEG}
    for split in splits:
        t0 = time.perf_counter()
        records = ref_records(load_questions(dataset_dir, split)[:n_questions])
        annotations = gt_grasps(load_scenes(dataset_dir, split, {r["scene_id"] for r in records}), camera)
        res: dict[str, Any] = {"rows": {}, "models": {}}
        gt_perceived = None
        for m in [m for m in MODELS if m in models]:
            name = ROW_NAME[m]
            log(f"table 9 / {split}: {name} on {len(records)} REF questions")
            fn, overrides = grounders[m]
            correct, feats, info = fn(make_cfg(split, *overrides), records)
            perceived = perceived_grasps(feats)
            s = score(records, {name: correct}, perceived, annotations)
            res["rows"][name] = s["rows"][name]
            info["grounding_acc"] = 100.0 * sum(correct) / len(records) if records else None
            res["models"][name] = info
            if gt_perceived is None:
                gt_perceived, gt_info = perceived, info
                res.update({k: v for k, v in s.items() if k != "rows"})
                res["rows"]["GT object"] = s["rows"]["GT object"]
                res["models"]["GT object"] = {"features": info["features"], "checkpoint": "-"}
            elif info["features"] != gt_info["features"]:
                info["note"] = f"its own detections ({info['features']}); the GT object row is on {gt_info['features']}"
        res["rows"] = {k: res["rows"][k] for k in [*(ROW_NAME[m] for m in MODELS if m in models), "GT object"]}
        res["gt_object_jaw_sensitivity"] = {str(j): score(records, {}, gt_perceived, annotations, jaw=j)["rows"]["GT object"]["j1"]
                                            for j in JAW_SENSITIVITY_M}
        res["seconds"] = round(time.perf_counter() - t0, 1)
        out["splits"][split] = res
        log(f"table 9 / {split}: done in {res['seconds']:.0f} s")
    return out
