"""Robot trials as in the paper (Tables 5 and 6): four splits, failure attribution, tables, videos.

A trial: sample a layout of the split's scene kind (distractors sharing an attribute in every
scene), settle it, write an instruction of the split's query kind on the ground-truth scene
(:mod:`nsman.questions.manipulation`), perceive the scene from the robot's own RGB-D render with the
SceneEncoder, run ``model.answer(perceived, text)`` (NSMAN: parse -> program -> execution on the
perceived scene), execute the resulting ActionRequest with the skills, and check the outcome
physically (:mod:`nsman.robot.checks`).

Failure attribution (:func:`attribute`), in pipeline order, from the executor's trace, the ground-truth
scene graph and physics:

- ``reasoning``: no program, or the predicted program run on the ground-truth scene graph with the
  symbolic backend does not give the gold action (the program is wrong whatever perception does);
- ``perception``: the program is right, but execution on the perceived scene failed (a Failure in
  the trace: an empty / ambiguous ``unique`` ...) or its target detections are not the gold objects
  (detections matched to ground truth by mask IoU; a missed object has no detection);
- ``grasping``: the right objects were targeted but the physical check failed (not lifted / held,
  relation not holding in the settled scene, object not in the container, IK unreachable).

Ground truth is read only here, for scoring; the controller sees the perceived scene alone.
"""

from __future__ import annotations

import json
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nsman.dsl.answers import target_of
from nsman.dsl.program import canonical_program
from nsman.questions import manipulation as ins
from nsman.robot import checks
from nsman.robot.env import robot_layout
from nsman.robot.skills import SkillOutcome, Skills, placement

SPLITS = (("simple", "scattered"), ("simple", "crowded"), ("complex", "scattered"), ("complex", "crowded"))
TASKS = ("grasp", "pick_and_place", "sort")
ENCODER_CFG = {  # as scripts/extract_features.py made the grounders' training features
    "segmentation": {"name": "depth"},
    "encoder": {"name": "efficientnet_lite0", "bf16": True},
    "grasp": {"name": "analytic"},
    "heightmap": {"cell": 0.004, "crop": 48},
}


@dataclass
class TrialRecord:
    task: str
    query: str
    scene: str
    trial: int
    scene_id: str
    text: str = ""
    gold_program: str = ""
    program: str | None = None
    parse_ok: bool = False  # predicted program == gold program (exact, up to argument wording)
    program_ok: bool = False  # predicted program gives the gold action on the GT scene graph
    grounding_ok: bool = False  # ... and on the perceived scene it targets the gold objects
    physical_ok: bool = False
    outcome: str = "skipped"  # success | reasoning | perception | grasping | skipped
    reason: str = ""
    n_objects: int = 0
    n_detections: int = 0
    seconds: float = 0.0
    sim_seconds: float = 0.0
    phases: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------------------------
# attribution (pure: testable on hand-made cases)


def detection_to_gt(perceived, gt_mask: np.ndarray, gt_ids, iou: float = 0.3) -> dict[int, int]:
    """Perceived id -> ground-truth id (mask IoU >= iou, one-to-one, greedy by IoU)."""
    pairs = []
    for i, m in enumerate(perceived.masks):
        for g in gt_ids:
            gm = gt_mask == g
            inter = int((m & gm).sum())
            if inter:
                pairs.append((inter / int((m | gm).sum()), perceived.objects[i].id, int(g)))
    out, used = {}, set()
    for v, pid, g in sorted(pairs, reverse=True):
        if v < iou or pid in out or g in used:
            continue
        out[pid] = g
        used.add(g)
    return out


def attribute(gold: dict, program_action: dict | None, perceived_action: dict | None, det_to_gt: dict[int, int],
              physical_ok: bool | None, execution_failure: str | None = None) -> tuple[str, str]:
    """(outcome, reason). ``program_action``: the predicted program's action on the GT scene graph
    (None: no program / it failed there); ``perceived_action``: its action on the perceived scene (ids
    of detections; None when execution failed, with ``execution_failure`` saying why)."""
    if program_action is None or target_of(program_action) != target_of(gold):
        return "reasoning", f"program gives {program_action} on the ground-truth scene, gold {gold}"
    if perceived_action is None:
        return "perception", f"execution on the perceived scene failed: {execution_failure}"
    mapped = {**perceived_action, "targets": [det_to_gt.get(t, -1) for t in perceived_action["targets"]]}
    if target_of(mapped) != target_of(gold):
        return "perception", f"targets detections {perceived_action['targets']} = ground truth {mapped['targets']}, gold {gold['targets']}"
    if not physical_ok:
        return "grasping", "the physical check failed"
    return "success", ""


# ----------------------------------------------------------------------------------------------
# one trial


class TrialRunner:
    """Runs trials of one task. ``model``: an NSMAN (``answer(scene, text)``). ``oracle``: None (the
    full system), ``"parse"`` (the gold program executed by the model on the perceived scene:
    perception + control) or ``"grounding"`` (the gold action given to the robot on the detections
    matched to its targets, no model: segmentation + grasp synthesis + control only)."""

    def __init__(self, model, task: str, world=None, encoder=None, seed: int = 0, oracle: str | None = None,
                 video: Callable | None = None, encoder_cfg: dict | None = None, grasp_select: str = "clearance"):
        from nsman.perception.scene_encoder import SceneEncoder
        from nsman.robot.world import RobotWorld

        if task not in TASKS:
            raise ValueError(f"task: {task!r} is not one of {', '.join(TASKS)}")
        if oracle not in (None, "parse", "grounding"):
            raise ValueError(f"oracle: {oracle!r} is not one of None, parse, grounding")
        from nsman.robot.skills import GRASP_SELECT

        if grasp_select not in GRASP_SELECT:
            raise ValueError(f"grasp: {grasp_select!r} is not one of {', '.join(GRASP_SELECT)}")
        if model is None and oracle != "grounding":
            raise ValueError("a model is needed unless oracle='grounding'")
        self.model, self.task, self.seed, self.oracle = model, task, seed, oracle
        base = encoder_cfg or ENCODER_CFG
        self.encoder_cfg = base if oracle != "grounding" else {**base, "encoder": {"name": "none"}}
        self.world = world or RobotWorld()
        self.encoder = encoder or SceneEncoder(self.encoder_cfg, workspace=self.world.workspace)
        self.video = video
        self.grasp_select = grasp_select  # Skills: clearance-ranked candidates with retries, or the single perceived grasp
        self._engine = None

    def instruction(self, scene, rng: random.Random, query: str):
        if self.task == "grasp":
            if self._engine is None:
                from nsman.questions.engine import QuestionEngine

                self._engine = QuestionEngine(balancer=ins._NoBalance())
            return ins.grasp_instruction(scene, rng, query, self._engine)
        if self.task == "pick_and_place":
            return ins.pick_and_place_instruction(scene, rng, query, feasible=lambda a, b, r: placement(
                scene, a, b, r) is not None and _reachable_pick(scene, a))
        return ins.sort_instruction(scene, rng, query)

    def run(self, query: str, scene_kind: str, k: int) -> TrialRecord:
        from nsman.dsl.backends.symbolic import SymbolicBackend
        from nsman.dsl.executor import execute

        t0 = time.time()
        code = {"simple": 0, "complex": 1}[query] * 2 + {"scattered": 0, "crowded": 1}[scene_kind]
        sid = f"robot_{self.task}_{query}_{scene_kind}_{k:04d}"
        w = self.world
        instr = None
        for attempt in range(20):  # a scene with a valid instruction of this kind
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, code, k, attempt, TASKS.index(self.task)]))
            layout = robot_layout(rng, scene_kind, w, sid)
            gt = w.render(layout)
            from nsman.world.dataset import on_table

            if not on_table(gt.scene, w.workspace):
                continue
            instr = self.instruction(gt.scene, random.Random(int(rng.integers(1 << 31))), query)
            if instr is not None:
                break
        rec = TrialRecord(self.task, query, scene_kind, k, sid, n_objects=len(gt.scene))
        if instr is None:
            rec.reason = "no valid instruction in 20 scenes"
            return rec
        rec.text, rec.gold_program = instr.text, instr.program
        # perception from the robot's own view
        rgb, depth = w.observe()
        perceived = self.encoder.encode(rgb, depth, w.camera, scene_id=sid)
        rec.n_detections = len(perceived)
        d2g = detection_to_gt(perceived, gt.mask, gt.scene.ids)
        # language -> program -> execution on the perceived scene (the one NSMAN call)
        if self.oracle == "grounding":
            from nsman.dsl.executor import ActionRequest

            g2d = {g: d for d, g in d2g.items()}
            program, trace_steps = instr.program, []
            missing = [t for t in instr.action["targets"] if t not in g2d]
            failure = f"no detection of ground-truth object(s) {missing}" if missing else None
            action = None if missing else ActionRequest(instr.action["action"], tuple(g2d[t] for t in instr.action["targets"]),
                                                        instr.action["relation"])
        elif self.oracle == "parse":
            out, _graph, err = self.model.execute(_program(instr.program), perceived)
            program = instr.program
            failure = err or (None if out is None or out.ok else str(out.failure))
            action = out.answer if out is not None and out.ok else None
            trace_steps = [] if out is None else out.trace
        else:
            r = self.model.answer(perceived, instr.text)
            program = None if r.program is None else str(r.program)
            failure = r.message if not r.ok else None
            action = r.action
            trace_steps = r.trace
        rec.program = program
        rec.parse_ok = program is not None and canonical_program(program) == canonical_program(instr.program)
        if self.video is not None:
            self.video.still(rgb, instr.text, program, "perceive (robot RGB-D) + parse", n=8)
        prog_action = None
        if program is not None:
            g = execute(program, gt.scene, SymbolicBackend.default(), trace=False)
            prog_action = g.answer_json() if g.ok else None
        rec.program_ok = prog_action is not None and target_of(prog_action) == target_of(instr.action)
        perceived_action = None
        if action is not None and getattr(action, "action", None) == instr.action["action"]:
            perceived_action = action.to_json()
        elif action is not None:
            failure = f"not a {instr.action['action']} action: {action}"
        physical_ok = None
        outcome, reason = attribute(instr.action, prog_action, perceived_action, d2g, None, failure)
        if outcome == "grasping":  # the right targets: run the robot and judge physics
            physical_ok, why, phases, sim = self.execute(action, perceived, gt.scene, instr, program, trace_steps, depth)
            rec.phases, rec.sim_seconds = phases, sim
            outcome, reason = attribute(instr.action, prog_action, perceived_action, d2g, physical_ok, failure)
            if not physical_ok:
                reason = why
        elif perceived_action is not None and self.video is not None:
            # a wrong target is still executed on video (what the robot would do)
            self.execute(action, perceived, gt.scene, instr, program, trace_steps, depth)
        rec.grounding_ok = outcome in ("success", "grasping")
        rec.physical_ok = bool(physical_ok)
        rec.outcome, rec.reason = outcome, reason
        rec.seconds = time.time() - t0
        return rec

    def execute(self, action, perceived, gt_scene, instr, program, trace_steps, depth=None) -> tuple[bool, str, list[str], float]:
        """Run the action with the skills (``depth``: the robot's view the scene was perceived from)."""
        from nsman.robot.control import ArmController, MotionError

        w = self.world
        c = ArmController(w)
        sk = Skills(c, grasp_select=self.grasp_select)
        if depth is not None:
            sk.look(depth, w.camera)
        gold = instr.action
        names = {o.id: o.instance for o in gt_scene.objects}
        monitor = None
        if self.task == "grasp":
            monitor = checks.LiftMonitor(w, names[gold["targets"][0]])
        hooks = []
        if monitor is not None:
            hooks.append(monitor.sample)
        if self.video is not None:
            hooks.append(lambda: self.video(w, sk, instr, program))
        c.on_step = (lambda: [h() for h in hooks]) if hooks else None
        try:
            sk.to_work_pose()
            if action.action == "grasp":
                out = sk.grasp(perceived, action.targets[0], hold=checks.HOLD + 0.2)
            elif action.action == "pick_and_place":
                out = sk.pick_and_place(perceived, action.targets[0], action.targets[1], action.relation)
            else:
                out = sk.sort(perceived, list(action.targets))
        except MotionError as e:
            out = SkillOutcome(False, "reach", str(e))
        if self.task == "grasp":
            held = monitor.held_for(c.period)
            ok = held >= checks.HOLD
            lifted = 100 * max(monitor.samples or [0])
            why = "" if ok else f"{out.stage}: {out.message or f'lifted {lifted:.1f} cm, held {held:.1f} s'}"
        elif self.task == "pick_and_place":
            c.open()
            checks.settle(w, 0.5)
            S = checks.measure(w, gt_scene)
            a, b = gold["targets"]
            ok = bool(out.ok and checks.relation_holds(S, a, b, gold["relation"]))
            why = "" if ok else (f"{out.stage}: {out.message}" if not out.ok else f"relation {gold['relation']} does not hold after placing")
        else:
            checks.settle(w, 0.5)
            inside = checks.in_container(w, [names[t] for t in gold["targets"]])
            ok = all(inside)
            why = "" if ok else f"{out.stage}: {out.message} ({sum(inside)}/{len(inside)} in the container)"
        return ok, why, sk.log, c.sim_time


def _reachable_pick(scene, oid: int) -> bool:
    o = scene.objects[scene.index_of[oid]]
    return o.grasp is not None and o.grasp.quality > 0


def _program(text: str):
    from nsman.dsl.program import parse_program

    return parse_program(text)


# ----------------------------------------------------------------------------------------------
# tables


def pct(n: int, d: int) -> str:
    return f"{100.0 * n / d:.1f}" if d else "-"


def split_counts(records: list[TrialRecord]) -> list[dict[str, Any]]:
    """Per split of :data:`SPLITS` and in total (query ``"total"``): the trials (skipped ones left out)
    and their outcomes: ``trials``, ``failures``, ``perception``, ``reasoning``, ``grasping``,
    ``parsed`` (exact program), ``success``. Tables 5 and 6 are both counted here."""
    done = [r for r in records if r.outcome != "skipped"]
    out = []
    for q, s in (*SPLITS, ("total", "")):
        rs = done if q == "total" else [r for r in done if r.query == q and r.scene == s]
        c = {k: sum(r.outcome == k for r in rs) for k in ("perception", "reasoning", "grasping", "success")}
        out.append({"query": q, "scene": s, "trials": len(rs), "failures": len(rs) - c["success"], **c,
                    "parsed": sum(r.parse_ok for r in rs)})
    return out


def table5(records: list[TrialRecord]) -> str:
    rows = ["| query | scene | #Trials | #Fail. | #Perc.Fail. | #Reas.Fail. | #Gr.Fail. |", "|---|---|---|---|---|---|---|"]
    for c in split_counts(records):
        n = c["trials"]
        q = "**total**" if c["query"] == "total" else c["query"]
        rows.append(f"| {q} | {c['scene']} | {n} | " + " | ".join(
            f"{c[k]} ({pct(c[k], n)}%)" for k in ("failures", "perception", "reasoning", "grasping")) + " |")
    return "\n".join(rows)


def table6(records: list[TrialRecord], task: str) -> str:
    rows = [f"| query | scene | #Trials | {task} Pars.Acc | {task} Succ.Rate |", "|---|---|---|---|---|"]
    for c in split_counts(records):
        q = "**total**" if c["query"] == "total" else c["query"]
        rows.append(f"| {q} | {c['scene']} | {c['trials']} | {pct(c['parsed'], c['trials'])} | "
                    f"{pct(c['success'], c['trials'])} |")
    return "\n".join(rows)


def failure_causes(records: list[TrialRecord], top: int = 8) -> list[tuple[str, int]]:
    from collections import Counter

    c = Counter()
    for r in records:
        if r.outcome not in ("success", "skipped"):
            key = r.reason.split(":")[0][:60]
            c[f"{r.outcome}: {key}"] += 1
    return c.most_common(top)


def write_outputs(records: list[TrialRecord], task: str, out_dir: str | Path, meta: dict[str, Any],
                  kept: list[TrialRecord] = ()) -> dict[str, str]:
    """``<out_dir>/table5_grasp.md`` / ``table6_<task>.md`` (the table of ``records``) and ``.jsonl``
    (``records`` and then ``kept``: recorded trials of a longer run that this table leaves out)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = table5(records) if task == "grasp" else table6(records, task)
    name = records_name(task)
    n = len([r for r in records if r.outcome != "skipped"])
    secs = [r.seconds for r in records if r.outcome != "skipped"]
    head = (f"# {'Table 5' if task == 'grasp' else 'Table 6'}: {task} trials ({n} trials, "
            f"{np.mean(secs) if secs else 0:.1f} s per trial)\n\n" + "\n".join(f"- {k}: {v}" for k, v in meta.items()) + "\n\n")
    causes = "\n\nMain failure causes:\n\n" + "\n".join(f"- {k}: {v}" for k, v in failure_causes(records))
    md = out / f"{name}.md"
    md.write_text(head + table + causes + "\n")
    js = out / f"{name}.jsonl"
    js.write_text("".join(json.dumps(asdict(r)) + "\n" for r in (*records, *kept)))
    return {"table": str(md), "records": str(js)}


def records_name(task: str) -> str:
    """The file stem of a task's outputs: ``table5_grasp`` or ``table6_<task>``."""
    return "table5_grasp" if task == "grasp" else f"table6_{task}"


def read_records(path: str | Path) -> list[TrialRecord]:
    """The trials recorded in a ``.jsonl`` that :func:`write_outputs` wrote (fields it no longer has are dropped)."""
    from dataclasses import fields

    keys = {f.name for f in fields(TrialRecord)}
    return [TrialRecord(**{k: v for k, v in json.loads(line).items() if k in keys})
            for line in Path(path).read_text().splitlines() if line.strip()]


def trial_order(n: int) -> list[tuple[tuple[str, str], int]]:
    """The ``n`` trials as ((query, scene), k), round-robin over the four splits (so a run cut short
    stays balanced); the first ``n`` of a longer run are the same trials."""
    per = [n // 4 + (1 if j < n % 4 else 0) for j in range(4)]
    return [(SPLITS[j], k) for k in range(max(per, default=0)) for j in range(4) if k < per[j]]


def run_trials(task: str, n: int, ckpt_dir: str | Path, out_dir: str | Path, *, parser: str | None = None,
               oracle: str | None = None, seed: int = 0, grasp_select: str = "clearance", resume: bool = False,
               video: str | None = None, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run ``n`` trials of ``task`` (:func:`trial_order`) and write ``<out_dir>/<records_name>.md`` /
    ``.jsonl`` after every trial (``scripts/robot_trials.py``, ``scripts/reproduce.py table=5|6``).
    ``resume``: keep the trials already recorded there and run only the missing ones (recorded trials
    beyond ``n`` stay in the ``.jsonl`` but not in the table). ``video``: also record the first trial
    run as a GIF at that path (``""``: ``docs/media/robot_<task>.gif``).
    Returns {records (the table's, in trial order), paths, meta, parser (the checkpoint used)}."""
    model, enc_cfg, parser_ckpt = (None, None, None)
    if oracle != "grounding":
        model, enc_cfg, parser_ckpt = load_model(ckpt_dir, parser=parser)
    from nsman.robot.video import VideoRecorder

    recorder = VideoRecorder() if video is not None else None
    runner = TrialRunner(model, task, seed=seed, oracle=oracle, video=recorder, encoder_cfg=enc_cfg,
                         grasp_select=grasp_select)
    order = trial_order(n)
    keys = [(q, s, k) for (q, s), k in order]
    recorded: dict[tuple, TrialRecord] = {}
    path = Path(out_dir) / f"{records_name(task)}.jsonl"
    if resume and path.is_file():
        recorded = {(r.query, r.scene, r.trial): r for r in read_records(path)}
        log(f"resume: {len(recorded)} trials from {path}")
    kept = [r for key, r in recorded.items() if key not in set(keys)]
    meta_base = {"task": task, "oracle": oracle or "none", "seed": str(seed), "checkpoints": str(ckpt_dir),
                 "parser": parser_ckpt, "grasp": grasp_select}
    t0 = time.time()
    done: dict[tuple, TrialRecord] = {}
    for key in keys:
        if key in recorded:
            done[key] = recorded[key]
            continue
        r = runner.run(*key)
        done[key] = r
        table = [done[k] for k in keys if k in done]
        write_outputs(table, task, out_dir, {**meta_base, "trials run": len(table), "state": "running"}, kept)
        log(f"[{len(done)}/{n}] {key[0]}/{key[1]} #{key[2]}: {r.outcome:<10} {r.seconds:5.1f} s  {r.text}"
            + (f"\n      program: {r.program}\n      gold:    {r.gold_program}\n      why: {r.reason}"
               if r.outcome != "success" else ""))
        if recorder is not None and runner.video is not None:
            gif = Path(video or f"docs/media/robot_{task}.gif")
            recorder.save(gif)
            log(f"video: {gif} ({len(recorder.frames)} frames)")
            runner.video = None
    records = [done[k] for k in keys]
    ran = [r for r in records if r.outcome != "skipped"]
    meta = {**meta_base, "trials run": len(ran), "skipped (no valid instruction)": len(records) - len(ran),
            "wall time": f"{time.time() - t0:.0f} s", "machine": "CPU, MuJoCo software EGL"}
    paths = write_outputs(records, task, out_dir, meta, kept)
    return {"records": records, "paths": paths, "meta": meta, "parser": parser_ckpt}


# ----------------------------------------------------------------------------------------------
# the trained model


def load_model(ckpt_dir: str | Path, n_best: int = 4, parser: str | Path | None = None):
    """NSMAN from a checkpoint folder (tagger, grounders and a parser: ``parser`` if given, else the
    first of parser_manip / reinforce / parser that exists: the manipulation fine-tune is the robot's
    parser), with the SceneEncoder config the grounders' features were extracted with.
    Returns (model, encoder_cfg, the parser checkpoint used)."""
    from nsman.checkpoint import MissingInput, default_parser_checkpoint, load_module
    from nsman.models.neural_backend import NeuralBackend
    from nsman.models.nsman import NSMAN
    from nsman.models.parser import Parser

    d = Path(ckpt_dir)
    need = {k: d / f"{k}.ckpt" for k in ("tagger", "grounders")}
    parser_ckpt = Path(parser) if parser else default_parser_checkpoint(d)
    for p in (*need.values(), parser_ckpt):
        if not p.is_file():
            raise MissingInput(f"{p}: missing; train the stages first (make demo writes checkpoints/mini/)")
    grounders = load_module(need["grounders"])
    encoder, segmentation = grounders.feature_source(None, None)
    lang = Parser.from_checkpoints(need["tagger"], parser_ckpt)
    backend = NeuralBackend(grounders.model, {}, use_floor=True, relax_unique=True)
    cfg = {**ENCODER_CFG, "segmentation": {"name": segmentation}, "encoder": {"name": encoder, "bf16": True}}
    return NSMAN(lang, backend, {}, n_best=n_best), cfg, str(parser_ckpt)
