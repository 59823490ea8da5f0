"""Manipulation skills on perceived scenes: grasp, pick_and_place[rel], sort.

Everything the controller is told comes from the robot's own RGB-D view through the
:class:`~nsman.perception.scene_encoder.PerceivedScene` (boxes, top-down grasps): no simulator pose
of an object reaches it. Heights are collision-aware: the transfer height clears the tallest
perceived object by ``clearance``, the pre-grasp pose stands ``approach`` above the target's top.

A skill returns a :class:`SkillOutcome` with the robot's own view of it (did the fingers stop on
something); whether the task physically succeeded is judged by :mod:`nsman.robot.checks` from the
simulator, by the trial, never by the skill.

Primitive sequence: pre-grasp -> descend -> close -> lift -> move -> (descend) place -> release -> retreat.
Grasp poses: the planner's candidates ranked by the clearance of their finger landing zones in the
robot's own depth image, with a pre-shaped opening (:mod:`nsman.robot.grasp_select`); a blocked
descent or an empty close backs off and tries the next candidate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nsman.robot import panda
from nsman.robot.control import ArmController, MotionError
from nsman.robot.grasp_select import MIN_TCP_Z

PLACE_GAP = 0.035  # m between a placed object's box and its reference's
EMPTY_GRIP = 0.004  # m: fingers closer than this hold nothing
REACH_TOL = 0.02  # m: the TCP this far from the grasp pose after descending was blocked
# (relation margin, clearance from other objects) of a placement, tried in order until a spot is free
PLACE_TIERS = ((PLACE_GAP, 0.02), (0.02, 0.015), (0.01, 0.01))


@dataclass(frozen=True)
class GraspPose:
    x: float
    y: float
    z: float
    phi: float
    width: float
    quality: float
    top: float  # perceived top of the object (m above the table)
    opening: float = 0.08  # pre-shaped opening between the fingers (m)
    clearance: float | None = None  # m from the fingertips to the highest obstacle under them (None: not checked)


@dataclass
class SkillOutcome:
    ok: bool
    stage: str = "done"  # where it stopped: perceive | plan | reach | grasp | place | done
    message: str = ""
    held: list[int] = field(default_factory=list)  # perceived ids the fingers closed on


def metric_boxes(scene) -> np.ndarray:
    """(N, 6) metric boxes (centre, size) of a scene graph's objects."""
    ws = scene.workspace
    out = np.zeros((len(scene.objects), 6))
    for i, o in enumerate(scene.objects):
        c, s = ws.metric_box(o.box)
        out[i, :3], out[i, 3:] = c, s
    return out


def grasp_pose(perceived, obj_id: int) -> GraspPose:
    """The perceived top-down grasp of detection ``obj_id`` as a 4-DoF TCP pose."""
    i = perceived.index_of[obj_id]
    o = perceived.objects[i]
    top = float(metric_boxes(perceived)[i, 2] + metric_boxes(perceived)[i, 5] / 2)
    if perceived.grasps is None:
        raise ValueError("the perceived scene has no grasps (SceneEncoder grasp=none)")
    x, y, phi, width, q = (float(v) for v in perceived.grasps[i])
    z = o.grasp.position[2] if o.grasp is not None and o.grasp.position is not None else max(top - 0.02, 0.004)
    return GraspPose(x, y, max(float(z), MIN_TCP_Z), phi, width, q, top)


GRASP_SELECT = ("clearance", "single")


class Skills:
    """``grasp_select``: ``clearance`` (default; needs :meth:`look`) ranks the planner's candidates by
    the clearance of their finger landing zones in the robot's own depth image, pre-shapes the
    opening, and tries up to ``attempts`` of them (a blocked descent or an empty close moves on to
    the next); ``single`` (or no view) takes the perceived scene's one grasp with the full opening."""

    def __init__(self, controller: ArmController, clearance: float = 0.08, approach: float = 0.08,
                 transfer_max: float = 0.32, grasp_select: str = "clearance", attempts: int = 3):
        if grasp_select not in GRASP_SELECT:
            raise ValueError(f"grasp_select: {grasp_select!r} is not one of {', '.join(GRASP_SELECT)}")
        self.c = controller
        self.clearance, self.approach, self.transfer_max = clearance, approach, transfer_max
        self.grasp_select, self.attempts = grasp_select, attempts
        self.phase = "idle"  # the motion primitive running now (videos, traces)
        self.log: list[str] = []  # phases in order
        self.attempt_log: list[str] = []  # per grasp attempt: how it ended
        self._obstacles = None
        self._view = None

    def look(self, depth, camera) -> None:
        """The robot's own depth image of the scene (as perceived): grasp candidates are checked against it."""
        self._view = (depth, camera)
        self._obstacles = None

    def obstacles(self, perceived, obj_id: int):
        """(the obstacle map, the same without the target's own points) around detection ``obj_id``
        from the view of :meth:`look` (None without one): the depth image's heights, the other
        detections' boxes filling what the camera does not see."""
        from nsman.robot.grasp_select import maps_for

        if self._view is None:
            return None
        key = (id(perceived), obj_id)
        if self._obstacles is None or self._obstacles[0] != key:
            others = np.delete(metric_boxes(perceived), perceived.index_of[obj_id], axis=0)
            self._obstacles = (key, maps_for(perceived, obj_id, *self._view, others))
        return self._obstacles[1]

    def grasp_candidates(self, perceived, obj_id: int) -> list[GraspPose]:
        """The grasps to try, in order, each with its pre-shaped opening (``GraspPose.opening``)."""
        maps = self.obstacles(perceived, obj_id) if self.grasp_select == "clearance" else None
        if maps is None:
            g = grasp_pose(perceived, obj_id)
            return [g] if g.quality > 0 else []
        from nsman.robot.grasp_select import rank_grasps, target_points

        full, others = maps
        ranked = rank_grasps(target_points(perceived, obj_id, full), full, others=others)
        return [GraspPose(r.x, r.y, r.z, r.phi, r.width, r.quality, r.top, r.opening, r.clearance) for r in ranked]

    @property
    def world(self):
        return self.c.world

    def _phase(self, name: str) -> None:
        self.phase = name
        self.log.append(name)

    # -- heights ----------------------------------------------------------------------------------
    def transfer_height(self, perceived, held_height: float = 0.0) -> float:
        tops = metric_boxes(perceived)
        top = float((tops[:, 2] + tops[:, 5] / 2).max()) if len(tops) else 0.0
        top = max(top, self.world.container.wall_height)
        return min(max(top + self.clearance + held_height, 0.18), self.transfer_max)

    # -- phases -----------------------------------------------------------------------------------
    def to_work_pose(self) -> None:
        """From the observe pose (arm out of view, behind) to the home pose above the base."""
        q = self.c.commanded()
        if abs(q[0] - panda.HOME[0]) > 0.3:
            fold = panda.HOME.copy()
            fold[0] = q[0]
            self.c.move_joints(fold, settle=0.2)
        self.c.move_joints(panda.HOME, settle=0.3)

    def to_observe_pose(self) -> None:
        q = self.c.commanded()
        fold = panda.HOME.copy()
        fold[0] = q[0]
        self.c.move_joints(fold, settle=0.1)
        fold[0] = panda.OBSERVE[0]
        self.c.move_joints(fold, settle=0.1)
        self.c.move_joints(panda.OBSERVE, settle=0.3)

    def pick(self, perceived, obj_id: int) -> SkillOutcome:
        """pre-grasp -> descend -> close -> lift to the transfer height; on a blocked descent or an
        empty close, back off and try the next grasp candidate (at most ``attempts``)."""
        try:
            cands = self.grasp_candidates(perceived, obj_id)
        except (KeyError, ValueError) as e:
            return SkillOutcome(False, "plan", f"no grasp for object {obj_id}: {e}")
        if not cands:
            return SkillOutcome(False, "plan", f"object {obj_id}: no feasible top-down grasp")
        h = self.transfer_height(perceived)
        tries = cands[: max(1, self.attempts)]
        for k, g in enumerate(tries):
            out = self._pick_once(perceived, obj_id, g, h, retreat=k + 1 < len(tries))
            self.attempt_log.append(f"{obj_id}: {out.stage} {out.message}".strip())
            if out.ok or out.stage not in ("reach", "grasp") or "IK" in out.message:
                break
        if not out.ok and k > 0:
            out.message += f" (attempt {k + 1} of {len(cands)} candidates)"
        return out

    def _pick_once(self, perceived, obj_id: int, g: GraspPose, h: float, retreat: bool) -> SkillOutcome:
        phi = self.c.best_phi(g.phi)
        pre = max(g.top + self.approach, g.z + 0.05)
        try:
            self._phase(f"pre-grasp {obj_id}")
            self.c.gripper(g.opening / 2)
            self.c.move_to((g.x, g.y, max(h, pre)), phi, settle=0.3)
            self.c.move_line((g.x, g.y, pre), phi, settle=0.2)
            self._phase(f"descend {obj_id}")
            self.c.move_line((g.x, g.y, g.z), phi, speed=0.1, settle=0.3)
        except MotionError as e:
            return SkillOutcome(False, "reach", str(e))
        err = float(np.linalg.norm(self.world.tcp_pos - np.array([g.x, g.y, g.z])))
        if err > REACH_TOL:
            if retreat:
                self._back_off(g, phi, pre)
            return SkillOutcome(False, "reach", f"the fingers did not reach the grasp pose of object {obj_id} "
                                                f"(off by {100 * err:.1f} cm: blocked)")
        self._phase(f"close {obj_id}")
        self.c.close()
        held = self.world.finger_opening > EMPTY_GRIP
        if not held and retreat:
            self.c.gripper(g.opening / 2)
            self._back_off(g, phi, pre)
            return SkillOutcome(False, "grasp", f"the fingers closed on nothing at object {obj_id}")
        try:
            self._phase(f"lift {obj_id}")
            self.c.move_line((g.x, g.y, h + g.z), phi, speed=0.15, settle=0.3)
        except MotionError as e:
            return SkillOutcome(False, "reach", str(e))
        if not held:
            return SkillOutcome(False, "grasp", f"the fingers closed on nothing at object {obj_id}")
        # the grasp point's offset from the perceived box centre: a placed object's centre goes to the spot
        B = metric_boxes(perceived)[perceived.index_of[obj_id]]
        self._held = (obj_id, g, phi, h, (g.x - B[0], g.y - B[1]))
        return SkillOutcome(True, "grasp", "", [obj_id])

    def _back_off(self, g: GraspPose, phi: float, pre: float) -> None:
        """Straight up to the pre-grasp height (after a blocked descent or an empty close)."""
        self._phase("back off")
        try:
            self.c.move_line((g.x, g.y, pre), phi, speed=0.15, settle=0.2)
        except MotionError:
            pass

    def place_at(self, x: float, y: float, surface_z: float = 0.0, drop: float = 0.01) -> SkillOutcome:
        """Carry the held object at the transfer height so that its centre comes over (x, y), and lower
        it onto ``surface_z``."""
        obj_id, g, phi, h, (ox, oy) = self._held
        x, y = x + ox, y + oy
        try:
            self._phase(f"move {obj_id}")
            self.c.move_to((x, y, h + g.z), phi, settle=0.3)
            self._phase(f"place {obj_id}")
            self.c.move_line((x, y, surface_z + g.z + drop), phi, speed=0.1, settle=0.3)
        except MotionError as e:
            return SkillOutcome(False, "place", str(e), [obj_id])
        self._phase(f"release {obj_id}")
        self.c.open()
        try:
            self._phase("retreat")
            self.c.move_line((x, y, h + g.z), phi, speed=0.2, settle=0.2)
        except MotionError as e:
            return SkillOutcome(False, "place", f"retreat: {e}", [obj_id])
        return SkillOutcome(True, "done", "", [obj_id])

    def hold(self, seconds: float = 1.0) -> None:
        self.c._run(seconds, self.c.commanded())

    # -- the three action primitives --------------------------------------------------------------
    def grasp(self, perceived, obj_id: int, hold: float = 1.0) -> SkillOutcome:
        out = self.pick(perceived, obj_id)
        if out.ok:
            self._phase(f"hold {obj_id}")
            self.hold(hold)
        return out

    def pick_and_place(self, perceived, obj_id: int, ref_id: int, relation: str) -> SkillOutcome:
        # the relation's margin and the clearance from other objects shrink when no spot has the full ones
        spot = next((sp for gap, margin in PLACE_TIERS
                     if (sp := placement(perceived, obj_id, ref_id, relation, self.world.container, gap, margin=margin))),
                    None)
        if spot is None:
            return SkillOutcome(False, "plan", f"no free spot {relation} of object {ref_id} for object {obj_id}")
        out = self.pick(perceived, obj_id)
        if not out.ok:
            return out
        return self.place_at(*spot)

    def sort(self, perceived, obj_ids) -> SkillOutcome:
        cont = self.world.container
        held = []
        slots = container_slots(cont, len(obj_ids))
        for k, oid in enumerate(obj_ids):
            out = self.pick(perceived, oid)
            if not out.ok:
                out.held = held + out.held
                return out
            x, y = slots[k]
            out = self.place_at(x, y, surface_z=cont.wall + 0.01, drop=0.015)
            held.append(oid)
            if not out.ok:
                out.held = held
                return out
        return SkillOutcome(True, "done", "", held)


def container_slots(cont, n: int) -> list[tuple[float, float]]:
    """n drop points spread over the container floor (objects are dropped from just above it)."""
    cx, cy = cont.centre
    ix, iy = cont.inner
    pts = [(cx - ix / 4, cy - iy / 4), (cx + ix / 4, cy + iy / 4), (cx - ix / 4, cy + iy / 4), (cx + ix / 4, cy - iy / 4), (cx, cy)]
    return [pts[k % len(pts)] for k in range(n)]


def placement(perceived, obj_id: int, ref_id: int, relation: str, container=None, gap: float = PLACE_GAP,
              cell: float = 0.015, margin: float = 0.02):
    """A free table spot (x, y) where the held object's box would be ``relation`` of the reference's
    (appendix rules, on perceived metric boxes) by a margin of ``gap``, ``margin`` clear of every
    other perceived object and within reach; the candidate of a grid nearest the reference wins.
    None if none."""
    from nsman.domain.spatial import RELATIONS
    from nsman.scene.relations import relation_tensor

    if relation not in RELATIONS or relation in ("bigger", "smaller"):
        return None  # not a placement: a size relation cannot be made true by moving
    B = metric_boxes(perceived)
    i, j = perceived.index_of[obj_id], perceived.index_of[ref_id]
    o, r = B[i], B[j]
    ox, oy = o[3], o[4]
    ws = perceived.workspace
    xs = np.arange(-ws.width / 2 + 0.08 + ox / 2, ws.width / 2 - 0.08 - ox / 2 + 1e-9, cell)
    ys = np.arange(0.16 + oy / 2, 0.62 - oy / 2 + 1e-9, cell)
    if not len(xs) or not len(ys):
        return None
    X, Y = (a.reshape(-1) for a in np.meshgrid(xs, ys))
    clear = np.ones(len(X), bool)
    for k in range(len(B)):
        if k == i:
            continue
        clear &= (np.abs(X - B[k, 0]) >= (ox + B[k, 3]) / 2 + margin) | (np.abs(Y - B[k, 1]) >= (oy + B[k, 4]) / 2 + margin)
    # the relation with a margin: test the candidate box grown by the gap on every side
    grown = np.stack([X, Y, np.full(len(X), o[5] / 2), np.full(len(X), ox + 2 * gap), np.full(len(X), oy + 2 * gap),
                      np.full(len(X), o[5])], 1)
    exact = grown.copy()
    exact[:, 3], exact[:, 4] = ox, oy
    ri = RELATIONS.index(relation)
    ok = np.zeros(len(X), bool)
    ref = np.concatenate([r[:3] / ws.scale, r[3:] / ws.scale])
    for n in np.flatnonzero(clear):
        both = lambda b: np.stack([np.concatenate([b[:3] / ws.scale, b[3:] / ws.scale]), ref])  # noqa: E731
        test = exact[n] if relation == "next" else grown[n]
        ok[n] = relation_tensor(both(test))[ri, 0, 1] and relation_tensor(both(exact[n]))[ri, 0, 1]
    if not ok.any():
        return None
    d = np.hypot(X - r[0], Y - r[1])
    n = int(np.flatnonzero(ok)[np.argmin(d[ok])])
    return (float(X[n]), float(Y[n]))
