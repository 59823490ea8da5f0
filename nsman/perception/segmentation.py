"""Instance segmentation behind one interface: ``segmenter(rgb, depth_m, camera, gt_mask=None) -> Segmentation``.

Backends (registry :data:`SEGMENTERS`, chosen by name in config):

- ``gt``: the simulator's instance masks (needs ``gt_mask``; an upper bound for the rest).
- ``depth``: no training, usable on real RGB-D: RANSAC table-plane fit, pixels standing above the
  plane inside the workspace, split at depth discontinuities, connected components, then every
  foreground pixel is given to its nearest component.
- ``maskrcnn``: torchvision Mask R-CNN trained on the synthetic masks (``python train.py
  stage=detector``), loaded from its checkpoint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from nsman.perception.geometry import fit_table_plane, heights_above, masked_points, percentile0, world_points
from nsman.scene.camera import Camera
from nsman.scene.graph import Workspace


@dataclass
class Segmentation:
    masks: np.ndarray  # (K, H, W) bool, one per detected object
    scores: np.ndarray  # (K,) confidence in [0, 1]
    gt_ids: np.ndarray | None = None  # (K,) ground-truth ids when the backend is ``gt``

    def __len__(self) -> int:
        return int(self.masks.shape[0])

    def label_image(self) -> np.ndarray:
        """(H, W) int32: k + 1 for the pixels of detection k (later, higher-scored detections win)."""
        lab = np.zeros(self.masks.shape[1:], np.int32)
        for k in np.argsort(self.scores, kind="stable"):
            lab[self.masks[k]] = k + 1
        return lab


class GTSegmenter:
    name = "gt"

    def __init__(self, min_area: int = 1, **_):
        self.min_area = min_area

    def __call__(self, rgb, depth_m, camera, gt_mask=None) -> Segmentation:
        if gt_mask is None:
            raise ValueError("segmentation=gt needs the ground-truth instance mask (mask.png)")
        ids = [i for i in np.unique(gt_mask).tolist() if i != 0 and (gt_mask == i).sum() >= self.min_area]
        masks = np.stack([gt_mask == i for i in ids]) if ids else np.zeros((0, *gt_mask.shape), bool)
        return Segmentation(masks, np.ones(len(ids)), np.array(ids, int))


@dataclass
class DepthSegmenter:
    """Table-plane fit + connected components on the depth image (no learning)."""

    name: str = "depth"
    min_height: float = 0.003  # m above the table plane
    jump: float = 0.012  # m: depth discontinuity between neighbouring pixels that splits objects
    jump_rel: float = 0.012  # ... or this fraction of the depth, whichever is larger
    min_area: int = 40  # px: smaller components are merged into their neighbours or dropped
    thin_area: int = 20  # px: ... except a whole component the opening removes (a pen): kept from this size (0: off)
    detached: float = 0.04  # m: ... when farther than this from every core
    margin: float = 0.05  # m outside the workspace still counted
    enclosed: float = 0.6  # a component whose surrounding ring is mostly one other component joins it
    overlap: float = 0.1  # ... or one whose top-down points lie this much inside a neighbour's footprint
    # (vetoed when their tops differ by > top_dz, or, both tall, their rims fit no common circle within veto_rim)
    top_dz: float = 0.02  # m between the pieces' 95th-percentile heights
    veto_rim: float = 0.015  # m: 90th-percentile residual of the common rim circle
    tall: float = 0.03  # m: a piece whose 95th-percentile height exceeds this is tall (a container wall)
    # shape rules, any image neighbour: a container's front wall + inside (tops on one circle) ...
    rim_residual: float = 0.006  # m: 90th-percentile distance of both pieces' top points (top 1 cm) to one circle
    rim_radius: float = 0.08  # m: ... of at most this radius, tops within rim_dz
    rim_dz: float = 0.015
    # ... or a flat elongated object cut at its handle (knife blade + handle: one line)
    line_residual: float = 0.015  # m: 95th-percentile distance of the union's xy points to its principal axis
    line_gap: float = 0.03  # m: closest 3D points of the two pieces
    link: float = 0.015  # m: a component's core is its largest cluster of 3D points linked within this
    assign: str = "3d"  # pixels outside the components join the nearest one: '3d' (world points) | 'image'
    # sensor noise (a real RGB-D camera; SynHOTS renders exact depth): the table's height noise is estimated
    # (1.4826 x the median absolute height of the pixels within noise_band of the plane); above noise_floor the
    # depth is median-filtered (smooth x smooth px, no-return pixels left out) before the height test, and the
    # height threshold grows to noise_k x the filtered noise. Below it nothing changes (exact depth).
    denoise: bool = True
    noise_floor: float = 0.0008  # m
    noise_band: float = 0.01  # m
    smooth: int = 5  # px (3 or 5)
    noise_k: float = 4.0
    workspace: Workspace = field(default_factory=Workspace)
    accepts_points = True  # (not a field) __call__ takes points=world_points(depth_m, camera) from its caller

    def __call__(self, rgb, depth_m, camera: Camera, gt_mask=None, points=None) -> Segmentation:
        """``points``: ``world_points(depth_m, camera)`` when the caller has them (the SceneEncoder reuses them)."""
        import cv2

        pts, valid = world_points(depth_m, camera) if points is None else points
        plane = fit_table_plane(pts, valid, camera)
        h = heights_above(pts, plane)
        min_height = self.min_height
        noise = self.table_noise(h, valid) if self.denoise else 0.0
        if noise > self.noise_floor:  # a noisy sensor: filter the depth, raise the height threshold to the noise
            depth_m = self._smoothed(depth_m, valid)
            pts, valid = world_points(depth_m, camera)
            plane = fit_table_plane(pts, valid, camera)
            h = heights_above(pts, plane)
            min_height = max(min_height, self.noise_k * self.table_noise(h, valid))
        ws, m = self.workspace, self.margin
        inside = (np.abs(pts[..., 0]) <= ws.width / 2 + m) & (pts[..., 1] >= -m) & (pts[..., 1] <= ws.depth + m)
        fg = valid & inside & (h > min_height)
        # depth discontinuities (either neighbour direction) separate touching objects
        d = depth_m
        thr = np.maximum(self.jump, self.jump_rel * d)
        edge = np.zeros_like(fg)
        dx = np.abs(np.diff(d, axis=1)) > thr[:, 1:]
        dy = np.abs(np.diff(d, axis=0)) > thr[1:, :]
        edge[:, 1:] |= dx
        edge[:, :-1] |= dx
        edge[1:, :] |= dy
        edge[:-1, :] |= dy
        raw = (fg & ~edge).astype(np.uint8)
        core = cv2.morphologyEx(raw, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
        n, lab = cv2.connectedComponents(core, connectivity=4)  # (the labels of connectedComponentsWithStats)
        keep = np.flatnonzero(np.bincount(lab.ravel(), minlength=n)[1:] >= self.min_area) + 1
        remap = np.zeros(n, np.int32)
        remap[keep] = np.arange(1, len(keep) + 1)
        lab, thin = self._thin_cores(remap[lab], raw, pts, fg)
        if lab.max() == 0:
            return Segmentation(np.zeros((0, *d.shape), bool), np.zeros(0))
        lab = self._merge_enclosed(lab, int(lab.max()), fg, pts)
        K = int(lab.max())
        full = self._assign_rest(lab, fg, pts)
        masks = full[None] == np.arange(1, K + 1, dtype=full.dtype)[:, None, None]  # (K, H, W): full == k
        area = np.bincount(full.ravel(), minlength=K + 1)[1:]
        ok = (area >= self.min_area) | ((area >= self.thin_area) & (np.bincount(full[thin], minlength=K + 1)[1:] > 0))
        masks = masks[ok]
        # score: share of the component's pixels that stand clearly above the table
        high = np.bincount(full[h > 2 * min_height], minlength=K + 1)[1:]
        scores = np.array([float(v) for v in high[ok] / area[ok]])
        return Segmentation(masks, scores)

    def _thin_cores(self, lab: np.ndarray, raw: np.ndarray, pts: np.ndarray, fg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Objects the opening removes whole: a pen or a marker 1-2 px wide, a pair of scissors' blades and rings.

        A candidate is an 8-connected component of ``raw`` (foreground off the depth jumps, before the opening)
        with no pixel in a kept core and at least ``thin_area`` pixels. It becomes a core of its own when its
        foreground component (itself + the jump pixels around it) lies farther than ``detached`` (3D) from
        every core and from all foreground outside the candidates: a piece near other foreground may be part
        of it (a scissors' blade apart from its rings' core) and joins the nearest component as before, and
        without this rule a lone pen's pixels joined the component nearest in 3D, another object centimetres
        away. Candidates within ``line_gap`` of each other (a scissors' blades and rings) are one core.
        Returns the labels (new cores numbered after the others) and the (H, W) mask of the new cores' pixels."""
        import cv2

        thin = np.zeros(lab.shape, bool)
        if not self.thin_area:
            return lab, thin
        nr, rlab = cv2.connectedComponents(raw, connectivity=8)
        has_core = np.zeros(nr, bool)
        has_core[rlab[lab > 0]] = True
        area = np.bincount(rlab.ravel(), minlength=nr)
        new = np.flatnonzero(~has_core[1:] & (area[1:] >= self.thin_area)) + 1
        new = new.tolist()
        if not new:
            return lab, thin
        from scipy.spatial import cKDTree

        _, flab = cv2.connectedComponents(fg.astype(np.uint8), connectivity=8)
        comps = {r: flab == flab[rlab == r][0] for r in new}
        other = (fg & ~np.logical_or.reduce(list(comps.values()))) | (lab > 0)
        if other.any():
            po = masked_points(pts, other)
            far = []
            for r in new:
                pr = masked_points(pts, comps[r])
                # the points of `other` that can lie within detached of the piece's (a box around it; exact)
                near = ((po >= pr.min(0) - 2 * self.detached) & (po <= pr.max(0) + 2 * self.detached)).all(1)
                if not near.any() or cKDTree(po[near]).query(pr, distance_upper_bound=self.detached)[0].min() > self.detached:
                    far.append(r)
            new = far
        group = [0] * len(new)
        if len(new) > 1:
            from scipy.sparse.csgraph import connected_components

            near = np.zeros((len(new), len(new)), bool)  # single linkage within line_gap, as _clean_cores links points
            for i in range(len(new)):
                for j in range(i):
                    near[i, j] = _min_dist(masked_points(pts, rlab == new[i]), masked_points(pts, rlab == new[j])) < self.line_gap
            _, group = connected_components(near, directed=False)  # labels in order of each group's first piece
        lab = lab.copy()
        nxt = int(lab.max()) + 1
        for r, g in zip(new, group):
            px = rlab == r
            lab[px] = nxt + g
            thin |= px
        return lab, thin

    def table_noise(self, h: np.ndarray, valid: np.ndarray) -> float:
        """Robust standard deviation (m) of the heights of the valid pixels within ``noise_band`` of the table
        plane: 1.4826 x their median absolute height (objects, far above, do not count)."""
        a = np.abs(h[valid])
        near = a < self.noise_band
        return float(1.4826 * np.median(a[near])) if near.any() else 0.0

    def _smoothed(self, depth_m: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """``depth_m`` median-filtered over ``smooth`` x ``smooth`` pixels; a no-return pixel stays 0 and is
        filled, for its neighbours' medians, with the median of its valid neighbours (3 x 3, then 0)."""
        import cv2

        if self.smooth not in (3, 5):
            raise ValueError(f"DepthSegmenter.smooth={self.smooth}: 3 or 5 (cv2.medianBlur on float32 images)")
        d = depth_m.astype(np.float32)
        if not valid.all():  # holes: the neighbours' median, so they do not pull the filtered depth to 0
            d = np.where(valid, d, np.median(d[valid])).astype(np.float32)  # (the plane fit needs valid pixels)
            d = np.where(valid, d, cv2.medianBlur(d, 3))
        out = cv2.medianBlur(d, self.smooth)
        return np.where(valid, out, 0.0).astype(np.float32)

    def _merge_enclosed(self, lab: np.ndarray, n: int, fg: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Merge pieces of one object split by depth jumps (a cup's or mug's inside, seen through its opening,
        jumps away from its front wall), smallest first, relabels 1..K. A piece joins a neighbour when
        its surrounding ring is mostly that neighbour, or when their top-down footprints overlap (two
        objects cannot share table space; one object's inside lies within its own outline)."""
        import cv2
        from scipy.ndimage import find_objects

        kernel = np.ones((9, 9), np.uint8)
        r = kernel.shape[0] // 2  # the ring lies within r px of the piece: each piece is handled in its box + r
        H, W = lab.shape
        lab = lab.copy()  # merged in place, piece by piece (inside each piece's box)
        area = np.bincount(lab.ravel(), minlength=n + 1)
        boxes: list = [None] + [None if b is None else [b[0].start, b[0].stop, b[1].start, b[1].stop]
                                for b in find_objects(lab, n)]

        def points_of(k):
            y0, y1, x0, x1 = boxes[k]
            return pts[y0:y1, x0:x1][lab[y0:y1, x0:x1] == k]  # row-major, as pts[lab == k]

        for k in sorted(range(1, n + 1), key=lambda k: area[k]):
            if boxes[k] is None:  # absent or merged into another already: no ring
                continue
            y0, y1, x0, x1 = boxes[k]
            Y0, Y1, X0, X1 = max(y0 - r, 0), min(y1 + r, H), max(x0 - r, 0), min(x1 + r, W)
            win = lab[Y0:Y1, X0:X1]
            own = win == k
            ring = (cv2.dilate(own.astype(np.uint8), kernel) > 0) & ~own & ((win > 0) | ~fg[Y0:Y1, X0:X1])  # edge pixels do not vote
            vals = win[ring]
            if len(vals) == 0:
                continue
            counts = np.bincount(vals, minlength=n + 1)
            counts[k] = 0
            counts[0] = 0
            pk = pts[Y0:Y1, X0:X1][own]
            for other in [int(o) for o in np.argsort(-counts, kind="stable") if counts[o] > 0]:
                po = points_of(other)
                first = other == int(counts.argmax())
                if (first and counts[other] >= self.enclosed * len(vals)) or self._same_shape(pk, po) or (
                        first and self._footprint_overlap(pk, po) >= self.overlap and not self._overlap_veto(pk, po)):
                    box = lab[y0:y1, x0:x1]
                    box[box == k] = other
                    b = boxes[other]
                    boxes[other] = [min(b[0], y0), max(b[1], y1), min(b[2], x0), max(b[3], x1)]
                    boxes[k] = None
                    break
        ids = [k for k in range(1, n + 1) if boxes[k] is not None]  # np.unique(lab[lab > 0])
        if len(ids) == 0:
            return lab
        if len(ids) == n:  # nothing merged, none absent: 1..n already
            return lab.astype(np.int32, copy=False)
        remap = np.zeros(n + 1, np.int32)
        remap[ids] = np.arange(1, len(ids) + 1)
        return remap[lab]

    def _assign_rest(self, lab: np.ndarray, fg: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Every foreground pixel outside the components (depth-jump edges, opened-away slivers) joins the
        component whose pixel is nearest in 3D (``assign='3d'``; a tall object's silhouette pixels stay with
        it rather than leaking into a flat neighbour next to it in the image) or in the image (``'image'``)."""
        import cv2

        if self.assign == "3d":
            from scipy.spatial import cKDTree

            lab = self._clean_cores(lab, pts)
            core = lab > 0
            rest = fg & ~core
            full = np.where(core & fg, lab, 0)
            if rest.any():
                _, j = cKDTree(masked_points(pts, core)).query(masked_points(pts, rest))
                full[rest] = lab[core][j]
            return full
        _, idx = cv2.distanceTransformWithLabels((lab == 0).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
        seed_label = np.zeros(idx.max() + 1, np.int32)
        ys, xs = np.nonzero(lab)
        seed_label[idx[ys, xs]] = lab[ys, xs]
        return np.where(fg, seed_label[idx], 0)

    def _clean_cores(self, lab: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Keep each component's largest 3D cluster (points linked within ``link`` m); the other pixels
        (e.g. one pixel of a can's top 4-connected to a pen lying behind it) go back to the pool.

        The clusters are those of the graph of all point pairs within ``link`` (ties: the cluster of the first
        pixel in row-major order), found without listing its pairs: image-neighbour pixels of one component
        within ``link`` are linked first (one pass over the image); a component that is one such piece is one
        cluster; in the others, only the pieces off the largest are searched for 3D neighbours."""
        import cv2

        lab = lab.copy()
        core = lab > 0
        if not core.any():
            return lab
        rows, cols = np.flatnonzero(core.any(1)), np.flatnonzero(core.any(0))
        y0, x0 = rows[0], cols[0]
        L = lab[y0:rows[-1] + 1, x0:cols[-1] + 1]  # a view: pixels dropped below are dropped from lab
        P = pts[y0:rows[-1] + 1, x0:cols[-1] + 1]
        h, w = L.shape
        r2 = self.link * self.link
        # 4-neighbour links (same component, within link) on a (2h - 1, 2w - 1) grid: pixel (y, x) at (2y, 2x),
        # its links to the right / below at (2y, 2x + 1) / (2y + 1, 2x); the pieces are the grid's components
        lf, pf = L.ravel(), P.reshape(-1, 3)
        at = np.flatnonzero(lf)
        y, x = np.divmod(at, w)
        g = np.zeros((2 * h - 1, 2 * w - 1), np.uint8)
        g[2 * y, 2 * x] = 1
        for dy, dx in ((0, 1), (1, 0)):
            a = np.flatnonzero((x + dx < w) & (y + dy < h))  # pixels with a neighbour there ...
            a = a[lf[at[a] + dy * w + dx] == lf[at[a]]]  # ... of the same component
            a = a[_sq_dist(pf[at[a] + dy * w + dx], pf[at[a]]) <= r2]  # ... within link
            g[2 * y[a] + dy, 2 * x[a] + dx] = 1
        npiece, piece = cv2.connectedComponents(g, connectivity=4)
        piece = piece[::2, ::2]
        owner = np.zeros(npiece, np.int64)
        owner[piece.ravel()[at]] = lf[at]
        split = np.flatnonzero(np.bincount(owner[1:]) > 1)  # components of more than one piece
        if len(split) == 0:
            return lab
        from scipy.ndimage import find_objects
        from scipy.spatial import cKDTree

        boxes = find_objects(L, int(split[-1]))
        for k in split.tolist():
            by, bx = boxes[k - 1]
            ys, xs = np.nonzero(L[by, bx] == k)  # row-major, as np.nonzero(lab == k)
            ys += by.start
            xs += bx.start
            p = P[ys, xs]
            ids = piece[ys, xs]
            size = np.bincount(ids)
            lut = np.cumsum(size > 0) - 1
            pc, size = lut[ids], size[size > 0]  # each point's piece 0..m-1, the pieces' sizes
            m = len(size)
            # every link between two pieces has an end off the largest piece: those points' neighbours
            q = np.flatnonzero(pc != size.argmax())
            nb = cKDTree(p).query_ball_point(p[q], self.link)
            lens = np.fromiter(map(len, nb), np.intp, len(nb))
            if m == len(p) and (lens == 1).all():
                continue  # no pair within link at all: left as it is
            edges = np.unique(np.repeat(pc[q], lens) * m + pc[np.concatenate(nb).astype(np.intp)])
            cl = _union_roots(m, edges // m, edges % m)[pc]  # each point's cluster
            size = np.bincount(cl, minlength=m)
            first = np.full(m, len(p))
            np.minimum.at(first, cl, np.arange(len(p)))
            # the largest cluster; ties: the one with the first point (connected_components numbers them so)
            best = np.flatnonzero(size == size.max())
            big = best[np.argmin(first[best])]
            L[ys[cl != big], xs[cl != big]] = 0
        return lab

    def _same_shape(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Two pieces of one object by shape: a container's wall and inside whose tops (rim) lie on one
        small circle, or a flat elongated object (a knife's blade and handle) whose union is one line."""
        if len(a) < 3 or len(b) < 3:
            return False
        ha, hb = percentile0(a[:, 2], 95), percentile0(b[:, 2], 95)
        if min(ha, hb) > self.tall and abs(ha - hb) < self.rim_dz:
            res, r = rim_circle(a, b)
            if res < self.rim_residual and r < self.rim_radius:
                return True
        if max(ha, hb) < self.tall and _line_residual(a, b) < self.line_residual and _min_dist(a, b) < self.line_gap:
            return True
        return False

    def _overlap_veto(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Footprint overlap alone does not merge pieces whose tops differ in height (one object standing
        next to / on another) or two tall pieces whose rims fit no common circle (two touching containers)."""
        if len(a) < 3 or len(b) < 3:
            return False
        ha, hb = percentile0(a[:, 2], 95), percentile0(b[:, 2], 95)
        if abs(ha - hb) > self.top_dz:
            return True
        return bool(min(ha, hb) > self.tall and rim_circle(a, b)[0] > self.veto_rim)

    @staticmethod
    def _footprint_overlap(a: np.ndarray, b: np.ndarray, grow: float = 0.01) -> float:
        """Share of a's xy points inside b's xy convex hull grown by ``grow`` metres."""
        import cv2

        if len(a) == 0 or len(b) < 3:
            return 0.0
        hull = cv2.convexHull(b[:, :2].astype(np.float32))
        sub = a[:: max(1, len(a) // 200), :2].astype(np.float32)
        d = np.array([cv2.pointPolygonTest(hull, (float(x), float(y)), True) for x, y in sub])
        return float((d >= -grow).mean())


def _tops(p: np.ndarray, band: float = 0.01) -> np.ndarray:
    return p[p[:, 2] > p[:, 2].max() - band, :2]


def rim_circle(a: np.ndarray, b: np.ndarray, band: float = 0.01) -> tuple[float, float]:
    """Least-squares (Kasa) circle through the xy of both point sets' top points (within ``band`` of each
    one's top): (90th-percentile radial residual, radius), metres."""
    t = np.concatenate([_tops(a, band), _tops(b, band)]).astype(np.float64)
    A = np.c_[2 * t, np.ones(len(t))]
    c, *_ = np.linalg.lstsq(A, (t ** 2).sum(1), rcond=None)
    r = float(np.sqrt(max(c[2] + c[0] ** 2 + c[1] ** 2, 0.0)))
    return float(percentile0(np.abs(np.linalg.norm(t - c[:2], axis=1) - r), 90)), r


def _line_residual(a: np.ndarray, b: np.ndarray) -> float:
    """95th-percentile distance of the union's xy points to its principal axis (metres)."""
    t = np.concatenate([a[:, :2], b[:, :2]]).astype(np.float64)
    t = t - t.mean(0)
    _, _, vt = np.linalg.svd(t, full_matrices=False)
    return float(percentile0(np.abs(t @ vt[1]), 95))


def _union_roots(m: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m,) root of each of m nodes joined by the edges (a[i], b[i]) (union-find; a root is its set's smallest node)."""
    root = list(range(m))

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i
    for i, j in zip(a.tolist(), b.tolist()):
        i, j = find(i), find(j)
        if i != j:
            root[max(i, j)] = min(i, j)
    return np.array([find(i) for i in range(m)], np.intp)


def _sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances of (..., 3) points, summed as cKDTree sums them: (dx^2 + dy^2) + dz^2."""
    d = a - b
    d *= d
    out = d[..., 0] + d[..., 1]
    out += d[..., 2]
    return out


def _min_dist(a: np.ndarray, b: np.ndarray, n: int = 300) -> float:
    from scipy.spatial import cKDTree

    d, _ = cKDTree(b).query(a[:: max(1, len(a) // n)])
    return float(d.min())


class MaskRCNNSegmenter:
    """Mask R-CNN from a ``stage=detector`` checkpoint (:mod:`nsman.models.lit_detector`)."""

    name = "maskrcnn"

    def __init__(self, ckpt: str | None = None, score_threshold: float = 0.5, mask_threshold: float = 0.5, **_):
        from pathlib import Path

        if not ckpt or not Path(ckpt).is_file():
            raise FileNotFoundError(f"{ckpt}: no Mask R-CNN checkpoint; train it with `python train.py stage=detector data=<name>`")
        from nsman.checkpoint import load_module

        self.module = load_module(ckpt)
        self.score_threshold = score_threshold
        self.mask_threshold = mask_threshold

    def __call__(self, rgb, depth_m, camera, gt_mask=None) -> Segmentation:
        import torch

        x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float() / 255.0
        with torch.no_grad():
            out = self.module.net([x])[0]
        keep = out["scores"] >= self.score_threshold
        masks = (out["masks"][keep, 0] >= self.mask_threshold).numpy()
        return Segmentation(masks.astype(bool), out["scores"][keep].numpy())


SEGMENTERS: dict[str, Callable[..., object]] = {"gt": GTSegmenter, "depth": DepthSegmenter, "maskrcnn": MaskRCNNSegmenter}


def make_segmenter(name: str, **kwargs):
    if name not in SEGMENTERS:
        raise ValueError(f"segmentation: unknown backend {name!r}; choose one of {', '.join(SEGMENTERS)}")
    return SEGMENTERS[name](**kwargs)
