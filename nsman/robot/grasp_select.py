"""Grasp candidates checked against the robot's own depth image: finger landing zones and clearance.

The analytic planner (:func:`nsman.world.grasp.plan_topdown_candidates`) sees the target's points
alone. Before descending, each of its candidates is checked where the two fingers will land: a
finger is a rectangle outside the jaw (``thickness`` along the closing direction from its inner
face at half the opening, ``half_width`` across), its tip ``tip_below_tcp`` under the TCP; the
sweep between the grasped width and the opening must be free of other objects too. The
obstacle heights come from the robot's own view (:class:`ObstacleMap`: the depth image's points,
binned top-down; cells the camera does not see get the perceived box top of a neighbour that covers
them), so neighbours and the object's own rim (a mug's far wall) count; no simulator state is read.

Per candidate the widest pre-shaped opening whose two landing zones are clear is kept (``openings``,
narrowest ``width + min_margin``); if none is clear, the grasp is raised until the fingertips clear
the zones, as long as the fingertips still reach ``min_grip`` below the object's top. Candidates are ranked: clear
first, then planner quality, then opening; the skill tries them in that order (a blocked descent or
an empty close moves on to the next).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nsman.perception.geometry import world_points
from nsman.perception.scene_encoder import as_depth_m

MIN_TCP_Z = 0.0145  # the fingertips sit 14.9 mm below the TCP: they brush the table top


@dataclass(frozen=True)
class FingerSpec:
    tip_below_tcp: float = 0.0149  # m: the fingertips under the TCP (measured from the capsule geoms)
    thickness: float = 0.018  # m: a finger's extent along the closing direction, outside its inner face
    half_width: float = 0.012  # m: half its extent across the jaw
    max_opening: float = 0.08
    min_margin: float = 0.02  # m: the narrowest pre-shape is the grasp width plus this
    openings: tuple[float, ...] = (0.08, 0.065, 0.05)
    tolerance: float = 0.004  # m: an obstacle this far above the fingertips' final height still counts as clear
    min_grip: float = 0.01  # m of the object (below its top) that must stay between the fingertips when a grasp is raised


@dataclass(frozen=True)
class RankedGrasp:
    x: float
    y: float
    z: float  # TCP height
    phi: float
    width: float
    quality: float
    top: float  # perceived top of the object
    opening: float  # pre-shaped opening (m between the fingers)
    clearance: float  # m between the fingertips' final height and the highest obstacle under them (< 0: hits)

    @property
    def clear(self) -> bool:
        return self.clearance >= -FingerSpec.tolerance


class ObstacleMap:
    """Top-down max height (m) of everything the robot's depth image sees (its world points, (..., 3)
    with a ``valid`` mask of the same leading shape), on a ``cell`` grid over the workspace. With
    ``boxes`` (the neighbours' perceived metric boxes, centre + size), cells without any depth return
    take the top of a box whose footprint covers them (the occluded side of a neighbour)."""

    def __init__(self, points: np.ndarray, valid: np.ndarray, workspace, boxes: np.ndarray | None = None,
                 cell: float = 0.003):
        self.ws, self.cell = workspace, cell
        pts = np.asarray(points, float).reshape(-1, 3)
        valid = np.asarray(valid, bool).reshape(-1)
        self.points, self.valid = np.asarray(points, float), np.asarray(valid, bool).reshape(np.shape(points)[:-1])
        H, W = int(math.ceil(workspace.depth / cell)), int(math.ceil(workspace.width / cell))
        self.shape = (H, W)
        p = pts[valid]
        col = np.floor((p[:, 0] + workspace.width / 2) / cell).astype(int)
        row = np.floor(p[:, 1] / cell).astype(int)
        ok = (col >= 0) & (col < W) & (row >= 0) & (row < H)
        flat = row[ok] * W + col[ok]
        hm = np.zeros(H * W, np.float32)
        np.maximum.at(hm, flat, np.clip(p[ok, 2], 0, None).astype(np.float32))
        seen = np.zeros(H * W, bool)
        seen[flat] = True
        hm, seen = hm.reshape(H, W), seen.reshape(H, W)
        if boxes is not None and len(boxes):
            ys, xs = (np.arange(H) + 0.5) * cell, (np.arange(W) + 0.5) * cell - workspace.width / 2
            for b in np.asarray(boxes, float):
                r = (ys >= b[1] - b[4] / 2) & (ys <= b[1] + b[4] / 2)
                c = (xs >= b[0] - b[3] / 2) & (xs <= b[0] + b[3] / 2)
                blk = np.ix_(r, c)
                top = float(b[2] + b[5] / 2)
                hm[blk] = np.where(seen[blk], hm[blk], np.maximum(hm[blk], top))
        self.heights = hm

    @classmethod
    def from_depth(cls, depth, camera, workspace, boxes: np.ndarray | None = None, cell: float = 0.003) -> ObstacleMap:
        """From the robot's depth image (uint16 mm or metres; 0 = no return) and its camera."""
        pts, valid = world_points(as_depth_m(depth), camera)
        return cls(pts, valid, workspace, boxes, cell)

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Heights at world points (0 outside the grid: the table beyond the workspace)."""
        H, W = self.shape
        c = np.floor((np.asarray(x) + self.ws.width / 2) / self.cell).astype(int)
        r = np.floor(np.asarray(y) / self.cell).astype(int)
        inside = (c >= 0) & (c < W) & (r >= 0) & (r < H)
        out = np.zeros(np.shape(x), np.float32)
        out[inside] = self.heights[r[inside], c[inside]]
        return out

    def zone_max(self, x: float, y: float, phi: float, a0: float, a1: float, half_width: float) -> float:
        """The highest obstacle in the two rectangles at distances [a0, a1] either side of (x, y) along
        the closing direction phi, ``half_width`` across it."""
        if a1 <= a0:
            return 0.0
        d = np.array([math.cos(phi), math.sin(phi)])
        n = np.array([-d[1], d[0]])
        step = self.cell * 0.9
        A, B = np.meshgrid(np.append(np.arange(a0, a1, step), a1), np.arange(-half_width, half_width + 1e-9, step))
        A, B = A.ravel(), B.ravel()
        best = 0.0
        for side in (1.0, -1.0):
            px = x + side * A * d[0] + B * n[0]
            py = y + side * A * d[1] + B * n[1]
            best = max(best, float(self.at(px, py).max()))
        return best

    def finger_zone_max(self, x: float, y: float, phi: float, opening: float, fingers: FingerSpec = FingerSpec()) -> float:
        """The highest obstacle under either finger of a grasp at (x, y) closing along phi with this opening."""
        return self.zone_max(x, y, phi, opening / 2, opening / 2 + fingers.thickness, fingers.half_width)


def rank_grasps(target_points: np.ndarray, obstacles: ObstacleMap, fingers: FingerSpec = FingerSpec(),
                k: int = 16, others: ObstacleMap | None = None) -> list[RankedGrasp]:
    """The planner's candidates on the target's points, each with its pre-shaped opening and
    clearance, ranked clear first, then by quality, then by opening. ``others``: the map without the
    target's own points; the fingers' sweep (from the grasped width to the opening) must be clear in it
    too (a neighbour between the fingers would be squeezed with the target). With no feasible
    candidate, the planner's best infeasible one (quality 0) when it fits the opening; else empty."""
    from nsman.world.grasp import plan_topdown, plan_topdown_candidates

    pts = np.asarray(target_points, float)
    if len(pts) < 3:
        return []
    top = float(pts[:, 2].max())
    cands = plan_topdown_candidates(pts, k=k)
    if not cands:
        g = plan_topdown(pts)
        cands = [g] if g.width + fingers.min_margin <= fingers.max_opening else []
    out: list[RankedGrasp] = []
    for g in cands:
        z = max(float(g.z), MIN_TCP_Z)
        narrow = g.width + fingers.min_margin
        openings = sorted({o for o in fingers.openings if o >= narrow} | {min(narrow, fingers.max_opening)}, reverse=True)
        best = None
        for o in openings:
            clearance = z - fingers.tip_below_tcp - _highest(g, o, obstacles, others, fingers)
            if best is None or clearance > best[1] + 1e-9:
                best = (o, clearance)
            if clearance >= -fingers.tolerance:
                best = (o, clearance)
                break
        o, clearance = best
        if clearance < -fingers.tolerance:  # raise the grasp until the tips clear, if enough stays between the pads
            raised = z - clearance + 0.002
            if raised - fingers.tip_below_tcp <= top - fingers.min_grip:
                z, clearance = raised, 0.002
        out.append(RankedGrasp(float(g.x), float(g.y), float(z), float(g.angle), float(g.width), float(g.quality), top,
                               float(o), float(clearance)))
    out.sort(key=lambda r: (r.clear, r.quality, r.opening), reverse=True)
    return out


def _highest(g, opening: float, obstacles: ObstacleMap, others: ObstacleMap | None, fingers: FingerSpec) -> float:
    """The highest obstacle a grasp's fingers meet: under their landing zones, and (``others``) in
    their sweep from the grasped width to the opening."""
    h = obstacles.finger_zone_max(g.x, g.y, g.angle, opening, fingers)
    if others is not None:
        h = max(h, others.zone_max(g.x, g.y, g.angle, g.width / 2 + 0.004, opening / 2, fingers.half_width))
    return h


def target_points(perceived, obj_id: int, obstacles: ObstacleMap) -> np.ndarray:
    """The depth points of detection ``obj_id``'s mask (the points perception planned its grasp on)."""
    m = perceived.masks[perceived.index_of[obj_id]]
    return obstacles.points[m & obstacles.valid]


def maps_for(perceived, obj_id: int, depth, camera, boxes: np.ndarray) -> tuple[ObstacleMap, ObstacleMap]:
    """(everything the depth image sees, the same without detection ``obj_id``'s own points); both
    fill unseen cells from ``boxes`` (the other detections' metric boxes)."""
    pts, valid = world_points(as_depth_m(depth), camera)
    own = perceived.masks[perceived.index_of[obj_id]]
    return (ObstacleMap(pts, valid, perceived.workspace, boxes),
            ObstacleMap(pts, valid & ~own, perceived.workspace, boxes))
