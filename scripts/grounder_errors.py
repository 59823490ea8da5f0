"""Where do ground-truth programs fail on the NeuralBackend? Error attribution for the concept grounders.

    python scripts/grounder_errors.py --ckpt /tmp/grck/grounders.ckpt [--dataset data/mini] [--split val]
                                      [--segmentation depth] [--examples 3]
    python scripts/grounder_errors.py --skip-neural [--encoder efficientnet_lite0] [--segmentation depth]
        (only the symbolic ceilings on the detections of 1.: no checkpoint needed)

Runs every ground-truth program of the split on the SymbolicBackend (ground-truth scene graph) and on
the NeuralBackend (cached detections) with traces, and reports:

1. Oracle ceilings on the detections: the SymbolicBackend on a scene made of the cached detections
   (matched ones carry their ground-truth labels, unmatched ones carry none) with (a) ground-truth boxes
   for matched detections, (b) the estimated boxes (what F^R sees through zeta), and hybrids of the
   neural attribute grounders with ground-truth relations and vice versa.
2. For each wrong neural answer, the FIRST step whose output differs from the symbolic trace, by
   primitive kind (``filter_color``, ``relate[left]``, ``locate[front]``, ``hyper_relate[closer]``,
   ``unique``, ...), split into *detection* (the step's outputs agree once restricted to detected,
   matched objects: a missed or spurious detection) and *grounding* (anything else).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from nsman.checkpoint import exit_on_input_error, load_module
from nsman.data.features import UNMATCHED_ID0, detection_scene, feature_cache_path, load_feature_cache
from nsman.dsl.answers import answers_match
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.dsl.primitives import Type
from nsman.models.lit_grounders import LitGrounders
from nsman.models.neural_backend import NeuralBackend
from nsman.scene.dataset import load_scenes, questions_path, read_jsonl
from nsman.scene.graph import SceneGraph, SceneObject


def oracle_scene(gt: SceneGraph, feats, boxes: str = "gt") -> SceneGraph:
    """The detections as a labelled scene: matched ones take their object's labels (and box when
    ``boxes == 'gt'``), unmatched ones are unlabelled with their estimated box."""
    objs = []
    for j, (oid, box) in enumerate(zip(feats.object_ids.tolist(), feats.boxes.tolist())):
        if oid >= 0 and oid in gt.index_of:
            o = gt.objects[gt.index_of[oid]]
            objs.append(SceneObject(o.id, o.instance, o.category, o.color, o.material,
                                    o.box if boxes == "gt" else tuple(box)))
        else:
            objs.append(SceneObject(UNMATCHED_ID0 + j, "?", "?", "?", "?", tuple(box)))
    return SceneGraph(objects=tuple(objs), scene_id=gt.scene_id)


class Hybrid:
    """Attributes from one backend, spatial primitives from another (both over the same object rows)."""

    name = "hybrid"

    def __init__(self, attr_backend, attr_scenes, spatial_backend, spatial_scenes):
        self.a, self.s, self.a_scenes, self.s_scenes = attr_backend, spatial_backend, attr_scenes, spatial_scenes

    def bind(self, scene, program=None):
        ga = self.a.bind(self.a_scenes[scene.scene_id], program)
        gs = self.s.bind(self.s_scenes[scene.scene_id], program)
        return _HybridGrounding(ga, gs)


class _HybridGrounding:
    def __init__(self, ga, gs):
        self.ga, self.gs, self.n = ga, gs, ga.n

    def filter(self, *a):
        return self.ga.filter(*a)

    def query(self, *a):
        return self.ga.query(*a)

    def same(self, *a):
        return self.ga.same(*a)

    def resolve_relation(self, w):
        return self.gs.resolve_relation(w)

    def relate(self, *a):
        return self.gs.relate(*a)

    def locate_scores(self, *a):
        return self.gs.locate_scores(*a)

    def hyper_relate(self, *a):
        return self.gs.hyper_relate(*a)


def step_kind(step) -> str:
    n = step.name
    if n in ("relate", "locate", "hyper_relate"):
        return f"{n}[{step.arg}]"
    return n


def _restrict(v, typ, detected: set[int]):
    if typ is Type.OBJSET:
        return frozenset(i for i in v if i in detected)
    return v


def first_divergence(sym, neu, detected: set[int]):
    """(step index, 'detection' | 'grounding') of the first step whose outputs differ once restricted to
    the detected (matched) objects, or of the neural failure; a failure or a wrong answer after steps
    that differed only in missed / spurious detections counts as detection (None: no step differs)."""
    touched = None
    for i, ts in enumerate(sym.trace):
        if i >= len(neu.trace):  # the neural run failed at step i
            return (touched, "detection") if touched is not None else (i, "grounding")
        vs, vn, typ = ts.output, neu.trace[i].output, ts.type
        if vs == vn:
            continue
        if _restrict(vs, typ, detected) == _restrict(vn, typ, detected):
            touched = i if touched is None else touched
            continue
        if typ is Type.OBJ and (vs not in detected or vn not in detected):
            return i, "detection"
        if typ is not Type.OBJSET and touched is not None:  # a count / answer over missed or spurious objects
            return touched, "detection"
        return i, "grounding"
    return (touched, "detection") if touched is not None else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", default=None)
    ap.add_argument("--skip-neural", action="store_true",
                    help="only the symbolic rows (detection / estimated-box ceilings); no --ckpt needed")
    ap.add_argument("--dataset", default="data/mini")
    ap.add_argument("--split", default="val")
    ap.add_argument("--encoder", default=None)
    ap.add_argument("--segmentation", default=None)
    ap.add_argument("--filter-rule", default="rivals", choices=NeuralBackend.FILTER_RULES)
    ap.add_argument("--examples", type=int, default=0, help="print this many wrong traces per top kind")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.skip_neural:
        module, enc, seg = None, args.encoder or "efficientnet_lite0", args.segmentation or "depth"
    elif not args.ckpt:
        ap.error("--ckpt is required unless --skip-neural")
    else:
        module = load_module(args.ckpt, expect=LitGrounders, make="--ckpt names the grounders stage's checkpoint")
        enc, seg = module.feature_source(args.encoder, args.segmentation)
    ds = Path(args.dataset)
    cache = load_feature_cache(feature_cache_path(ds, enc, seg, args.split))
    questions = read_jsonl(questions_path(ds, args.split))
    gts = load_scenes(ds, args.split, cache.scenes)
    det = {sid: detection_scene(f) for sid, f in cache.scenes.items()}
    or_gt = {sid: oracle_scene(gts[sid], f, "gt") for sid, f in cache.scenes.items()}
    or_est = {sid: oracle_scene(gts[sid], f, "est") for sid, f in cache.scenes.items()}
    sym = SymbolicBackend()
    if args.skip_neural:
        rows = {
            "symbolic on detections, gt boxes (detection ceiling)": (sym, or_gt),
            "symbolic on detections, estimated boxes": (sym, or_est),
        }
        acc = {k: Counter() for k in rows}
        for q in questions:
            sid = q["scene_id"]
            if sid not in cache.scenes:
                continue
            key = "REF" if q["task"] in ("ref", "grasp") else "VQA"
            for name, (b, scenes) in rows.items():
                r = execute(q["program"], scenes[sid], b, trace=False)
                acc[name][key] += answers_match(r.answer_json(), q["answer"])
                acc[name]["n_" + key] += 1
        n_det = sum(len(f.object_ids) for f in cache.scenes.values())
        n_matched = sum(int((f.object_ids >= 0).sum()) for f in cache.scenes.values())
        print(f"## Symbolic ceilings: {ds.name}/{args.split}, {enc}-{seg} features ({n_det} detections, "
              f"{n_det - n_matched} unmatched)\n")
        print("| backend | REF | VQA | All |\n|---|---|---|---|")
        for name, c in acc.items():
            n = c["n_REF"] + c["n_VQA"]
            print(f"| {name} | {100 * c['REF'] / max(1, c['n_REF']):.1f} | {100 * c['VQA'] / max(1, c['n_VQA']):.1f} | "
                  f"{100 * (c['REF'] + c['VQA']) / max(1, n):.1f} |")
        return
    neural = NeuralBackend(module.model, cache.scenes, filter_rule=args.filter_rule)
    rows = {
        "neural": (neural, det),
        "neural, margin filter + floor": (NeuralBackend(module.model, cache.scenes, filter_rule="margin"), det),
        "symbolic on detections, gt boxes (detection ceiling)": (sym, or_gt),
        "symbolic on detections, estimated boxes": (sym, or_est),
        "neural attributes + gt-box relations": (Hybrid(neural, det, sym, or_gt), det),
        "gt attributes + neural relations": (Hybrid(sym, or_gt, neural, det), det),
        "gt attributes + estimated-box relations": (Hybrid(sym, or_gt, sym, or_est), det),
    }
    acc = {k: Counter() for k in rows}
    div = Counter()
    cause = Counter()
    fam_wrong = Counter()
    examples: dict[str, list] = {}
    for q in questions:
        sid = q["scene_id"]
        if sid not in cache.scenes:
            continue
        ref = q["task"] in ("ref", "grasp")
        for name, (b, scenes) in rows.items():
            r = execute(q["program"], scenes[sid], b, trace=False)
            ok = answers_match(r.answer_json(), q["answer"])
            acc[name]["REF" if ref else "VQA"] += ok
            acc[name]["n_REF" if ref else "n_VQA"] += 1
        rs = execute(q["program"], gts[sid], sym)
        rn = execute(q["program"], det[sid], neural)
        if answers_match(rn.answer_json(), q["answer"]):
            continue
        fam_wrong[q["family"]] += 1
        detected = {int(i) for i in cache.scenes[sid].object_ids.tolist() if i >= 0}
        d = first_divergence(rs, rn, detected)
        if d is None:
            div["(no diverging step)"] += 1
            continue
        i, c = d
        kind = step_kind(rs.program.steps[i])
        div[kind] += 1
        cause[c] += 1
        div[f"{kind} ({c})"] += 0
        cause[f"{c}:{kind}"] += 1
        if c == "grounding":
            examples.setdefault(kind, []).append((q, rs, rn, i))

    print(f"## Grounder error attribution: {ds.name}/{args.split}, {enc}-{seg} features, {args.ckpt}\n")
    print("| backend | REF | VQA | All |\n|---|---|---|---|")
    for name, c in acc.items():
        n = c["n_REF"] + c["n_VQA"]
        print(f"| {name} | {100 * c['REF'] / max(1, c['n_REF']):.1f} | {100 * c['VQA'] / max(1, c['n_VQA']):.1f} | "
              f"{100 * (c['REF'] + c['VQA']) / max(1, n):.1f} |")
    n_wrong = sum(fam_wrong.values())
    print(f"\n{n_wrong} wrong neural answers of {sum(acc['neural'][k] for k in ('n_REF', 'n_VQA'))}; "
          f"first diverging step: detection {cause['detection']}, grounding {cause['grounding']}\n")
    print("| first diverging step | grounding | detection | total |\n|---|---|---|---|")
    kinds = [k for k, _ in div.most_common() if "(" not in k or k == "(no diverging step)"]
    for k in kinds:
        print(f"| {k} | {cause['grounding:' + k]} | {cause['detection:' + k]} | {div[k]} |")
    print("\n| family | wrong |\n|---|---|")
    for f, n in fam_wrong.most_common():
        print(f"| {f} | {n} |")
    if args.examples:
        for kind, _ in Counter({k: len(v) for k, v in examples.items()}).most_common(6):
            print(f"\n### {kind}")
            for q, rs, rn, i in examples[kind][: args.examples]:
                print(f"\n{q['id']} {q['question']}\n  {q['program']}\n  gold {q['answer']}  step {i}")
                print("  symbolic:", rs.trace[i].output if i < len(rs.trace) else rs.failure)
                print("  neural:  ", rn.trace[i].output if i < len(rn.trace) else rn.failure)
                if i < len(rs.trace) and rs.trace[i].raw_inputs:
                    print("  input:   ", rs.trace[i].inputs)


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    with exit_on_input_error():  # a missing / wrong checkpoint, feature cache or question file: one line, exit 2
        main()
