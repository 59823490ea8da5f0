"""Procedural 3D models of the SynHOTS instances: visual meshes, looks (materials, textures), collision.

Every instance of the catalogue gets an :class:`ObjectAsset` built by code (trimesh-free numpy
geometry, so it is deterministic and needs nothing from an asset hub): surfaces of revolution
("lathe") for cans, tubes, cups, bowls, plates, mugs and fruit, a swept tube for the banana, and
boxes for books, cartons, electronics, sponges and cutlery. Each part carries a look: a MuJoCo
material (rgba incl. transparency for glass, specular, shininess, reflectance) and, where it helps
recognition, a procedural texture (can and tube labels, book covers, keys, paper grain, sponge pores).

Collision geometry is a list of convex point clouds (MuJoCo takes their convex hulls): hollow
objects (bowls, cups, mugs) are decomposed analytically into a base and wall sectors so a gripper
can hold the wall; convex parts use their own hull.

The object frame has its origin at the centre of the axis-aligned bounding box of the visual
vertices, x along the catalogue's ``lx``, z up, and the model is scaled so that box equals the
catalogue ``dims`` exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from nsman.domain.catalogue import Catalogue, Instance, synhots

# ----------------------------------------------------------------------------------------------
# colours and materials

COLOR_RGB: dict[str, tuple[float, float, float]] = {
    "red": (0.78, 0.07, 0.07),
    "yellow": (0.96, 0.80, 0.08),
    "purple": (0.42, 0.14, 0.58),
    "pink": (0.96, 0.52, 0.68),
    "black": (0.05, 0.05, 0.06),
    "silver": (0.6, 0.62, 0.66),
    "orange": (0.98, 0.47, 0.04),
    "green": (0.13, 0.55, 0.16),
    "blue": (0.08, 0.22, 0.74),
    "white": (0.94, 0.94, 0.92),
}

# colours only the HOTS catalogue has (kept apart so SynHOTS's meta.json, which lists COLOR_RGB, is unchanged)
EXTRA_COLOR_RGB: dict[str, tuple[float, float, float]] = {
    "transparent": (0.86, 0.9, 0.93),  # clear glass: a pale tint under the glass material's alpha
}


def color_rgb(name: str) -> tuple[float, float, float]:
    """The rendered RGB of a catalogue colour (SynHOTS's ten, or a HOTS-only one)."""
    if name in COLOR_RGB:
        return COLOR_RGB[name]
    if name in EXTRA_COLOR_RGB:
        return EXTRA_COLOR_RGB[name]
    raise KeyError(f"colour {name!r} has no rendered RGB (known: {', '.join([*COLOR_RGB, *EXTRA_COLOR_RGB])})")


# MuJoCo material parameters per catalogue material (alpha is the rgba transparency)
MATERIAL_PARAMS: dict[str, dict[str, float]] = {
    "glass": dict(specular=0.9, shininess=0.95, reflectance=0.15, alpha=0.42),
    "metal": dict(specular=1.0, shininess=0.9, reflectance=0.25, alpha=1.0),
    "aluminium": dict(specular=0.8, shininess=0.75, reflectance=0.1, alpha=1.0),
    "ceramic": dict(specular=0.6, shininess=0.85, reflectance=0.05, alpha=1.0),
    "plastic": dict(specular=0.35, shininess=0.5, reflectance=0.0, alpha=1.0),
    "paper": dict(specular=0.03, shininess=0.05, reflectance=0.0, alpha=1.0),
    "organic": dict(specular=0.25, shininess=0.35, reflectance=0.0, alpha=1.0),
    "synthetic": dict(specular=0.0, shininess=0.0, reflectance=0.0, alpha=1.0),
}


@dataclass
class Look:
    """A MuJoCo material: colour, transparency, shading parameters and an optional RGB texture."""

    rgb: tuple[float, float, float]
    material: str = "plastic"
    texture: np.ndarray | None = None  # (H, W, 3) uint8; rgb is then white so the texture shows as is
    alpha: float | None = None  # overrides the material's alpha

    def params(self) -> dict[str, float]:
        p = dict(MATERIAL_PARAMS[self.material])
        if self.alpha is not None:
            p["alpha"] = self.alpha
        return p


@dataclass
class Part:
    name: str
    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) int, counter-clockwise seen from outside
    look: Look
    texcoord: np.ndarray | None = None  # (V, 2)


@dataclass
class ObjectAsset:
    instance: Instance
    parts: list[Part]
    hulls: list[np.ndarray]  # convex collision pieces, point clouds in the object frame
    mass: float
    rolling: bool = False  # round objects get rolling friction so they come to rest
    surface_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def vertices(self) -> np.ndarray:
        return np.concatenate([p.vertices for p in self.parts])


# ----------------------------------------------------------------------------------------------
# geometry builders (all return vertices, faces, texcoords)


def lathe(profile, n_seg: int = 32, phase: float = 0.0):
    """Surface of revolution about z of a profile [(r, z), ...] (r = 0 ends close the surface).

    Texture u runs around the axis, v along the profile's arc length (0 at its first point).
    """
    prof = np.asarray(profile, float)
    keep = np.r_[True, np.linalg.norm(np.diff(prof, axis=0), axis=1) > 1e-9]
    prof = prof[keep]  # consecutive duplicates would make zero-area faces
    m = len(prof)
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(prof, axis=0), axis=1))]
    vcoord = seg / max(seg[-1], 1e-9)
    ang = phase + np.linspace(0.0, 2 * np.pi, n_seg + 1)
    r, z = prof[:, 0][:, None], prof[:, 1][:, None]
    verts = np.stack([r * np.cos(ang)[None], r * np.sin(ang)[None], np.broadcast_to(z, (m, n_seg + 1))], -1)
    verts = verts.reshape(-1, 3)
    uv = np.stack(np.broadcast_arrays(np.linspace(0, 1, n_seg + 1)[None], vcoord[:, None]), -1).reshape(-1, 2)
    faces = []
    idx = lambda j, i: j * (n_seg + 1) + i  # noqa: E731
    for j in range(m - 1):
        pole_a, pole_b = prof[j, 0] < 1e-9, prof[j + 1, 0] < 1e-9
        for i in range(n_seg):
            a, b, c, d = idx(j, i), idx(j, i + 1), idx(j + 1, i + 1), idx(j + 1, i)
            if not pole_a:
                faces.append((a, b, c))
            if not pole_b:
                faces.append((a, c, d))
    faces = np.array(faces, int)
    # orient outward: the profile may run either way; flip if the signed volume is negative
    if _signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1]
    return verts, faces, uv


def _signed_volume(v, f) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def box(ext, centre=(0, 0, 0), uv_sides: bool = True):
    """Axis-aligned box with 24 vertices; each face maps the whole texture, or (uv_sides=False)
    only the top face does and the other faces sample the texture's corner pixel."""
    ex = np.asarray(ext, float) / 2
    c = np.asarray(centre, float)
    verts, faces, uvs = [], [], []
    # (normal axis, sign): face corners in CCW order seen from outside
    for axis in range(3):
        for sign in (-1, 1):
            u_ax, v_ax = [a for a in range(3) if a != axis]
            corners = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign * ex[axis]
                p[u_ax] = du * ex[u_ax]
                p[v_ax] = dv * ex[v_ax]
                corners.append(p + c)
            k = len(verts)
            verts += corners
            n = np.zeros(3)
            n[axis] = sign
            tri = [(k, k + 1, k + 2), (k, k + 2, k + 3)]
            e1, e2 = corners[1] - corners[0], corners[2] - corners[0]
            if np.dot(np.cross(e1, e2), n) < 0:
                tri = [(a, cc, b) for a, b, cc in tri]
            faces += tri
            if axis == 2 and sign == 1 or uv_sides:
                uvs += [(0, 0), (1, 0), (1, 1), (0, 1)]
            else:
                uvs += [(0.002, 0.002)] * 4
    return np.array(verts), np.array(faces, int), np.array(uvs, float)


def sweep(centre_line, radii, n_seg: int = 12):
    """A closed tube along a polyline with per-point radius (ends capped by single pole points)."""
    cl = np.asarray(centre_line, float)
    m = len(cl)
    tang = np.gradient(cl, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0])
    rings = []
    for k in range(m):
        t = tang[k]
        nrm = up - t * np.dot(up, t)
        nrm /= np.linalg.norm(nrm)
        bin_ = np.cross(t, nrm)
        ang = np.linspace(0, 2 * np.pi, n_seg + 1)
        rings.append(cl[k] + radii[k] * (np.cos(ang)[:, None] * nrm + np.sin(ang)[:, None] * bin_))
    verts = np.concatenate([cl[:1], np.concatenate(rings), cl[-1:]])
    uv = np.concatenate([[[0.5, 0.0]], np.array([[i / n_seg, k / (m - 1)] for k in range(m) for i in range(n_seg + 1)]), [[0.5, 1.0]]])
    faces = []
    ring = lambda k, i: 1 + k * (n_seg + 1) + i  # noqa: E731
    for i in range(n_seg):
        faces.append((0, ring(0, i + 1), ring(0, i)))
        faces.append((len(verts) - 1, ring(m - 1, i), ring(m - 1, i + 1)))
    for k in range(m - 1):
        for i in range(n_seg):
            a, b, c, d = ring(k, i), ring(k, i + 1), ring(k + 1, i + 1), ring(k + 1, i)
            faces += [(a, b, c), (a, c, d)]
    faces = np.array(faces, int)
    if _signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1]
    return verts, faces, uv


def torus_arc(major: float, minor: float, a0: float, a1: float, n_major: int = 12, n_minor: int = 10):
    """Part of a torus in the xz-plane (about the y axis), from angle a0 to a1, as a swept tube."""
    t = np.linspace(a0, a1, n_major)
    cl = np.stack([major * np.cos(t), np.zeros_like(t), major * np.sin(t)], 1)
    return sweep(cl, np.full(len(t), minor), n_minor)


def rotate(v: np.ndarray, axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    R = {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]
    return np.asarray(v, float) @ R.T


def lathe_sectors(profile, n_sectors: int, z_bands: int = 1, n_arc: int = 4) -> list[np.ndarray]:
    """Convex decomposition of a thin-walled surface of revolution: angular sectors x height bands."""
    prof = np.asarray(profile, float)
    zs = np.linspace(prof[:, 1].min(), prof[:, 1].max(), z_bands + 1)
    out = []
    for b in range(z_bands):
        lo, hi = zs[b] - 1e-9, zs[b + 1] + 1e-9
        sel = prof[(prof[:, 1] >= lo) & (prof[:, 1] <= hi)]
        # include interpolated crossing points so bands touch
        if len(sel) < 2:
            continue
        for k in range(n_sectors):
            ang = np.linspace(2 * np.pi * k / n_sectors, 2 * np.pi * (k + 1) / n_sectors, n_arc)
            pts = np.array([(r * math.cos(a), r * math.sin(a), z) for r, z in sel for a in ang])
            out.append(pts)
    return out


# ----------------------------------------------------------------------------------------------
# procedural textures (uint8 RGB images, deterministic per seed)


def _rgb8(c) -> np.ndarray:
    return (np.clip(np.asarray(c, float), 0, 1) * 255).astype(np.uint8)


def tex_flat(rgb, size=(64, 64), grain: float = 0.0, seed: int = 0) -> np.ndarray:
    h, w = size
    img = np.ones((h, w, 3)) * np.asarray(rgb, float)
    if grain:
        rng = np.random.default_rng(seed)
        img = img * (1 + grain * rng.standard_normal((h, w, 1)))
    return _rgb8(img)


def _blend(img, mask, rgb):
    img[mask] = np.asarray(rgb, float)


def _grid(h, w):
    yy, xx = np.mgrid[0:h, 0:w]
    return yy / h, xx / w


def tex_can(body, accent, v_side=(0.15, 0.85), size=(128, 256), wave_rgb=(1, 1, 1)) -> np.ndarray:
    """Can label: metal ends (v outside v_side), body colour with a wave stripe and a logo band."""
    h, w = size
    y, x = _grid(h, w)
    img = np.ones((h, w, 3)) * np.asarray(body, float)
    lo, hi = v_side
    t = (y - lo) / (hi - lo)
    wave = 0.5 + 0.12 * np.sin(2 * np.pi * 2 * x)
    _blend(img, np.abs(t - wave) < 0.05, wave_rgb)
    _blend(img, (np.abs(t - 0.72) < 0.08) & ((x * 4) % 1 < 0.6), accent)
    metal = (y < lo) | (y > hi)
    img[metal] = np.array(COLOR_RGB["silver"]) * (0.9 + 0.1 * np.sin(40 * y[metal]))[:, None]
    return _rgb8(img)


def tex_tube(body, v_side=(0.1, 0.88), size=(128, 256), lid=(0.2, 0.2, 0.2)) -> np.ndarray:
    """Pringles-style tube: metal bottom, body colour, white band, face oval, plastic lid."""
    h, w = size
    y, x = _grid(h, w)
    img = np.ones((h, w, 3)) * np.asarray(body, float)
    lo, hi = v_side
    t = (y - lo) / (hi - lo)
    _blend(img, np.abs(t - 0.78) < 0.05, (1, 1, 1))
    for cx in (0.25, 0.75):
        face = ((x - cx) / 0.08) ** 2 + ((t - 0.55) / 0.12) ** 2 < 1
        _blend(img, face, (0.98, 0.86, 0.68))
        _blend(img, face & (((x - cx) / 0.05) ** 2 + ((t - 0.62) / 0.03) ** 2 < 1), (0.25, 0.12, 0.05))
    _blend(img, np.abs(t - 0.3) < 0.06, np.asarray(body) * 0.55)
    img[y < lo] = COLOR_RGB["silver"]
    img[y > hi] = lid
    return _rgb8(img)


def tex_cover(rgb, motif: str, seed: int, size=(128, 96)) -> np.ndarray:
    """Book cover: colour, title band, author line and a motif."""
    h, w = size
    y, x = _grid(h, w)
    base = np.asarray(rgb, float)
    light = np.clip(base + 0.45 * (1 - base) if base.mean() < 0.8 else base * 0.55, 0, 1)
    img = np.ones((h, w, 3)) * base
    rng = np.random.default_rng(seed)
    img *= 1 + 0.05 * rng.standard_normal((h, w, 1))
    _blend(img, (np.abs(y - 0.15) < 0.06) & (np.abs(x - 0.5) < 0.38), light)
    _blend(img, (np.abs(y - 0.88) < 0.025) & (np.abs(x - 0.5) < 0.25), light)
    if motif == "stars":
        for _ in range(25):
            cy, cx = rng.uniform(0.3, 0.8), rng.uniform(0.05, 0.95)
            _blend(img, ((y - cy) * 40) ** 2 + ((x - cx) * 30) ** 2 < 1, (1, 1, 0.8))
        _blend(img, ((y - 0.55) / 0.12) ** 2 + ((x - 0.5) / 0.16) ** 2 < 1, light)
    elif motif == "bird":
        _blend(img, ((y - 0.55) / 0.12) ** 2 + ((x - 0.45) / 0.22) ** 2 < 1, light)
        _blend(img, ((y - 0.45) / 0.07) ** 2 + ((x - 0.68) / 0.09) ** 2 < 1, light)
    elif motif == "code":
        for k in range(8):
            ln = rng.uniform(0.3, 0.8)
            _blend(img, (np.abs(y - (0.32 + 0.055 * k)) < 0.015) & (x > 0.12 + 0.06 * (k % 3)) & (x < ln), light)
    elif motif == "eye":
        _blend(img, ((y - 0.55) / 0.13) ** 2 + ((x - 0.5) / 0.3) ** 2 < 1, light)
        _blend(img, ((y - 0.55) / 0.08) ** 2 + ((x - 0.5) / 0.1) ** 2 < 1, (0.1, 0.1, 0.1))
    elif motif == "lens":
        ring = ((y - 0.5) / 0.14) ** 2 + ((x - 0.45) / 0.19) ** 2
        _blend(img, (ring < 1) & (ring > 0.6), light)
        _blend(img, (np.abs((y - 0.62) - (x - 0.6) * 0.7) < 0.02) & (x > 0.6) & (x < 0.8), light)
    else:  # fruit
        _blend(img, ((y - 0.55) / 0.14) ** 2 + ((x - 0.5) / 0.19) ** 2 < 1, (0.95, 0.75, 0.2))
    return _rgb8(img)


def tex_keys(size=(64, 256)) -> np.ndarray:
    h, w = size
    y, x = _grid(h, w)
    img = np.ones((h, w, 3)) * 0.28
    key = ((x * 15) % 1 < 0.82) & ((y * 5) % 1 < 0.78) & (y > 0.02) & (x > 0.01)
    img[key] = 0.07
    legend = key & ((x * 15) % 1 > 0.3) & ((x * 15) % 1 < 0.45) & ((y * 5) % 1 > 0.3) & ((y * 5) % 1 < 0.45)
    img[legend] = 0.55
    space = (y > 0.8) & (x > 0.3) & (x < 0.65)
    img[space & ((y * 5) % 1 < 0.78)] = 0.07
    img[:2, :2] = 0.07  # corner pixel: side colour
    return _rgb8(img)


def tex_lid(rgb, logo: str, size=(96, 128)) -> np.ndarray:
    h, w = size
    y, x = _grid(h, w)
    base = np.asarray(rgb, float)
    img = np.ones((h, w, 3)) * base
    img *= (0.97 + 0.03 * np.sin(300 * x))[..., None]  # brushed finish
    if logo == "apple":
        _blend(img, ((y - 0.5) / 0.13) ** 2 + ((x - 0.5) / 0.1) ** 2 < 1, (0.97, 0.97, 0.97))
        _blend(img, ((y - 0.5) / 0.06) ** 2 + ((x - 0.6) / 0.04) ** 2 < 1, base)
    else:
        for dy in (-0.07, 0.07):
            for dx in (-0.05, 0.05):
                _blend(img, (np.abs(y - 0.5 - dy) < 0.06) & (np.abs(x - 0.5 - dx) < 0.045), (0.2, 0.55, 0.95))
    img[:2, :2] = base
    return _rgb8(img)


def tex_carton(body, accent, seed: int, size=(128, 128)) -> np.ndarray:
    """Juice box / milk carton label: body colour, white panel, fruit circle or band."""
    h, w = size
    y, x = _grid(h, w)
    img = np.ones((h, w, 3)) * np.asarray(body, float)
    rng = np.random.default_rng(seed)
    img *= 1 + 0.03 * rng.standard_normal((h, w, 1))
    _blend(img, (np.abs(y - 0.5) < 0.22) & (np.abs(x - 0.5) < 0.36), (1, 1, 1))
    _blend(img, ((y - 0.5) / 0.16) ** 2 + ((x - 0.5) / 0.2) ** 2 < 1, accent)
    _blend(img, (np.abs(y - 0.82) < 0.04) & (np.abs(x - 0.5) < 0.3), (1, 1, 1))
    return _rgb8(img)


def tex_pores(rgb, seed: int, size=(96, 96)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h, w = size
    img = np.ones((h, w, 3)) * np.asarray(rgb, float)
    img *= 1 + 0.12 * rng.standard_normal((h, w, 1))
    holes = rng.random((h, w)) < 0.07
    img[holes] *= 0.55
    return _rgb8(img)


def tex_skin(rgb, seed: int, blush=None, spots: float = 0.0, size=(64, 128)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h, w = size
    y, x = _grid(h, w)
    img = np.ones((h, w, 3)) * np.asarray(rgb, float)
    if blush is not None:
        k = (0.5 + 0.5 * np.cos(2 * np.pi * x)) * np.sin(np.pi * y)
        img = img * (1 - 0.6 * k[..., None]) + np.asarray(blush, float) * 0.6 * k[..., None]
    img *= 1 + 0.04 * rng.standard_normal((h, w, 1))
    if spots:
        img[rng.random((h, w)) < spots] *= 0.8
    return _rgb8(img)


def tex_bands(rgb, bands, size=(64, 128)) -> np.ndarray:
    """Texture by v bands: bands = [(v0, v1, rgb), ...] over a base colour (lathe profiles)."""
    h, w = size
    y, _ = _grid(h, w)
    img = np.ones((h, w, 3)) * np.asarray(rgb, float)
    for v0, v1, c in bands:
        img[(y >= v0) & (y < v1)] = c
    return _rgb8(img)


# ----------------------------------------------------------------------------------------------
# shapes


def _part(name, geo, look) -> Part:
    v, f, uv = geo
    return Part(name, np.asarray(v, float), np.asarray(f, int), look, None if uv is None else np.asarray(uv, float))


def _profile_v(profile, z0) -> float:
    """Arc-length fraction of the first profile point with z >= z0 (for texture bands)."""
    prof = np.asarray(profile, float)
    return _vidx(prof, int(np.argmax(prof[:, 1] >= z0)))


def _vidx(profile, i: int) -> float:
    """Arc-length fraction (texture v) of profile point i."""
    prof = np.asarray(profile, float)
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(prof, axis=0), axis=1))]
    return float(seg[i] / seg[-1])


def shell_profile(outer, thickness: float, base: float):
    """Thick-walled vessel: outer wall [(r, z)] from bottom to rim, then the inner wall back down."""
    outer = [(0.0, 0.0)] + list(outer)
    rim_r, rim_z = outer[-1]
    inner = []
    for r, z in reversed(outer[1:]):
        zi = max(z, base)
        inner.append((max(r - thickness, 0.0), zi))
    inner.append((0.0, base))
    return outer + [(rim_r - thickness / 2, rim_z + thickness * 0.3)] + inner


# One builder per shape (or per family sharing a profile), registered by name: build_shape looks the
# instance's shape up in SHAPE_BUILDERS (clevr-dataset-gen's handler dict is the model). A builder
# takes (instance, seed) and returns raw parts (roughly at catalogue scale), explicit collision
# hulls (None: one hull per part) and whether the object rolls.

ShapeBuild = tuple[list[Part], list[np.ndarray] | None, bool]
ShapeBuilder = Callable[[Instance, int], ShapeBuild]
SHAPE_BUILDERS: dict[str, ShapeBuilder] = {}


def shape(*names: str) -> Callable[[ShapeBuilder], ShapeBuilder]:
    """Register the decorated builder for the named shapes."""

    def register(fn: ShapeBuilder) -> ShapeBuilder:
        for name in names:
            if name in SHAPE_BUILDERS:
                raise ValueError(f"shape {name!r} already has a builder ({SHAPE_BUILDERS[name].__name__})")
            SHAPE_BUILDERS[name] = fn
        return fn

    return register


def build_shape(inst: Instance, seed: int) -> ShapeBuild:
    """Raw parts (roughly at catalogue scale), explicit collision hulls (None: hull per part), rolling."""
    builder = SHAPE_BUILDERS.get(inst.shape)
    if builder is None:
        raise ValueError(f"instance {inst.name!r}: no builder for shape {inst.shape!r}; known shapes: {', '.join(sorted(SHAPE_BUILDERS))}")
    return builder(inst, seed)


def _main_look(inst: Instance) -> Look:
    return Look(color_rgb(inst.color), inst.material)


@shape("box")
def _box(inst: Instance, seed: int) -> ShapeBuild:
    """The catalogue's default shape (every HOTS instance): a plain box."""
    return [_part("body", box(inst.dims), _main_look(inst))], None, False


# fruit: a lathe profile on the unit scale, a skin texture, and a stem (apple, pear) or calyx (orange)


def _fruit(inst: Instance, prof, look: Look, lying: bool = False) -> ShapeBuild:
    v, f, uv = lathe(prof, 24)
    if lying:
        v = rotate(v - [0, 0, 0.5], "y", np.pi / 2)
    parts = [_part("body", (v, f, uv), look)]
    top = v[:, 2].max()
    if inst.shape in ("apple", "pear"):
        parts.append(_part("stem", lathe([(0, 0), (0.03, 0), (0.02, 0.18), (0, 0.18)], 8), Look((0.35, 0.2, 0.08), "organic")))
        parts[-1].vertices += [0.01, 0, top - 0.06]
    elif inst.name == "orange":
        parts.append(_part("calyx", lathe([(0, 0), (0.06, 0), (0.05, 0.02), (0, 0.02)], 10), Look((0.3, 0.45, 0.1), "organic")))
        parts[-1].vertices += [0, 0, top - 0.012]
    return parts, None, True


@shape("apple")
def _apple(inst: Instance, seed: int) -> ShapeBuild:
    t = np.linspace(0, 1, 16)
    phi = np.pi * t
    r = 0.5 * np.sin(phi) * (1 + 0.12 * np.sin(phi) - 0.1 * t)
    z = 0.5 * (1 - np.cos(phi))
    z[-1] -= 0.06
    z[0] += 0.04
    look = Look((1, 1, 1), inst.material, tex_skin(color_rgb(inst.color), seed, blush=(0.95, 0.75, 0.2), spots=0.01))
    return _fruit(inst, list(zip(r, z)), look)


@shape("pear")
def _pear(inst: Instance, seed: int) -> ShapeBuild:
    # round bulb, concave neck, small dome on top
    bulb = [(0.5 * math.sin(a), 0.5 - 0.5 * math.cos(a)) for a in np.linspace(0, np.pi / 2, 8)]
    neck = [(0.16 + 0.34 * (1 - t) ** 2, 0.5 + 0.8 * t) for t in np.linspace(0.1, 1, 8)]
    dome = [(0.16 * math.cos(a), 1.3 + 0.12 * math.sin(a)) for a in np.linspace(0.3, np.pi / 2, 4)]
    prof = bulb + neck + dome
    prof[-1] = (0.0, prof[-1][1])
    look = Look((1, 1, 1), inst.material, tex_skin(color_rgb(inst.color), seed, blush=(0.72, 0.8, 0.2), spots=0.04))
    return _fruit(inst, prof, look)


@shape("sphere", "lemon")
def _round_fruit(inst: Instance, seed: int) -> ShapeBuild:
    """Sphere (orange, peach, ...) or, pointed at both ends and lying down, a lemon."""
    t = np.linspace(0, 1, 16)
    phi = np.pi * t
    sharp = 0.35 if inst.shape == "lemon" else 0.0
    r = 0.5 * np.sin(phi) ** (1 + sharp)
    z = 0.5 * (1 - np.cos(phi))
    blush = (0.9, 0.25, 0.25) if inst.name == "peach" else None
    spots = 0.12 if inst.name == "orange" else 0.02
    look = Look((1, 1, 1), inst.material, tex_skin(color_rgb(inst.color), seed, blush=blush, spots=spots))
    return _fruit(inst, list(zip(r, z)), look, lying=inst.shape == "lemon")


@shape("banana")
def _banana(inst: Instance, seed: int) -> ShapeBuild:
    s = np.linspace(0, 1, 16)
    cl = np.stack([s - 0.5, 0.18 * (1 - (2 * s - 1) ** 2), 0.06 * (2 * s - 1) ** 2], 1)
    radii = 0.11 * np.sin(np.pi * np.clip(s * 0.94 + 0.03, 0, 1)) ** 0.5
    radii[-2:] = 0.025
    tex = tex_bands(color_rgb(inst.color), [(0.0, 0.05, (0.25, 0.2, 0.08)), (0.9, 1.01, (0.25, 0.2, 0.08))])
    v, f, uv = sweep(cl, radii, 5)
    parts = [_part("body", (v, f, uv), Look((1, 1, 1), inst.material, tex))]
    hulls = [v[(uv[:, 1] >= a - 1e-6) & (uv[:, 1] <= b + 1e-6)] for a, b in ((0, 0.34), (0.33, 0.67), (0.66, 1))]
    return parts, hulls, False


# vessels and cylinders: one lathe body at catalogue scale; hollow ones are decomposed into a base
# disc and wall sectors, closed ones (plate, can, tube) use their own hull


def _base_disc(rings) -> np.ndarray:
    """Collision piece of a vessel's base: 12 points on each (r, z) ring."""
    return np.array([(r * math.cos(a), r * math.sin(a), z) for r, z in rings for a in np.linspace(0, 2 * np.pi, 12)])


def _lathe_body(prof, look: Look, n_seg: int = 36, phase: float = 0.0) -> list[Part]:
    return [_part("body", lathe(prof, n_seg, phase=phase), look)]


@shape("bowl")
def _bowl(inst: Instance, seed: int) -> ShapeBuild:
    lx, _, lz = inst.dims
    R = lx / 2
    t = np.linspace(0, 1, 9)
    outer = [(R * (0.45 + 0.55 * math.sin(a * math.pi / 2)), lz * (1 - math.cos(a * math.pi / 2))) for a in t]
    outer = [(R * 0.42, 0.0), (R * 0.42, lz * 0.04)] + outer[1:]
    prof = shell_profile(outer, 0.006, 0.008)
    hulls = [_base_disc([(R * 0.42, 0), (R * 0.42, 0.008)])] + lathe_sectors(outer[1:], 12, 2)
    return _lathe_body(prof, _main_look(inst)), hulls, False


@shape("plate")
def _plate(inst: Instance, seed: int) -> ShapeBuild:
    lx, _, lz = inst.dims
    R = lx / 2
    outer = [(R * 0.55, 0.0), (R * 0.6, lz * 0.3), (R * 0.72, lz * 0.35), (R * 0.97, lz * 0.9), (R, lz)]
    prof = shell_profile(outer, 0.004, lz * 0.35)
    return _lathe_body(prof, _main_look(inst)), None, False


@shape("cup", "cup_hex", "cup_tall")
def _cup(inst: Instance, seed: int) -> ShapeBuild:
    """Tapered cup; cup_hex has six facets, cup_tall (a takeaway cup) a sleeve band and a lid."""
    lx, _, lz = inst.dims
    R = lx / 2
    taper = 0.8 if inst.shape != "cup_hex" else 0.9
    outer = [(R * taper, 0.0), (R * (taper + 0.02), lz * 0.05)] + [(R * (taper + (1 - taper) * t), lz * t) for t in np.linspace(0.1, 1, 6)]
    thick = 0.004 if inst.shape == "cup_tall" else 0.005
    prof = shell_profile(outer, thick, lz * 0.08)
    if inst.shape == "cup_tall":
        vb = _profile_v(prof, lz * 0.35), _profile_v(prof, lz * 0.7)
        look = Look((1, 1, 1), inst.material, tex_bands(color_rgb(inst.color), [(vb[0], vb[1], (0.55, 0.4, 0.25))]))
    else:
        look = _main_look(inst)
    hulls = [_base_disc([(R * taper, 0), (R * taper, lz * 0.08)])] + lathe_sectors(outer[1:], 10, 2)
    n_seg, phase = (6, np.pi / 6) if inst.shape == "cup_hex" else (36, 0.0)
    parts = _lathe_body(prof, look, n_seg, phase)
    if inst.shape == "cup_tall":  # lid
        lid = lathe([(0, lz), (R * 1.02, lz), (R * 1.02, lz + 0.008), (R * 0.9, lz + 0.012), (0, lz + 0.012)], 36)
        parts.append(_part("lid", lid, Look((0.9, 0.9, 0.88), "plastic")))
        hulls.append(lid[0])
    return parts, hulls, False


@shape("mug")
def _mug(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, lz = inst.dims
    R = ly / 2
    outer = [(R * 0.92, 0.0), (R * 0.97, lz * 0.04)] + [(R, lz * t) for t in (0.12, 0.5, 1.0)]
    prof = shell_profile(outer, 0.005, lz * 0.06)
    hulls = [_base_disc([(R * 0.92, 0), (R, lz * 0.06)])] + lathe_sectors(outer[1:], 10, 1)
    parts = _lathe_body(prof, _main_look(inst))
    hx = lx - 2 * R
    major = lz * 0.28
    minor = min(0.007, hx / 3)
    hv, hf, huv = torus_arc(major, minor, -np.pi / 2, np.pi / 2, 14, 10)
    hv = hv * [max(hx - minor, 0.005) / major, 1, 1] + [R - 0.003, 0, lz * 0.55]
    parts.append(_part("handle", (hv, hf, huv), _main_look(inst)))
    n = len(hv) - 2
    for k in range(3):
        hulls.append(hv[1:-1][int(k * n / 3): int((k + 1) * n / 3) + 12])
    return parts, hulls, False


_CAN_ACCENT = {"can_coke": (1, 1, 1), "can_coke_zero": (0.85, 0.05, 0.05), "can_pepsi": (0.85, 0.1, 0.1),
              "can_fanta": (0.1, 0.3, 0.8), "can_sprite": (0.95, 0.85, 0.1)}


@shape("can")
def _can(inst: Instance, seed: int) -> ShapeBuild:
    lx, _, lz = inst.dims
    R = lx / 2
    prof = [(0, 0.004), (R * 0.8, 0.004), (R * 0.85, 0.0), (R * 0.95, 0.006), (R, 0.015), (R, lz * 0.88),
            (R * 0.8, lz * 0.98), (R * 0.82, lz), (R * 0.75, lz * 0.99), (0, lz * 0.99)]
    lo, hi = _vidx(prof, 4), _vidx(prof, 5)
    accent = _CAN_ACCENT.get(inst.name, (1, 1, 1))
    wave = (0.85, 0.05, 0.05) if inst.name == "can_coke_zero" else (1, 1, 1)
    look = Look((1, 1, 1), inst.material, tex_can(color_rgb(inst.color), accent, (lo, hi), wave_rgb=wave))
    return _lathe_body(prof, look), None, False


@shape("tube")
def _tube(inst: Instance, seed: int) -> ShapeBuild:
    lx, _, lz = inst.dims
    R = lx / 2
    rgb = color_rgb(inst.color)
    prof = [(0, 0), (R * 0.97, 0), (R * 0.97, lz * 0.95), (R, lz * 0.955), (R, lz), (0, lz)]
    lo, hi = _vidx(prof, 1), _vidx(prof, 2)
    look = Look((1, 1, 1), inst.material, tex_tube(rgb, (lo, hi), lid=np.clip(np.asarray(rgb) * 0.6, 0, 1)))
    return _lathe_body(prof, look), None, False


# writing tools: a lathe body lying along x, with a clip


def _stick(inst: Instance, prof, tex: np.ndarray) -> Part:
    v, f, uv = lathe(prof, 16)
    v = rotate(v - [0, 0, inst.dims[0] / 2], "y", np.pi / 2)
    return _part("body", (v, f, uv), Look((1, 1, 1), inst.material, tex))


@shape("marker")
def _marker(inst: Instance, seed: int) -> ShapeBuild:
    L, D = inst.dims[:2]
    r = D / 2
    rgb = color_rgb(inst.color)
    prof = [(0, 0), (r * 0.5, 0), (r * 0.7, L * 0.04), (r * 0.9, L * 0.05), (r * 0.9, L * 0.62), (r, L * 0.63), (r, L), (0, L)]
    v0 = _profile_v(prof, L * 0.3)
    v1 = _profile_v(prof, L * 0.55)
    vc = _profile_v(prof, L * 0.63)
    tex = tex_bands((0.95, 0.95, 0.95), [(0, v0 - 0.1, rgb), (v0, v1, rgb), (vc, 1.01, rgb)])
    clip = box((L * 0.2, r * 0.3, r * 0.35), (-L * 0.3, 0, r * 1.05))
    return [_stick(inst, prof, tex), _part("clip", clip, _main_look(inst))], None, False


@shape("pen")
def _pen(inst: Instance, seed: int) -> ShapeBuild:
    L, D = inst.dims[:2]
    r = D / 2
    prof = [(0, 0), (r * 0.2, 0), (r * 0.85, L * 0.1), (r * 0.85, L * 0.12), (r * 0.8, L * 0.13), (r * 0.8, L * 0.96), (r * 0.6, L), (0, L)]
    vt = _profile_v(prof, L * 0.12)
    tex = tex_bands(color_rgb(inst.color), [(0, vt, COLOR_RGB["silver"])])
    clip = box((L * 0.3, r * 0.4, r * 0.5), (-L * 0.3, 0, r * 0.95))
    return [_stick(inst, prof, tex), _part("clip", clip, Look(COLOR_RGB["silver"], "metal"))], None, False


# cutlery: boxes (and a lathe) lying flat, x along the handle


@shape("knife")
def _knife(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, t = inst.dims
    steel = (0.45, 0.46, 0.5)
    handle = box((lx * 0.45, ly * 0.75, t), (-lx * 0.275, 0, 0))
    blade = box((lx * 0.55, ly * 0.9, t * 0.3), (lx * 0.225, ly * 0.05, -t * 0.35))
    tip = lathe([(0, 0), (ly * 0.45, 0), (ly * 0.45, t * 0.3), (0, t * 0.3)], 16)
    tip[0][:, 0] += lx * 0.5 - ly * 0.45
    tip[0][:, 1] += ly * 0.05
    tip[0][:, 2] -= t * 0.5
    parts = [_part("handle", handle, Look(color_rgb(inst.color), "plastic")), _part("blade", blade, Look(steel, "metal")),
             _part("tip", tip, Look(steel, "metal"))]
    return parts, None, False


@shape("fork")
def _fork(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, t = inst.dims
    main = _main_look(inst)
    handle = box((lx * 0.6, ly * 0.45, t * 0.35), (-lx * 0.2, 0, -t * 0.3))
    neck = box((lx * 0.12, ly * 0.9, t * 0.35), (lx * 0.15, 0, -t * 0.2))
    parts = [_part("handle", handle, main), _part("neck", neck, main)]
    for k in range(4):
        tine = box((lx * 0.29, ly * 0.13, t * 0.3), (lx * 0.355, ly * (-0.39 + 0.26 * k), t * 0.1))
        parts.append(_part(f"tine{k}", tine, main))
    return parts, None, False


@shape("spoon")
def _spoon(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, t = inst.dims
    main = _main_look(inst)
    handle = box((lx * 0.62, ly * 0.3, t * 0.3), (-lx * 0.19, 0, t * 0.1))
    bowl_prof = [(0, 0), (0.3, 0.02), (0.48, 0.12), (0.5, 0.2), (0.0, 0.2)]
    bv, bf, buv = lathe(bowl_prof, 20)
    bv = bv * [lx * 0.4 / 1.0 * 2, ly * 2, t * 0.6 / 0.2] + [lx * 0.3, 0, -t * 0.5]
    return [_part("handle", handle, main), _part("bowl", (bv, bf, buv), main)], None, False


@shape("scissors")
def _scissors(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, lz = inst.dims
    ring_look = _main_look(inst)
    blade_look = Look(COLOR_RGB["silver"], "metal")
    parts = []
    hulls = []
    for k, sy in enumerate((-1, 1)):
        tv, tf, tuv = torus_arc(ly * 0.2, lz * 0.35, 0, 2 * np.pi, 16, 8)
        tv = rotate(tv, "x", np.pi / 2) * [1.3, 1, 1] + [-lx * 0.3, sy * ly * 0.24, 0]
        parts.append(_part(f"ring{k}", (tv, tf, tuv), ring_look))
        hulls.append(tv)
        bl = box((lx * 0.55, ly * 0.12, lz * 0.25), (lx * 0.2, sy * ly * 0.04, sy * lz * 0.13))
        bv = rotate(bl[0], "z", -sy * 0.08)
        parts.append(_part(f"blade{k}", (bv, bl[1], bl[2]), blade_look))
        hulls.append(bv)
    return parts, hulls, False


_BOOK_MOTIF = {"book_scifi": "stars", "book_animals": "bird", "book_coding": "code", "book_cv": "eye",
              "book_mystery": "lens", "book_ripe": "fruit"}


@shape("book")
def _book(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, lz = inst.dims
    rgb, mat = color_rgb(inst.color), inst.material
    c = 0.003
    cover = Look((1, 1, 1), mat, tex_cover(rgb, _BOOK_MOTIF.get(inst.name, "stars"), seed))
    pages = Look((0.96, 0.94, 0.86), "paper", tex_flat((0.96, 0.94, 0.86), grain=0.05, seed=seed + 1))
    plain = Look(rgb, mat)
    parts = [
        _part("bottom", box((lx, ly, c), (0, 0, -lz / 2 + c / 2)), plain),
        _part("top", box((lx, ly, c), (0, 0, lz / 2 - c / 2), uv_sides=False), cover),
        _part("spine", box((c * 2, ly, lz), (-lx / 2 + c, 0, 0)), plain),
        _part("pages", box((lx - 4 * c, ly - 2 * c, lz - 2 * c), (c, 0, 0)), pages),
    ]
    return parts, [box((lx, ly, lz))[0]], False


_JUICE_ACCENT = {"juice_apple": (0.8, 0.1, 0.1), "juice_mango": (0.95, 0.75, 0.1), "juice_lemon": (0.95, 0.95, 0.3),
                "juice_berry": (0.6, 0.05, 0.3)}


@shape("carton")
def _carton(inst: Instance, seed: int) -> ShapeBuild:
    """Juice box with a straw."""
    lx, ly, lz = inst.dims
    accent = _JUICE_ACCENT.get(inst.name, (1, 1, 1))
    body = box((lx, ly, lz * 0.93), (0, 0, -lz * 0.035))
    straw = lathe([(0, 0), (0.003, 0), (0.003, lz * 0.07), (0, lz * 0.07)], 8)
    straw[0][:] += [lx * 0.25, 0, lz * 0.43]
    parts = [_part("body", body, Look((1, 1, 1), inst.material, tex_carton(color_rgb(inst.color), accent, seed))),
             _part("straw", straw, Look((0.95, 0.95, 0.95), "plastic"))]
    return parts, [body[0]], False


@shape("carton_gable")
def _carton_gable(inst: Instance, seed: int) -> ShapeBuild:
    """Milk carton: box body, gable roof, fin and a screw cap."""
    lx, ly, lz = inst.dims
    rgb, mat = color_rgb(inst.color), inst.material
    hb = lz * 0.78
    body = box((lx, ly, hb), (0, 0, hb / 2))
    # gable roof: a prism along y plus a fin
    g = np.array([[-lx / 2, -ly / 2, hb], [lx / 2, -ly / 2, hb], [0, -ly / 2, lz * 0.95],
                  [-lx / 2, ly / 2, hb], [lx / 2, ly / 2, hb], [0, ly / 2, lz * 0.95]])
    gf = np.array([[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [0, 3, 5], [0, 5, 2], [1, 2, 5], [1, 5, 4]])
    if _signed_volume(g, gf) < 0:
        gf = gf[:, ::-1]
    fin = box((0.004, ly, lz * 0.06), (0, 0, lz * 0.97))
    cap = lathe([(0, 0), (0.012, 0), (0.012, 0.012), (0, 0.012)], 16)
    cap[0][:] = rotate(cap[0], "y", -np.pi / 4) + [lx * 0.2, 0, lz * 0.86]
    tex = tex_carton(rgb, (0.15, 0.35, 0.85), seed)
    parts = [_part("body", body, Look((1, 1, 1), mat, tex)),
             _part("gable", (g, gf, None), Look(rgb, mat)),
             _part("fin", fin, Look(rgb, mat)),
             _part("cap", cap, Look((0.15, 0.35, 0.85), "plastic"))]
    return parts, [body[0], g, fin[0]], False


@shape("keyboard")
def _keyboard(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, lz = inst.dims
    base = box((lx, ly, lz * 0.6), (0, 0, -lz * 0.2))
    top = box((lx * 0.97, ly * 0.92, lz * 0.4), (0, 0, lz * 0.3), uv_sides=False)
    parts = [_part("base", base, _main_look(inst)), _part("keys", top, Look((1, 1, 1), inst.material, tex_keys()))]
    return parts, [base[0], top[0]], False


@shape("laptop")
def _laptop(inst: Instance, seed: int) -> ShapeBuild:
    lx, ly, lz = inst.dims
    logo = "apple" if inst.name == "laptop_mac" else "windows"
    base = box((lx, ly, lz * 0.52), (0, 0, -lz * 0.24))
    lid = box((lx * 0.995, ly * 0.99, lz * 0.44), (0, 0, lz * 0.28), uv_sides=False)
    hinge = box((lx * 0.9, 0.004, lz * 0.5), (0, ly / 2 - 0.002, 0))
    parts = [_part("base", base, _main_look(inst)), _part("lid", lid, Look((1, 1, 1), inst.material, tex_lid(color_rgb(inst.color), logo))),
             _part("hinge", hinge, Look((0.1, 0.1, 0.1), "plastic"))]
    return parts, [base[0], lid[0]], False


@shape("mouse")
def _mouse(inst: Instance, seed: int) -> ShapeBuild:
    zz = np.linspace(0, 1, 10)
    prof = [(0, 0)] + [(0.5 * math.cos(0.5 * math.pi * z) ** 0.7 if z < 1 else 0.0, z) for z in zz]
    prof[1] = (0.46, 0.0)
    v, f, uv = lathe(prof, 28)
    v = v * [1, 1, 1]
    # egg-shaped footprint: narrower at the front (+y)
    v[:, 0] *= 1 - 0.15 * (v[:, 1] / 0.5)
    parts = [_part("body", (v, f, uv), _main_look(inst))]
    wheel = lathe([(0, -0.04), (0.09, -0.04), (0.09, 0.04), (0, 0.04)], 12)
    wheel[0][:] = rotate(wheel[0], "y", np.pi / 2) + [0, 0.18, 0.86]
    seam = box((0.015, 0.3, 0.04), (0, 0.25, 0.86))
    parts += [_part("wheel", wheel, Look((0.2, 0.2, 0.22), "plastic")), _part("seam", seam, Look((0.55, 0.55, 0.55), "plastic"))]
    return parts, [v], False


@shape("sponge")
def _sponge(inst: Instance, seed: int) -> ShapeBuild:
    body = box(inst.dims)
    return [_part("body", body, Look((1, 1, 1), inst.material, tex_pores(color_rgb(inst.color), seed)))], None, False


# HOTS-only shapes (nsman/domain/data/hots_sim_shapes.tsv): a desk monitor and a stapler, boxes at catalogue scale


@shape("monitor")
def _monitor(inst: Instance, seed: int) -> ShapeBuild:
    """Flat-panel monitor on a stand: base plate, neck, panel with a dark screen facing -y."""
    lx, ly, lz = inst.dims
    body = _main_look(inst)
    base = box((lx * 0.45, ly, lz * 0.03), (0, 0, lz * 0.015))
    neck = box((lx * 0.07, ly * 0.2, lz * 0.45), (0, ly * 0.15, lz * 0.25))
    panel = box((lx, ly * 0.17, lz * 0.7), (0, -ly * 0.035, lz * 0.65))
    screen = box((lx * 0.94, 0.002, lz * 0.62), (0, -ly * 0.12 - 0.001, lz * 0.655))
    parts = [_part("base", base, body), _part("neck", neck, body), _part("panel", panel, body),
             _part("screen", screen, Look((0.07, 0.08, 0.11), "glass", alpha=1.0))]
    return parts, None, False


@shape("stapler")
def _stapler(inst: Instance, seed: int) -> ShapeBuild:
    """Desk stapler lying along x: base, a top arm above a gap at the front, a hinge block at the back."""
    lx, ly, lz = inst.dims
    body = _main_look(inst)
    base = box((lx, ly, lz * 0.28), (0, 0, lz * 0.14))
    hinge = box((lx * 0.14, ly * 0.8, lz * 0.55), (-lx * 0.43, 0, lz * 0.475))
    arm = box((lx * 0.96, ly * 0.85, lz * 0.55), (lx * 0.02, 0, lz * 0.725))
    strip = box((lx * 0.7, ly * 0.3, lz * 0.02), (lx * 0.1, 0, lz * 0.29))
    parts = [_part("base", base, body), _part("hinge", hinge, Look(color_rgb("silver"), "metal")),
             _part("arm", arm, body), _part("strip", strip, Look(color_rgb("silver"), "metal"))]
    return parts, [base[0], hinge[0], arm[0]], False


DENSITY = {  # rough kg / m^3 of the bounding box (hollow objects are light)
    "bowl": 250, "plate": 400, "cup": 150, "cup_hex": 150, "cup_tall": 60, "mug": 300, "can": 350,
    "tube": 120, "book": 600, "carton": 500, "carton_gable": 400, "keyboard": 350, "laptop": 800,
    "mouse": 300, "sponge": 50, "banana": 700, "fork": 1500, "knife": 1500, "spoon": 1500,
    "marker": 500, "pen": 600, "scissors": 800, "monitor": 120, "stapler": 700,
}


def build_asset(inst: Instance, seed: int = 0) -> ObjectAsset:
    """The scaled, centred model of one catalogue instance (deterministic in ``seed``)."""
    parts, hulls, rolling = build_shape(inst, seed)
    allv = np.concatenate([p.vertices for p in parts])
    lo, hi = allv.min(0), allv.max(0)
    scale = np.asarray(inst.dims, float) / np.maximum(hi - lo, 1e-9)
    centre = (lo + hi) / 2

    def tf(v):
        return (np.asarray(v, float) - centre) * scale

    for p in parts:
        p.vertices = tf(p.vertices)
    hull_list = [tf(h) for h in hulls] if hulls is not None else [p.vertices for p in parts]
    vol = float(np.prod(inst.dims))
    mass = max(0.01, DENSITY.get(inst.shape, 700) * vol)
    pts = surface_samples(parts, seed)
    return ObjectAsset(inst, parts, hull_list, mass, rolling, pts)


def surface_samples(parts: list[Part], seed: int, spacing: float = 0.0015) -> np.ndarray:
    """Area-weighted random points on the visual surface (about one per ``spacing``^2) plus all
    vertices: dense enough that every 3 mm heightmap cell of a face holds a point."""
    rng = np.random.default_rng(seed)
    tris = np.concatenate([p.vertices[p.faces] for p in parts])
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    n = int(min(80_000, max(2_000, area.sum() / spacing**2)))
    idx = rng.choice(len(tris), size=n, p=area / area.sum())
    a, b = rng.random((2, n, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    t = tris[idx]
    pts = t[:, 0] + a * (t[:, 1] - t[:, 0]) + b * (t[:, 2] - t[:, 0])
    return np.concatenate([pts, np.concatenate([p.vertices for p in parts])])


@lru_cache(maxsize=4)
def catalogue_assets(catalogue: Catalogue | None = None) -> tuple[ObjectAsset, ...]:
    cat = catalogue or synhots()
    return tuple(build_asset(inst, seed=k) for k, inst in enumerate(cat))
