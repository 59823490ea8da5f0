"""MuJoCo tabletop world: one pooled model per worker, physics settling, RGB-D + instance masks.

All 58 catalogue models live in one compiled model as free bodies. Objects not in the current
scene are parked behind the camera, out of view, with gravity compensation so they stay put;
a scene resets the state, places its objects at the layout sampler's poses (a millimetre above the
table), settles the physics, and re-measures everything from the settled state:

- the normalised 3D box: the axis-aligned box of the object's visual mesh vertices (exact);
- the yaw and position (pose);
- the 2D box from the instance mask (from the projected 3D box if the object is fully occluded);
- a top-down antipodal grasp from the object's heightmap (:mod:`nsman.world.grasp`).

Relations follow from the settled boxes: they are computed by ``SceneGraph.relations``.

The scene's appearance (lights, table surface, camera pose, per-scene material variation, sensor noise)
is a :class:`~nsman.world.looks.SceneLook` (``RenderConfig.look``); the default is SynHOTS's, which
draws nothing per scene and adds no noise.
Headless: set ``MUJOCO_GL=egl`` (default here) or ``osmesa``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from nsman.domain.catalogue import Catalogue, synhots  # noqa: E402
from nsman.scene.camera import Camera  # noqa: E402
from nsman.scene.graph import Grasp, SceneGraph, Workspace, pixel_box  # noqa: E402
from nsman.world.assets import ObjectAsset, catalogue_assets  # noqa: E402
from nsman.world.grasp import plan_topdown  # noqa: E402
from nsman.world.looks import SYNHOTS, SceneLook, kelvin_rgb, look_rng, noisy_depth, noisy_rgb, surface_texture  # noqa: E402

MUJOCO_VERSION = "4.0.1"  # the one engine for rendering and, later, the robot
TABLE_RGB = SYNHOTS.surfaces[0].rgb
PARK_Y = -20.0


def _wood_texture(size=(256, 256), seed: int = 7) -> np.ndarray:
    """SynHOTS's table texture."""
    return surface_texture(replace(SYNHOTS.surfaces[0], seed=seed), size)


@dataclass(frozen=True)
class RenderConfig:
    width: int = 320
    height: int = 240
    shadows: bool = True
    antialias: bool = False
    settle_time: float = 0.6  # seconds of physics before measuring
    timestep: float = 0.002
    camera: Camera | None = None  # None: the look's camera
    look: SceneLook = SYNHOTS


@dataclass
class RenderedScene:
    scene: SceneGraph
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_mm: np.ndarray  # (H, W) uint16, 0 = no return
    mask: np.ndarray  # (H, W) uint8 instance ids (0 background)
    max_speed: float  # largest body speed at the end of settling (m/s), a settledness check


def mujoco_quat(camera: Camera) -> np.ndarray:
    """Orientation of a MuJoCo camera (looks along -z, y up) with the same view as ``camera``."""
    R = camera.rotation * np.array([1.0, -1.0, -1.0])  # x right, y up, z backward
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))
    return q


def _add_texture(spec: mujoco.MjSpec, name: str, img: np.ndarray) -> None:
    t = spec.add_texture()
    t.name = name
    t.type = mujoco.mjtTexture.mjTEXTURE_2D
    t.height, t.width = img.shape[:2]
    t.nchannel = 3
    t.data = np.ascontiguousarray(img).tobytes()  # row 0 = texture v 0


def render_camera(cfg: RenderConfig) -> Camera:
    """The camera of a render config: ``cfg.camera`` (resized) or its look's."""
    if cfg.camera is not None:
        return replace(cfg.camera, width=cfg.width, height=cfg.height)
    return cfg.look.camera(cfg.width, cfg.height)


def surface_material(k: int) -> str:
    """Name of the material of table surface ``k`` of the look (0 keeps SynHOTS's name)."""
    return "table" if k == 0 else f"table{k}"


def build_spec(assets: tuple[ObjectAsset, ...], workspace: Workspace, cfg: RenderConfig) -> mujoco.MjSpec:
    camera = render_camera(cfg)
    look = cfg.look
    spec = mujoco.MjSpec()
    spec.modelname = "nsman_tabletop"
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.noslip_iterations = 0
    spec.stat.extent = 2.0
    spec.stat.center = [0.0, workspace.depth / 2, 0.0]
    vis = spec.visual
    vis.global_.offwidth = max(640, cfg.width)
    vis.global_.offheight = max(480, cfg.height)
    vis.map.znear = 0.01
    vis.map.zfar = 30.0
    vis.quality.shadowsize = 2048 if cfg.shadows else 0
    vis.quality.offsamples = 4 if cfg.antialias else 0
    vis.headlight.ambient = list(look.headlight_ambient)
    vis.headlight.diffuse = list(look.headlight_diffuse)
    vis.headlight.specular = list(look.headlight_specular)

    # sky, floor, table
    sky = spec.add_texture()
    sky.name = "sky"
    sky.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
    sky.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    sky.rgb1 = list(look.sky_rgb1)
    sky.rgb2 = list(look.sky_rgb2)
    sky.width = sky.height = 64
    for k, surface in enumerate(look.surfaces):  # the table geom uses surface 0; a scene may switch
        tex = "wood" if k == 0 else f"table_tex{k}"
        _add_texture(spec, tex, surface_texture(surface))
        m = spec.add_material()
        m.name = surface_material(k)
        m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex
        m.texuniform = False
        m.specular, m.shininess = surface.specular, surface.shininess
    fl = spec.add_material()
    fl.name = "floor"
    fl.rgba = list(look.floor_rgba)
    wb = spec.worldbody
    g = wb.add_geom()
    g.name = "floor"
    g.type = mujoco.mjtGeom.mjGEOM_PLANE
    g.size = [5, 5, 0.1]
    g.pos = [0, 0, -0.75]
    g.material = "floor"
    hw, hd = workspace.width / 2 + 0.1, workspace.depth / 2 + 0.08
    g = wb.add_geom()
    g.name = "table"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [hw, hd, 0.02]
    g.pos = [0, workspace.depth / 2, -0.02]
    g.material = "table"
    g.friction = [0.9, 0.005, 0.0001]
    lt = wb.add_light()
    lt.name = "sun"
    lt.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    lt.pos = list(look.light_pos)
    lt.dir = list(look.light_dir)
    lt.diffuse = list(look.light_diffuse)
    lt.specular = list(look.light_specular)
    lt.castshadow = cfg.shadows
    cam = wb.add_camera()
    cam.name = "rgbd"
    cam.pos = list(camera.pos)
    cam.quat = mujoco_quat(camera)
    cam.fovy = camera.fovy

    for k, asset in enumerate(assets):
        inst = asset.instance
        body = wb.add_body()
        body.name = f"obj_{inst.name}"
        body.pos = [(k % 10) * 1.0, PARK_Y - (k // 10) * 1.0, 0.5]
        body.gravcomp = 1.0  # compiled with gravity compensation; toggled per scene
        body.add_freejoint()
        body.explicitinertial = True
        body.mass = asset.mass
        lx, ly, lz = inst.dims
        body.inertia = [asset.mass / 12 * (ly**2 + lz**2), asset.mass / 12 * (lx**2 + lz**2), asset.mass / 12 * (lx**2 + ly**2)]
        body.ipos = [0, 0, 0]
        for part in asset.parts:
            nm = f"{inst.name}__{part.name}"
            look = part.look
            p = look.params()
            mat = spec.add_material()
            mat.name = nm
            mat.specular, mat.shininess, mat.reflectance = p["specular"], p["shininess"], p["reflectance"]
            if look.texture is not None:
                _add_texture(spec, nm, look.texture)
                mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = nm
                mat.rgba = [1, 1, 1, p["alpha"]]
            else:
                mat.rgba = [*look.rgb, p["alpha"]]
            mesh = spec.add_mesh()
            mesh.name = nm
            mesh.uservert = part.vertices.reshape(-1).tolist()
            mesh.userface = part.faces.reshape(-1).tolist()
            if part.texcoord is not None:
                mesh.usertexcoord = part.texcoord.reshape(-1).tolist()
                mesh.userfacetexcoord = part.faces.reshape(-1).tolist()
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
            vg = body.add_geom()
            vg.name = f"vis_{nm}"
            vg.type = mujoco.mjtGeom.mjGEOM_MESH
            vg.meshname = nm
            vg.material = nm
            vg.contype = vg.conaffinity = 0
            vg.group = 0
        for j, hull in enumerate(asset.hulls):
            nm = f"{inst.name}__hull{j}"
            mesh = spec.add_mesh()
            mesh.name = nm
            mesh.uservert = np.asarray(hull, float).reshape(-1).tolist()
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
            cg = body.add_geom()
            cg.name = f"col_{nm}"
            cg.type = mujoco.mjtGeom.mjGEOM_MESH
            cg.meshname = nm
            cg.group = 3
            cg.rgba = [0.5, 0.5, 0.5, 0]
            cg.friction = [1.0, 0.005, 0.0001]
            if asset.rolling:
                cg.condim = 6
                cg.friction = [1.0, 0.02, 0.002]
            else:
                cg.condim = 4
    return spec


class SceneRenderer:
    """One pooled MuJoCo model + offscreen renderer; call :meth:`render` per layout."""

    def __init__(self, cfg: RenderConfig = RenderConfig(), catalogue: Catalogue | None = None,
                 workspace: Workspace | None = None) -> None:
        if mujoco.__version__ != MUJOCO_VERSION:
            import warnings

            warnings.warn(f"MuJoCo {mujoco.__version__} is not the pinned {MUJOCO_VERSION}: rendered files may differ "
                          "from datasets generated with the pinned version", stacklevel=2)
        self.cfg = cfg
        self.catalogue = catalogue or synhots()
        self.workspace = workspace or Workspace()
        self.camera = render_camera(cfg)
        self.assets = catalogue_assets(self.catalogue)
        self.index = {a.instance.name: k for k, a in enumerate(self.assets)}
        self.model = build_spec(self.assets, self.workspace, cfg).compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.body_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"obj_{a.instance.name}") for a in self.assets])
        self.qadr = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in self.body_ids])
        self.dadr = np.array([m.jnt_dofadr[m.body_jntadr[b]] for b in self.body_ids])
        # geom id -> asset index + 1 (0: not an object)
        body_to_asset = np.zeros(m.nbody, int)
        body_to_asset[self.body_ids] = np.arange(len(self.assets)) + 1
        self.geom_asset = body_to_asset[m.geom_bodyid]
        self.park_qpos = self.data.qpos.copy()
        self.verts = [a.vertices for a in self.assets]
        try:
            self.renderer = mujoco.Renderer(m, cfg.height, cfg.width)
        except Exception as e:  # no GL context: name the switch that fixes it
            gl = os.environ.get("MUJOCO_GL", "(unset)")
            raise RuntimeError(
                f"MuJoCo could not create an offscreen OpenGL context with MUJOCO_GL={gl} ({e}); headless "
                "rendering needs MUJOCO_GL=egl (libegl1) or MUJOCO_GL=osmesa (apt-get install libosmesa6), "
                "set before mujoco is first imported"
            ) from e
        self.cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "rgbd")
        self.opt = mujoco.MjvOption()
        if cfg.look.varies:
            self._look_init()

    def close(self) -> None:
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- look -------------------------------------------------------------------------------

    def _look_init(self) -> None:
        """What a varying look changes per scene: the base values and the ids to change them at."""
        m = self.model
        oid = mujoco.mjtObj
        self._mat0 = (m.mat_rgba.copy(), m.mat_specular.copy(), m.mat_shininess.copy())
        self._light0 = (m.light_dir.copy(), m.light_diffuse.copy(), m.vis.headlight.ambient.copy(),
                        m.vis.headlight.diffuse.copy())
        self._table_geom = mujoco.mj_name2id(m, oid.mjOBJ_GEOM, "table")
        self._surface_mats = [mujoco.mj_name2id(m, oid.mjOBJ_MATERIAL, surface_material(k))
                              for k in range(len(self.cfg.look.surfaces))]
        self._asset_mats = [[mujoco.mj_name2id(m, oid.mjOBJ_MATERIAL, f"{a.instance.name}__{p.name}") for p in a.parts]
                            for a in self.assets]

    def _apply_look(self, active: list[int], variant: int | None, rng: np.random.Generator) -> None:
        """Draw this scene's lighting, table surface and object materials (a varying look only)."""
        look, m = self.cfg.look, self.model
        rgba0, spec0, shin0 = self._mat0
        m.mat_rgba[:], m.mat_specular[:], m.mat_shininess[:] = rgba0, spec0, shin0
        k = look.surface_index(variant) if variant is not None else int(rng.integers(len(look.surfaces)))
        m.geom_matid[self._table_geom] = self._surface_mats[k]
        dir0, diff0, amb0, hdiff0 = self._light0
        d = dir0[0] / np.linalg.norm(dir0[0])
        if look.light_dir_jitter > 0:
            d = d + np.tan(look.light_dir_jitter) * rng.uniform(-1, 1, 3) * [1, 1, 0.3]
            d = d / np.linalg.norm(d)
            d[2] = min(d[2], -0.3)
        m.light_dir[0] = d / np.linalg.norm(d)
        gain = float(rng.uniform(*look.intensity))
        colour = kelvin_rgb(float(rng.uniform(*look.kelvin))) if look.kelvin else np.ones(3)
        m.light_diffuse[0] = np.clip(diff0[0] * gain * colour, 0, 1)
        ambient = kelvin_rgb(look.ambient_kelvin) if look.ambient_kelvin else np.ones(3)
        m.vis.headlight.ambient[:] = np.clip(amb0 * (0.5 + 0.5 * gain) * ambient, 0, 1)
        m.vis.headlight.diffuse[:] = np.clip(hdiff0 * (0.5 + 0.5 * gain) * ambient, 0, 1)
        for a in active:
            tint = 1 + rng.uniform(-look.tint, look.tint, 3)
            sp, sh = rng.uniform(*look.specular_scale), rng.uniform(*look.shininess_scale)
            for mid in self._asset_mats[a]:
                m.mat_rgba[mid, :3] = np.clip(rgba0[mid, :3] * tint, 0, 1)
                m.mat_specular[mid] = np.clip(spec0[mid] * sp, 0, 1)
                m.mat_shininess[mid] = np.clip(shin0[mid] * sh, 0, 1)

    # -- physics ----------------------------------------------------------------------------

    def _place(self, layout: SceneGraph) -> list[int]:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.park_qpos
        m.body_gravcomp[self.body_ids] = 1.0
        active = []
        for o in layout.objects:
            k = self.index[o.instance]
            active.append(k)
            x, y, _, yaw = o.pose
            lz = self.assets[k].instance.dims[2]
            a = self.qadr[k]
            d.qpos[a : a + 3] = (x, y, lz / 2 + 0.001)
            d.qpos[a + 3 : a + 7] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
            m.body_gravcomp[self.body_ids[k]] = 0.0
        mujoco.mj_forward(m, d)
        return active

    def settle(self, layout: SceneGraph) -> tuple[list[int], float]:
        active = self._place(layout)
        n = max(1, int(round(self.cfg.settle_time / self.model.opt.timestep)))
        mujoco.mj_step(self.model, self.data, n)
        speed = 0.0
        for k in active:
            v = self.data.qvel[self.dadr[k] : self.dadr[k] + 3]
            speed = max(speed, float(np.linalg.norm(v)))
        return active, speed

    def world_vertices(self, k: int) -> np.ndarray:
        b = self.body_ids[k]
        R = self.data.xmat[b].reshape(3, 3)
        return self.verts[k] @ R.T + self.data.xpos[b]

    def world_points(self, k: int) -> np.ndarray:
        b = self.body_ids[k]
        R = self.data.xmat[b].reshape(3, 3)
        return self.assets[k].surface_points @ R.T + self.data.xpos[b]

    # -- rendering --------------------------------------------------------------------------

    def _images(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r = self.renderer
        r.update_scene(self.data, camera=self.cam_id, scene_option=self.opt)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        depth = r.render().copy()
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        seg = r.render().copy()
        r.disable_segmentation_rendering()
        return rgb, depth, seg

    def render(self, layout: SceneGraph, *, variant: int | None = None, rng: np.random.Generator | None = None
               ) -> RenderedScene:
        """Settle ``layout`` (from :func:`nsman.scene.sample.sample_layout`) and annotate it.

        A look with per-scene variation or sensor noise draws from ``rng`` (default: :func:`look_rng` of the
        scene id); ``variant`` (the scene's index in its split) picks the table surface."""
        look = self.cfg.look
        if (look.varies or look.noisy) and rng is None:
            rng = look_rng(look, layout.scene_id)
        if look.varies:
            assert rng is not None
            if not hasattr(self, "_mat0"):  # a look set after construction
                self._look_init()
            self._apply_look([self.index[o.instance] for o in layout.objects], variant, rng)
        active, speed = self.settle(layout)
        rgb, depth, seg = self._images()
        ids = {k: o.id for k, o in zip(active, layout.objects)}
        geom_obj = np.zeros(len(self.geom_asset) + 1, np.uint8)
        for k, oid in ids.items():
            geom_obj[:-1][self.geom_asset == k + 1] = oid
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        gid = np.where(is_geom & (seg[..., 0] >= 0), seg[..., 0], len(self.geom_asset))
        mask = geom_obj[gid]
        valid = (depth > 0) & (depth < self.model.vis.map.zfar * self.model.stat.extent * 0.99)
        if look.noisy:
            assert rng is not None
            depth_mm = noisy_depth(depth, valid, look, rng)
            rgb = noisy_rgb(rgb, look, rng)
        else:
            depth_mm = np.where(valid, np.clip(np.round(depth * 1000.0), 0, 65535), 0).astype(np.uint16)

        ws = self.workspace
        objects = []
        for k, o in zip(active, layout.objects):
            v = self.world_vertices(k)
            lo, hi = v.min(0), v.max(0)
            box = ws.normalise_box((lo + hi) / 2, hi - lo)
            b = self.body_ids[k]
            R = self.data.xmat[b].reshape(3, 3)
            yaw = math.atan2(R[1, 0], R[0, 0])
            pos = self.data.xpos[b]
            sel = mask == o.id
            if sel.any():
                bbox2d = pixel_box(sel)
            else:
                uv, _ = self.camera.project(box_corners(lo, hi))
                bbox2d = (float(uv[:, 0].min()), float(uv[:, 1].min()), float(uv[:, 0].max()), float(uv[:, 1].max()))
            g = plan_topdown(self.world_points(k))
            guv, _ = self.camera.project(np.array([[g.x, g.y, g.z],
                                                   [g.x + 0.02 * math.cos(g.angle), g.y + 0.02 * math.sin(g.angle), g.z]]))
            img_angle = math.atan2(guv[1, 1] - guv[0, 1], guv[1, 0] - guv[0, 0])
            grasp = Grasp(float(guv[0, 0]), float(guv[0, 1]), img_angle, g.width, g.quality, (g.x, g.y, g.z))
            objects.append(replace(o, box=box, pose=(float(pos[0]), float(pos[1]), float(pos[2]), yaw), bbox2d=bbox2d, grasp=grasp))
        scene = SceneGraph(objects=tuple(objects), workspace=ws, scene_id=layout.scene_id)
        return RenderedScene(scene, rgb, depth_mm, mask, speed)


def box_corners(lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
