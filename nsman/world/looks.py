"""Scene looks: lighting, table surface, camera pose, material variation and sensor noise of a domain.

A :class:`SceneLook` is everything about a rendered scene's appearance that is not the objects' geometry,
names or attributes. ``LOOKS["synhots"]`` is the look SynHOTS has always had (its values are the constants
the renderer used before looks existed, so SynHOTS datasets render byte for byte as before: that look has
no per-scene variation and no noise, and none of the code behind those options runs for it).
``LOOKS["hots"]`` is the HOTS-like stand-in domain's (``configs/data/hots_sim.yaml``), deliberately unlike
SynHOTS so that a grounder trained on SynHOTS meets a domain shift:

- lighting: a warm key light from the side and a dimmer ambient, varying per scene in direction,
  intensity and colour temperature (3,800-6,000 K: a mild warm cast, as left by a camera's
  white balance);
- table: four surfaces instead of one wood texture, one per HOTS scene kind (``table`` pale birch,
  ``kitchen`` speckled stone, ``office`` dark grey laminate, ``mix`` a woven cloth); the kind of scene
  ``index`` is ``kinds[index % 4]``, so every split holds the kinds in equal shares;
- objects: per scene and object, specular and shininess scaled and the colour tinted a few per cent per
  channel (an object's colour name never changes);
- camera: higher and steeper (nearly top-down, as the ``top`` of HOTS's scene names), the 45 degree
  vertical field of view of an ASUS Xtion;
- sensor: Gaussian depth noise with standard deviation ``depth_noise * z**2`` (z in metres), dropped
  pixels (random holes and depth edges) written as 0 = no return, and mild RGB noise.

Per-scene draws come from their own random stream (:func:`look_rng`), never from the layout's, so the
layouts of two datasets with the same seed are the same whatever their looks.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass

import numpy as np

from nsman.checkpoint import ConfigError
from nsman.scene.camera import Camera

KELVIN_NEUTRAL = 6500.0


@dataclass(frozen=True)
class TableSurface:
    """One table-top texture: ``pattern`` (wood | stone | laminate | cloth) over ``rgb``; ``kind`` names the
    HOTS scene kind it stands for (the exported scene name's prefix)."""

    kind: str = "table"
    pattern: str = "wood"
    rgb: tuple[float, float, float] = (0.62, 0.47, 0.32)
    specular: float = 0.15
    shininess: float = 0.2
    seed: int = 7


@dataclass(frozen=True)
class SceneLook:
    name: str = "synhots"
    # lights: one directional key light + MuJoCo's headlight (ambient)
    light_pos: tuple[float, float, float] = (0.3, -0.4, 2.0)
    light_dir: tuple[float, float, float] = (-0.25, 0.3, -1.0)
    light_diffuse: tuple[float, float, float] = (0.6, 0.6, 0.58)
    light_specular: tuple[float, float, float] = (0.4, 0.4, 0.4)
    headlight_ambient: tuple[float, float, float] = (0.35, 0.35, 0.35)
    headlight_diffuse: tuple[float, float, float] = (0.35, 0.35, 0.35)
    headlight_specular: tuple[float, float, float] = (0.15, 0.15, 0.15)
    # surroundings
    surfaces: tuple[TableSurface, ...] = (TableSurface(),)
    floor_rgba: tuple[float, float, float, float] = (0.42, 0.42, 0.44, 1.0)
    sky_rgb1: tuple[float, float, float] = (0.75, 0.8, 0.85)
    sky_rgb2: tuple[float, float, float] = (0.35, 0.38, 0.42)
    # camera (the scene's fixed RGB-D camera; width and height come from the dataset config)
    camera_pos: tuple[float, float, float] = (0.0, -0.15, 1.0)
    camera_target: tuple[float, float, float] = (0.0, 0.35, 0.0)
    fovy: float = 48.0
    # per-scene variation (0 / None: none)
    light_dir_jitter: float = 0.0  # radians, about a random horizontal axis
    intensity: tuple[float, float] = (1.0, 1.0)  # key-light (and ambient) multiplier range
    kelvin: tuple[float, float] | None = None  # colour-temperature range of the key light
    ambient_kelvin: float | None = None  # a fixed colour temperature for the ambient light
    tint: float = 0.0  # per object and channel: rgba multiplied by 1 + U(-tint, tint)
    specular_scale: tuple[float, float] = (1.0, 1.0)
    shininess_scale: tuple[float, float] = (1.0, 1.0)
    # sensor
    depth_noise: float = 0.0  # sigma = depth_noise * z**2 metres (z in metres)
    depth_holes: float = 0.0  # share of pixels starting a hole (each a small blob)
    depth_edge_dropout: float = 0.0  # probability that a pixel on a depth edge (> 2 cm jump) reads 0
    rgb_noise: float = 0.0  # Gaussian sigma in 8-bit levels

    # ------------------------------------------------------------------ derived
    @property
    def varies(self) -> bool:
        """Does a scene draw anything (per-scene lighting / materials / surface)?"""
        return (self.light_dir_jitter > 0 or self.intensity != (1.0, 1.0) or self.kelvin is not None
                or self.tint > 0 or self.specular_scale != (1.0, 1.0) or self.shininess_scale != (1.0, 1.0)
                or len(self.surfaces) > 1)

    @property
    def noisy(self) -> bool:
        return self.depth_noise > 0 or self.depth_holes > 0 or self.depth_edge_dropout > 0 or self.rgb_noise > 0

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(s.kind for s in self.surfaces)

    def surface_index(self, index: int) -> int:
        """The table surface of scene ``index`` of a split (the kinds in turn)."""
        return index % len(self.surfaces)

    def kind_of(self, index: int) -> str:
        return self.surfaces[self.surface_index(index)].kind

    def camera(self, width: int, height: int) -> Camera:
        return Camera(width=width, height=height, pos=self.camera_pos, target=self.camera_target, fovy=self.fovy)

    def to_meta(self) -> dict:
        return asdict(self)


SYNHOTS = SceneLook()

HOTS = SceneLook(
    name="hots",
    light_pos=(-0.9, 0.2, 1.6),
    light_dir=(0.55, 0.1, -0.8),
    light_diffuse=(0.72, 0.72, 0.72),
    light_specular=(0.25, 0.25, 0.25),
    headlight_ambient=(0.27, 0.27, 0.27),
    headlight_diffuse=(0.2, 0.2, 0.2),
    headlight_specular=(0.05, 0.05, 0.05),
    surfaces=(
        TableSurface("table", "wood", (0.84, 0.74, 0.58), 0.1, 0.15, 11),
        TableSurface("kitchen", "stone", (0.82, 0.82, 0.8), 0.45, 0.6, 12),
        TableSurface("office", "laminate", (0.3, 0.31, 0.33), 0.3, 0.35, 13),
        TableSurface("mix", "cloth", (0.55, 0.66, 0.78), 0.0, 0.0, 14),
    ),
    floor_rgba=(0.55, 0.5, 0.45, 1.0),
    sky_rgb1=(0.92, 0.9, 0.86),
    sky_rgb2=(0.6, 0.58, 0.55),
    camera_pos=(0.05, 0.02, 1.12),
    camera_target=(0.0, 0.38, 0.0),
    fovy=45.0,
    light_dir_jitter=0.3,
    intensity=(0.75, 1.15),
    kelvin=(3800.0, 6000.0),
    ambient_kelvin=4500.0,
    tint=0.07,
    specular_scale=(0.4, 1.3),
    shininess_scale=(0.4, 1.2),
    depth_noise=0.0025,
    depth_holes=0.0008,
    depth_edge_dropout=0.5,
    rgb_noise=2.0,
)

LOOKS: dict[str, SceneLook] = {"synhots": SYNHOTS, "hots": HOTS}


def get_look(name: str) -> SceneLook:
    try:
        return LOOKS[name]
    except KeyError:
        raise ConfigError(f"data.look: {name!r} is not one of {', '.join(LOOKS)}") from None


def look_rng(look: SceneLook, scene_id: str, attempt: int = 0) -> np.random.Generator:
    """The per-scene random stream of a look (independent of the layout's)."""
    h = hashlib.sha256(f"look:{look.name}:{scene_id}:{attempt}".encode()).digest()
    return np.random.default_rng(int.from_bytes(h[:8], "little"))


# ---------------------------------------------------------------------------------------- colour
def kelvin_rgb(kelvin: float) -> np.ndarray:
    """RGB multiplier of a black body at ``kelvin`` (Tanner Helland's fit), normalised so 6,500 K is white."""

    def raw(k: float) -> np.ndarray:
        t = k / 100.0
        r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
        g = 99.4708025861 * math.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
        b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307)
        return np.clip(np.array([r, g, b]), 0, 255) / 255.0

    return raw(kelvin) / raw(KELVIN_NEUTRAL)


# ---------------------------------------------------------------------------------------- textures
def surface_texture(s: TableSurface, size: tuple[int, int] = (256, 256)) -> np.ndarray:
    """The (H, W, 3) uint8 texture of a table surface (deterministic in ``s.seed``)."""
    rng = np.random.default_rng(s.seed)
    h, w = size
    y, x = np.mgrid[0:h, 0:w] / np.array([h, w])[:, None, None]
    base = np.asarray(s.rgb, float)
    if s.pattern == "wood":
        rings = 0.5 + 0.5 * np.sin(2 * np.pi * (9 * x + 0.25 * np.sin(2 * np.pi * y * 1.3)))
        streak = rng.standard_normal(w)[None, :] * 0.03
        img = base * (0.94 + 0.06 * rings[..., None] + streak[..., None]) * (1 + 0.015 * rng.standard_normal((h, w, 1)))
    elif s.pattern == "stone":  # speckled countertop: fine grain, dark and light flecks
        img = base * (1 + 0.05 * rng.standard_normal((h, w, 1)))
        flecks = rng.random((h, w))
        img[flecks < 0.04] *= 0.45
        img[flecks > 0.985] = np.clip(base * 1.15, 0, 1)
    elif s.pattern == "laminate":  # desk laminate: faint long streaks
        img = base * (1 + 0.03 * rng.standard_normal((1, w, 1)) + 0.02 * rng.standard_normal((h, w, 1)))
    elif s.pattern == "cloth":  # woven tablecloth: a two-tone check with a thread texture
        check = ((np.floor(x * 8) + np.floor(y * 8)) % 2)[..., None]
        thread = 0.5 + 0.5 * np.sin(2 * np.pi * 64 * x)[..., None] * np.sin(2 * np.pi * 64 * y)[..., None]
        img = base * (0.82 + 0.18 * check) * (0.94 + 0.06 * thread) + 0.12 * (1 - check)
    else:
        raise ValueError(f"table surface pattern {s.pattern!r} is not one of wood, stone, laminate, cloth")
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------- sensor noise
def noisy_depth(depth_m: np.ndarray, valid: np.ndarray, look: SceneLook, rng: np.random.Generator) -> np.ndarray:
    """A depth sensor's reading of true camera-z depth ``depth_m`` (metres) where ``valid``: uint16 mm, 0 = no
    return. Gaussian noise ``look.depth_noise * z**2``, holes (small blobs) and dropout on depth edges."""
    import cv2

    z = depth_m.astype(np.float64)
    if look.depth_noise > 0:
        z = z + rng.standard_normal(z.shape) * look.depth_noise * z**2
    keep = valid.copy()
    if look.depth_holes > 0:
        seeds = (rng.random(z.shape) < look.depth_holes).astype(np.uint8)
        r = int(rng.integers(1, 3))
        holes = cv2.dilate(seeds, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0
        keep &= ~holes
    if look.depth_edge_dropout > 0:
        d = np.where(valid, depth_m, 0.0).astype(np.float32)
        jump = np.maximum(np.abs(cv2.Sobel(d, cv2.CV_32F, 1, 0, ksize=1)), np.abs(cv2.Sobel(d, cv2.CV_32F, 0, 1, ksize=1)))
        edge = jump > 0.02
        keep &= ~(edge & (rng.random(z.shape) < look.depth_edge_dropout))
    return np.where(keep, np.clip(np.round(z * 1000.0), 1, 65535), 0).astype(np.uint16)


def noisy_rgb(rgb: np.ndarray, look: SceneLook, rng: np.random.Generator) -> np.ndarray:
    if look.rgb_noise <= 0:
        return rgb
    out = rgb.astype(np.float32) + rng.standard_normal(rgb.shape).astype(np.float32) * look.rgb_noise
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


__all__ = ["HOTS", "LOOKS", "SYNHOTS", "SceneLook", "TableSurface", "get_look", "kelvin_rgb", "look_rng",
           "noisy_depth", "noisy_rgb", "surface_texture"]
