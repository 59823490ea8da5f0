"""The depth segmenter's and the scene encoder's fast paths give the same bits as the straightforward code they
replaced, kept here as the reference: on the tiny rendered scenes (exact and noisy depth) and on synthetic inputs
built for the corner cases (components of several 3D clusters, isolated pixels, ties, signed zeros, NaNs)."""

from __future__ import annotations

import numpy as np
import pytest

from nsman.perception import geometry
from nsman.perception.crops import masked_crop
from nsman.perception.scene_encoder import SceneEncoder
from nsman.perception.segmentation import DepthSegmenter, Segmentation, _min_dist
from nsman.scene.camera import Camera
from nsman.scene.dataset import camera_from_meta, read_rgbd, scene_dirs, workspace_from_meta
from nsman.scene.graph import pixel_box


def _same(a, b) -> bool:
    """Bit-identical: type, dtype, shape and bytes (so 0.0 != -0.0 and NaN == NaN)."""
    if isinstance(a, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if type(a) is not type(b):
        return False
    if isinstance(a, (np.ndarray, np.generic)):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, float):
        return np.float64(a).tobytes() == np.float64(b).tobytes()
    return a == b


# ----------------------------------------------------------------------------- the reference (the code replaced)

def _ref_rotation(cam: Camera) -> np.ndarray:
    fwd = np.asarray(cam.target, float) - np.asarray(cam.pos, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(fwd, right), fwd], 1)


def _ref_backproject(cam: Camera, depth_m: np.ndarray) -> np.ndarray:
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w] + 0.5
    x = (u - cam.width / 2) / cam.fy * depth_m
    y = (v - cam.height / 2) / cam.fy * depth_m
    return np.stack([x, y, depth_m], -1) @ _ref_rotation(cam).T + np.asarray(cam.pos)


def _ref_fit_table_plane(points, valid, camera, iters=64, tol=0.004, seed=0):
    p = points[valid].reshape(-1, 3)
    rng = np.random.default_rng(seed)
    sub = p[rng.choice(len(p), size=min(len(p), 4000), replace=False)]
    best, best_n = None, -1
    for _ in range(iters):
        a, b, c = sub[rng.choice(len(sub), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-9:
            continue
        n /= norm
        d = -n @ a
        cnt = int((np.abs(sub @ n + d) < tol).sum())
        if cnt > best_n:
            best, best_n = (n, d), cnt
    n, d = best
    inl = sub[np.abs(sub @ n + d) < tol]
    centre = inl.mean(0)
    _, _, vt = np.linalg.svd(inl - centre, full_matrices=False)
    n = vt[-1]
    d = -n @ centre
    if n @ np.asarray(camera.pos) + d < 0:
        n, d = -n, -d
    return np.array([*n, d])


def _ref_scene_heightmap(points, valid, workspace, spec, labels):
    import cv2

    H, W = int(np.ceil(workspace.depth / spec.cell)), int(np.ceil(workspace.width / spec.cell))
    p = points[valid]
    col = np.floor((p[:, 0] + workspace.width / 2) / spec.cell).astype(int)
    row = np.floor(p[:, 1] / spec.cell).astype(int)
    ok = (col >= 0) & (col < W) & (row >= 0) & (row < H)
    z = np.clip(p[ok, 2], 0, None).astype(np.float32)
    flat = row[ok] * W + col[ok]
    hm = np.zeros(H * W, np.float32)
    np.maximum.at(hm, flat, z)
    hm = hm.reshape(H, W)
    lv = labels[valid][ok]
    order = np.argsort(z, kind="stable")
    lab = np.zeros(H * W, np.int32)
    lab[flat[order]] = lv[order]
    lab = lab.reshape(H, W)
    filled = cv2.dilate(hm, np.ones((3, 3), np.uint8))
    empty = hm == 0
    hm = np.where(empty, filled, hm)
    lab_f = cv2.dilate(lab.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
    return hm, np.where(empty & (lab == 0), lab_f, lab)


def _ref_object_box(pts, ws, camera_pos=None):
    lo, hi = np.percentile(pts, 2.0, axis=0), np.percentile(pts, 98.0, axis=0)
    top = max(float(hi[2]), 0.005)
    lo_, hi_ = np.array([lo[0], lo[1], 0.0]), np.array([hi[0], hi[1], top])
    if camera_pos is not None:
        cam = np.asarray(camera_pos, float)
        tan = ((lo[1] + hi[1]) / 2 - cam[1]) / max(cam[2] - top, 1e-3)
        d = np.array([1.0, hi[0] - lo[0], hi[1] - lo[1], top, top * tan]) @ geometry.BOX_CORRECTION
        lo_[:2] += d[[0, 2]]
        hi_ += d[[1, 3, 4]]
    return ws.normalise_box((lo_ + hi_) / 2, np.maximum(hi_ - lo_, 0.005))


def _ref_pixel_box(mask):
    vs, us = np.nonzero(mask)
    return float(us.min()), float(vs.min()), float(us.max() + 1), float(vs.max() + 1)


class _RefSegmenter(DepthSegmenter):
    """DepthSegmenter with the replaced methods (the shared helpers are pinned on their own below)."""

    def __call__(self, rgb, depth_m, camera, gt_mask=None):
        import cv2

        from nsman.perception.geometry import fit_table_plane, heights_above, world_points

        pts, valid = world_points(depth_m, camera)
        plane = fit_table_plane(pts, valid, camera)
        h = heights_above(pts, plane)
        min_height = self.min_height
        noise = self.table_noise(h, valid) if self.denoise else 0.0
        if noise > self.noise_floor:
            depth_m = self._smoothed(depth_m, valid)
            pts, valid = world_points(depth_m, camera)
            plane = fit_table_plane(pts, valid, camera)
            h = heights_above(pts, plane)
            min_height = max(min_height, self.noise_k * self.table_noise(h, valid))
        ws, m = self.workspace, self.margin
        inside = (np.abs(pts[..., 0]) <= ws.width / 2 + m) & (pts[..., 1] >= -m) & (pts[..., 1] <= ws.depth + m)
        fg = valid & inside & (h > min_height)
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
        n, lab, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=4)
        keep = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= self.min_area]
        remap = np.zeros(n, np.int32)
        remap[keep] = np.arange(1, len(keep) + 1)
        lab, thin = self._thin_cores(remap[lab], raw, pts, fg)
        if lab.max() == 0:
            return Segmentation(np.zeros((0, *d.shape), bool), np.zeros(0))
        lab = self._merge_enclosed(lab, int(lab.max()), fg, pts)
        full = self._assign_rest(lab, fg, pts)
        masks = np.stack([full == k for k in range(1, lab.max() + 1)])
        area = masks.reshape(len(masks), -1).sum(1)
        ok = (area >= self.min_area) | ((area >= self.thin_area) & masks[:, thin].any(1))
        masks = masks[ok]
        return Segmentation(masks, np.array([float((h[mk] > 2 * min_height).mean()) for mk in masks]))

    def table_noise(self, h, valid):
        near = np.abs(h[valid]) < self.noise_band
        return float(1.4826 * np.median(np.abs(h[valid][near]))) if near.any() else 0.0

    def _thin_cores(self, lab, raw, pts, fg):
        import cv2
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        thin = np.zeros(lab.shape, bool)
        if not self.thin_area:
            return lab, thin
        nr, rlab, rstats, _ = cv2.connectedComponentsWithStats(raw, connectivity=8)
        has_core = np.zeros(nr, bool)
        has_core[rlab[lab > 0]] = True
        new = [r for r in range(1, nr) if not has_core[r] and rstats[r, cv2.CC_STAT_AREA] >= self.thin_area]
        if not new:
            return lab, thin
        _, flab = cv2.connectedComponents(fg.astype(np.uint8), connectivity=8)
        comps = {r: flab == flab[rlab == r][0] for r in new}
        other = (fg & ~np.logical_or.reduce(list(comps.values()))) | (lab > 0)
        if other.any():
            tree = cKDTree(pts[other])
            new = [r for r in new if tree.query(pts[comps[r]], distance_upper_bound=self.detached)[0].min() > self.detached]
        near = np.zeros((len(new), len(new)), bool)
        for i in range(len(new)):
            for j in range(i):
                near[i, j] = _min_dist(pts[rlab == new[i]], pts[rlab == new[j]]) < self.line_gap
        _, group = connected_components(near, directed=False)
        lab = lab.copy()
        nxt = int(lab.max()) + 1
        for r, g in zip(new, group):
            px = rlab == r
            lab[px] = nxt + g
            thin |= px
        return lab, thin

    def _merge_enclosed(self, lab, n, fg, pts):
        import cv2

        kernel = np.ones((9, 9), np.uint8)
        for k in sorted(range(1, n + 1), key=lambda k: (lab == k).sum()):
            own = (lab == k).astype(np.uint8)
            ring = (cv2.dilate(own, kernel) > 0) & (own == 0) & ((lab > 0) | ~fg)
            vals = lab[ring]
            if len(vals) == 0:
                continue
            counts = np.bincount(vals, minlength=n + 1)
            counts[k] = 0
            counts[0] = 0
            pk = pts[lab == k]
            for other in [int(o) for o in np.argsort(-counts, kind="stable") if counts[o] > 0]:
                po = pts[lab == other]
                first = other == int(counts.argmax())
                if (first and counts[other] >= self.enclosed * len(vals)) or self._same_shape(pk, po) or (
                        first and self._footprint_overlap(pk, po) >= self.overlap and not self._overlap_veto(pk, po)):
                    lab = np.where(lab == k, other, lab)
                    break
        ids = np.unique(lab[lab > 0])
        if len(ids) == 0:
            return lab
        remap = np.zeros(n + 1, np.int32)
        remap[ids] = np.arange(1, len(ids) + 1)
        return remap[lab]

    def _assign_rest(self, lab, fg, pts):
        if self.assign != "3d":
            return super()._assign_rest(lab, fg, pts)
        from scipy.spatial import cKDTree

        lab = self._clean_cores(lab, pts)
        core = lab > 0
        rest = fg & ~core
        full = np.where(core & fg, lab, 0)
        if rest.any():
            _, j = cKDTree(pts[core]).query(pts[rest])
            full[rest] = lab[core][j]
        return full

    def _clean_cores(self, lab, pts):
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        lab = lab.copy()
        for k in range(1, int(lab.max()) + 1):
            ys, xs = np.nonzero(lab == k)
            if len(ys) < 2:
                continue
            p = pts[ys, xs]
            pairs = cKDTree(p).query_pairs(self.link, output_type="ndarray")
            if len(pairs) == 0:
                continue
            g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p)))
            _, cl = connected_components(g, directed=False)
            big = np.bincount(cl).argmax()
            lab[ys[cl != big], xs[cl != big]] = 0
        return lab


# ----------------------------------------------------------------------------- tests

@pytest.fixture(scope="module")
def scenes(tiny_dataset):
    import json

    from nsman.world.looks import HOTS, noisy_depth

    meta = json.loads((tiny_dataset / "meta.json").read_text())
    cam, ws = camera_from_meta(meta), workspace_from_meta(meta)
    out = []
    for k, d in enumerate(scene_dirs(tiny_dataset, s) for s in ("train", "val")):
        for sd in d:
            rgb, depth, _ = read_rgbd(sd)
            noisy = noisy_depth(depth, depth > 0, HOTS, np.random.default_rng(k)).astype(np.float32) / 1000.0
            out += [(rgb, depth), (rgb, noisy)]
    return cam, ws, out


def _spy(seg, name, calls):
    f = getattr(seg, name)

    def g(*a):
        calls.append((name, a))
        return f(*a)
    setattr(seg, name, g)


def test_segmenter_and_its_steps_match_the_reference(scenes):
    cam, ws, frames = scenes
    for assign in ("3d", "image"):
        new, ref = DepthSegmenter(workspace=ws, assign=assign), _RefSegmenter(workspace=ws, assign=assign)
        calls = []
        for name in ("_thin_cores", "_merge_enclosed", "_clean_cores"):
            _spy(new, name, calls)
        for rgb, depth in frames:
            a, b = new(rgb, depth, cam), ref(rgb, depth, cam)
            assert len(a) > 0 and _same(a.masks, b.masks) and _same(a.scores, b.scores)
        assert {c[0] for c in calls} == ({"_thin_cores", "_merge_enclosed", "_clean_cores"} if assign == "3d"
                                         else {"_thin_cores", "_merge_enclosed"})
        for name, args in calls:  # each step on the inputs it met: the same labels
            got = getattr(DepthSegmenter, name)(new, *args)
            assert _same(got, getattr(_RefSegmenter, name)(ref, *args)), name


def _grid(H, W, z=0.01):
    """World points of a flat patch seen from above: pixel (y, x) at (x * 4 mm, 0.3 + y * 4 mm, z)."""
    pts = np.full((H, W, 3), z)
    pts[..., 0] = np.arange(W)[None, :] * 0.004
    pts[..., 1] = 0.3 + np.arange(H)[:, None] * 0.004
    return pts


def _blobs(rng, H=48, W=64, n=6):
    """A label image of n rectangles and points whose z jumps inside them (several 3D clusters per label)."""
    lab = np.zeros((H, W), np.int32)
    for k in range(1, n + 1):
        y, x = rng.integers(0, H - 4), rng.integers(0, W - 4)
        lab[y:y + rng.integers(2, 14), x:x + rng.integers(2, 16)] = k
    lab[rng.random((H, W)) < 0.05] = rng.integers(1, n + 1)  # speckle: isolated pixels of some label
    pts = _grid(H, W)
    if rng.random() < 0.5:
        pts[..., 2] = rng.choice([0.01, 0.02, 0.12], size=(H, W))
    return lab, pts


def test_clean_cores_matches_the_pairwise_graph_on_synthetic_labels():
    rng = np.random.default_rng(0)
    new, ref = DepthSegmenter(), _RefSegmenter()
    for _ in range(60):
        lab, pts = _blobs(rng)
        assert _same(new._clean_cores(lab, pts), ref._clean_cores(lab, pts))
    # ties: two equal 3D clusters of one component (the first pixel's is kept); isolated pixels only (no pair
    # within link at all: left as they are); a component with no pixel at all
    lab, pts = np.zeros((4, 12), np.int32), _grid(4, 12)
    lab[1, 0:3] = lab[1, 8:11] = 1
    pts[1, 8:11, 2] = 0.2
    lab[3, ::4] = 3
    out = new._clean_cores(lab, pts)
    assert _same(out, ref._clean_cores(lab, pts)) and (out[1, :3] == 1).all() and not out[1, 8:].any()
    assert (out[3, ::4] == 3).all()


def test_merge_enclosed_matches_the_reference_on_synthetic_pieces():
    rng = np.random.default_rng(1)
    new, ref = DepthSegmenter(), _RefSegmenter()
    for _ in range(30):
        lab, pts = _blobs(rng, n=8)
        lab[lab == 4] = 0  # an absent label: relabelled away
        fg = (lab > 0) | (rng.random(lab.shape) < 0.3)
        assert _same(new._merge_enclosed(lab, 8, fg, pts), ref._merge_enclosed(lab, 8, fg, pts))
    lab = np.zeros((30, 30), np.int32)
    lab[5:25, 5:25], lab[12:16, 12:16], lab[2:4, 27:29] = 1, 2, 3  # 2 enclosed by 1
    out = new._merge_enclosed(lab, 3, lab > 0, _grid(30, 30))
    assert _same(out, ref._merge_enclosed(lab, 3, lab > 0, _grid(30, 30))) and out.max() == 2


def test_thin_cores_match_the_reference_on_synthetic_pens():
    """Pens (1 px lines the opening removed) at random distances from a core and from each other: the ones
    within / beyond ``detached`` of other foreground, and pens within ``line_gap`` of each other (one core)."""
    rng = np.random.default_rng(6)
    new, ref = DepthSegmenter(), _RefSegmenter()
    kinds = set()
    for _ in range(40):
        pts = _grid(60, 80)
        fg = np.zeros((60, 80), bool)
        fg[5:20, 5:20] = True  # a core
        for _ in range(rng.integers(1, 4)):  # pens: rows or columns of 20-40 px
            y, x, n = rng.integers(0, 58), rng.integers(0, 50), rng.integers(20, 30)
            fg[y, x:x + n] = True if rng.random() < 0.5 else fg[y, x:x + n]
            if rng.random() < 0.5:
                fg[y:y + 2, x] = True  # a kink: 8-connected pieces
        pts[..., 2] = np.where(fg, 0.01 + 0.05 * rng.random(), 0.0)
        lab = np.where(fg & (np.arange(80)[None, :] < 20) & (np.arange(60)[:, None] < 20), 1, 0).astype(np.int32)
        a, b = new._thin_cores(lab, fg.astype(np.uint8), pts, fg), ref._thin_cores(lab, fg.astype(np.uint8), pts, fg)
        assert _same(a, b)
        kinds.add(int(a[0].max()))
    assert {1, 2} <= kinds  # some pens stayed with the core's foreground, some became cores


def test_geometry_matches_the_reference(scenes):
    cam, ws, frames = scenes
    spec = geometry.HeightmapSpec()
    other = Camera(width=64, height=48, pos=(0.1, -0.2, 0.9), target=(0.0, 0.4, -0.0))
    assert _same(other.rotation, _ref_rotation(other)) and not other.rotation.flags.writeable
    d = np.random.default_rng(2).random((48, 64)) * (np.random.default_rng(3).random((48, 64)) > 0.1)
    for depth in (d, d.astype(np.float32), (d * 1000).astype(np.uint16)):
        assert _same(other.backproject(depth), _ref_backproject(other, depth))
    seg = DepthSegmenter(workspace=ws)
    for rgb, depth in frames:
        pts, valid = geometry.world_points(depth, cam)
        assert _same(pts, _ref_backproject(cam, depth))
        assert _same(geometry.fit_table_plane(pts, valid, cam), _ref_fit_table_plane(pts, valid, cam))
        masks = seg(rgb, depth, cam).masks
        labels = np.zeros(depth.shape, np.int32)
        for i, m in enumerate(masks):
            labels[m] = i + 1
        assert _same(geometry.scene_heightmap(pts, valid, ws, spec, labels),
                     _ref_scene_heightmap(pts, valid, ws, spec, labels))
        for m in masks:
            p = pts[m & valid]
            assert _same(geometry.masked_points(pts, m & valid), p)
            assert _same(geometry.object_boxes(p, ws, camera_pos=cam.pos),
                         (_ref_object_box(p, ws), _ref_object_box(p, ws, cam.pos)))
            assert _same(geometry.object_box(p, ws, camera_pos=cam.pos), _ref_object_box(p, ws, cam.pos))
            assert _same(pixel_box(m), _ref_pixel_box(m))
    # heightmap ties (several points at a cell's max height: the last one's label) and NaN heights
    rng = np.random.default_rng(4)
    pts = np.c_[rng.uniform(-0.5, 0.5, 4000), rng.uniform(0, 0.7, 4000), rng.integers(0, 4, 4000) * 0.01].reshape(40, 100, 3)
    valid, labels = rng.random((40, 100)) < 0.9, rng.integers(0, 5, (40, 100)).astype(np.int32)
    assert _same(geometry.scene_heightmap(pts, valid, ws, spec, labels), _ref_scene_heightmap(pts, valid, ws, spec, labels))
    pts[3, 7, 2] = np.nan
    with np.errstate(invalid="ignore"):
        assert _same(geometry.scene_heightmap(pts, valid, ws, spec, labels),
                     _ref_scene_heightmap(pts, valid, ws, spec, labels))


def test_percentile0_is_np_percentile_bit_for_bit():
    rng = np.random.default_rng(5)
    qs = (0, 2.0, 5, 37.3, 50, 90, 95, 98.0, 100)
    for trial in range(300):
        n = int(rng.integers(1, 9)) if trial % 3 == 0 else int(rng.integers(9, 800))
        shape = (n,) if trial % 2 else (n, 3)
        a = [rng.normal(size=shape), rng.integers(-2, 3, shape).astype(float),
             np.where(rng.random(shape) < 0.5, 0.0, -0.0) + rng.integers(0, 2, shape),
             rng.choice([np.inf, -np.inf, 1.0, 0.0, -0.0], size=shape)][trial % 4]
        a = a[::2] if trial % 5 == 0 and n > 1 else a  # a strided view
        for q in qs:
            with np.errstate(invalid="ignore"):
                assert _same(geometry.percentile0(a, q), np.percentile(a, q, axis=0)), (shape, q)
    a = rng.normal(size=(30, 3))
    a[4, 1] = np.nan
    assert _same(geometry.percentile0(a, 98.0), np.percentile(a, 98.0, axis=0))


def test_masked_crop_and_encode_with_shared_points(scenes, monkeypatch):
    cam, ws, frames = scenes
    rgb, depth = frames[0]
    enc = SceneEncoder({"segmentation": "depth", "encoder": "none", "grasp": "analytic"}, workspace=ws)
    seg = enc.segmenter(rgb, depth, cam)  # back-projects on its own
    calls = []
    backproject = Camera.backproject
    monkeypatch.setattr(Camera, "backproject", lambda self, d: calls.append(1) or backproject(self, d))
    a = enc.encode(rgb, depth, cam)
    assert len(calls) == 1  # the segmenter got the encoder's points (exact depth: no filtered second pass)
    b = enc.encode(rgb, depth, cam, segmentation=seg)
    assert _same(a.masks, b.masks) and _same(a.grasps, b.grasps) and _same(a.heightmaps, b.heightmaps)
    assert a.objects == b.objects
    for m in a.masks:
        ys, xs = np.nonzero(m)
        v0, v1, u0, u1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
        side = int(np.ceil(max(v1 - v0, u1 - u0) * 1.2)) + 1
        top, left = (v0 + v1) // 2 - side // 2, (u0 + u1) // 2 - side // 2
        canvas = np.zeros((side, side, 3), np.uint8)
        rs, re, cs, ce = max(top, 0), min(top + side, m.shape[0]), max(left, 0), min(left + side, m.shape[1])
        canvas[rs - top:re - top, cs - left:ce - left] = np.where(m[rs:re, cs:ce, None], rgb[rs:re, cs:ce], 0)
        import cv2

        ref = cv2.resize(canvas, (64, 64), interpolation=cv2.INTER_AREA if side > 64 else cv2.INTER_LINEAR)
        assert _same(masked_crop(rgb, m, 64), ref)
