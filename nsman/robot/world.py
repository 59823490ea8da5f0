"""The robot's world: the Panda beside the table of :mod:`nsman.world`, one MuJoCo model.

The table, camera, lights and the pooled catalogue objects are exactly those of
:func:`nsman.world.render.build_spec` (the model that renders the dataset); this module attaches
the Panda (:mod:`nsman.robot.panda`) at the middle of the table's near edge, facing +y (the
robot-base frame of DESIGN.md section 5 is the world frame), and a fixed open container for
``sort`` on a side stand right of the table, outside the perceived workspace (so the depth
segmenter never mistakes it for an object). Contact settings that made grasps hold
(ENVIRONMENT.md, "Robot"): elliptic friction cones and ``impratio=10``.

:class:`RobotWorld` is a :class:`~nsman.world.render.SceneRenderer` (same ``settle`` / ``render``
measuring the ground-truth scene graph, which only trials and tests read) with the arm's state,
the robot's RGB-D camera view (:meth:`RobotWorld.observe`, the robot's own body filtered out of the
depth by its own geometry, as a real robot filters itself from its point cloud) and the
container's geometry.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from nsman.domain.catalogue import Catalogue  # noqa: E402
from nsman.robot import panda  # noqa: E402
from nsman.scene.camera import Camera  # noqa: E402
from nsman.scene.graph import Workspace  # noqa: E402
from nsman.world.assets import catalogue_assets  # noqa: E402
from nsman.world.render import RenderConfig, SceneRenderer, build_spec  # noqa: E402

BASE_POS = (0.0, -0.04, 0.0)  # at the middle of the table's near edge (the table top spans y >= -0.08)


@dataclass(frozen=True)
class Container:
    """An open box on a stand beside the table: inner extents, wall height and thickness (metres)."""

    centre: tuple[float, float] = (0.42, 0.05)  # front-right, by the robot: easy reach, clear of the objects (y >= 0.2)
    inner: tuple[float, float] = (0.20, 0.16)
    wall_height: float = 0.06
    wall: float = 0.008
    rgb: tuple[float, float, float] = (0.25, 0.3, 0.35)

    def contains(self, xyz, bottom: float | None = None) -> bool:
        """An object whose centre ``xyz`` is inside the walls (in xy) and whose lowest point
        ``bottom`` (default: the centre's z) is below the rim: it rests in the container."""
        x, y, z = (float(v) for v in xyz)
        cx, cy = self.centre
        ix, iy = self.inner
        low = z if bottom is None else float(bottom)
        return abs(x - cx) < ix / 2 and abs(y - cy) < iy / 2 and low < self.wall_height


@dataclass(frozen=True)
class RobotConfig:
    width: int = 320
    height: int = 240
    # the robot's perception frame is rendered as the dataset was (with shadows: the grounders were
    # trained on such crops); video frames without (software EGL: ~0.8 s a frame with, ~60 ms without)
    shadows: bool = True
    video_shadows: bool = False
    settle_time: float = 0.6
    timestep: float = 0.002
    base: tuple[float, float, float] = BASE_POS
    container: Container = Container()
    impratio: float = 10.0


def robot_spec(cfg: RobotConfig, assets, workspace: Workspace) -> mujoco.MjSpec:
    spec = build_spec(assets, workspace, RenderConfig(width=cfg.width, height=cfg.height, shadows=cfg.shadows,
                                                     settle_time=cfg.settle_time, timestep=cfg.timestep))
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = cfg.impratio
    arm = panda.panda_spec()
    frame = spec.worldbody.add_frame()
    frame.pos = list(cfg.base)
    frame.quat = [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]  # link0's x (forward) along +y
    spec.attach(arm, prefix=panda.PREFIX, frame=frame)
    # the container: a floor and four walls on a stand at table height, right of the table
    c = cfg.container
    mat = spec.add_material()
    mat.name = "container"
    mat.rgba = [*c.rgb, 1]
    cx, cy = c.centre
    ix, iy = c.inner
    t, h = c.wall, c.wall_height
    wb = spec.worldbody

    def box(name, pos, half):
        g = wb.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.pos = list(pos)
        g.size = list(half)
        g.material = "container"
        g.friction = [0.9, 0.005, 0.0001]

    box("container_floor", (cx, cy, t / 2), (ix / 2 + t, iy / 2 + t, t / 2))
    box("container_wall_l", (cx - ix / 2 - t / 2, cy, h / 2), (t / 2, iy / 2 + t, h / 2))
    box("container_wall_r", (cx + ix / 2 + t / 2, cy, h / 2), (t / 2, iy / 2 + t, h / 2))
    box("container_wall_f", (cx, cy - iy / 2 - t / 2, h / 2), (ix / 2, t / 2, h / 2))
    box("container_wall_b", (cx, cy + iy / 2 + t / 2, h / 2), (ix / 2, t / 2, h / 2))
    return spec


class RobotWorld(SceneRenderer):
    """One compiled model: table + camera + pooled objects (as the dataset renderer) + Panda + container."""

    def __init__(self, cfg: RobotConfig = RobotConfig(), catalogue: Catalogue | None = None,
                 workspace: Workspace | None = None) -> None:
        from nsman.domain.catalogue import synhots

        self.rcfg = cfg
        self.cfg = RenderConfig(width=cfg.width, height=cfg.height, shadows=cfg.shadows, settle_time=cfg.settle_time,
                                timestep=cfg.timestep)
        self.catalogue = catalogue or synhots()
        self.workspace = workspace or Workspace()
        self.camera = replace(Camera(), width=cfg.width, height=cfg.height)
        self.assets = catalogue_assets(self.catalogue)
        self.index = {a.instance.name: k for k, a in enumerate(self.assets)}
        self.container = cfg.container
        self.model = robot_spec(cfg, self.assets, self.workspace).compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        name2id = mujoco.mj_name2id
        self.body_ids = np.array([name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"obj_{a.instance.name}") for a in self.assets])
        self.qadr = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in self.body_ids])
        self.dadr = np.array([m.jnt_dofadr[m.body_jntadr[b]] for b in self.body_ids])
        body_to_asset = np.zeros(m.nbody, int)
        body_to_asset[self.body_ids] = np.arange(len(self.assets)) + 1
        self.geom_asset = body_to_asset[m.geom_bodyid]
        self.verts = [a.vertices for a in self.assets]
        # the arm
        self.arm_qadr = np.array([m.jnt_qposadr[name2id(m, mujoco.mjtObj.mjOBJ_JOINT, panda.PREFIX + j)] for j in panda.ARM_JOINTS])
        self.arm_dadr = np.array([m.jnt_dofadr[name2id(m, mujoco.mjtObj.mjOBJ_JOINT, panda.PREFIX + j)] for j in panda.ARM_JOINTS])
        self.finger_qadr = np.array([m.jnt_qposadr[name2id(m, mujoco.mjtObj.mjOBJ_JOINT, panda.PREFIX + j)] for j in panda.FINGER_JOINTS])
        self.arm_act = np.array([name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, panda.PREFIX + a) for a in panda.ARM_ACTUATORS])
        self.finger_act = np.array([name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, panda.PREFIX + a) for a in panda.FINGER_ACTUATORS])
        self.tcp = name2id(m, mujoco.mjtObj.mjOBJ_SITE, panda.PREFIX + panda.TCP_SITE)
        robot_bodies = {name2id(m, mujoco.mjtObj.mjOBJ_BODY, panda.PREFIX + b) for b in panda.ARM_BODIES}
        self.robot_geom = np.isin(m.geom_bodyid, sorted(robot_bodies))
        # the work cell's own geometry, filtered from the robot's depth: the arm and the container
        self.own_geom = self.robot_geom | np.array([(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("container_")
                                                    for g in range(m.ngeom)])
        self.finger_bodies = (name2id(m, mujoco.mjtObj.mjOBJ_BODY, panda.PREFIX + "panda0_leftfinger"),
                              name2id(m, mujoco.mjtObj.mjOBJ_BODY, panda.PREFIX + "panda0_rightfinger"))
        self.data.qpos[self.arm_qadr] = panda.OBSERVE
        self.data.qpos[self.finger_qadr] = panda.FINGER_OPEN
        self.park_qpos = self.data.qpos.copy()
        try:
            self.renderer = mujoco.Renderer(m, cfg.height, cfg.width)
        except Exception as e:
            gl = os.environ.get("MUJOCO_GL", "(unset)")
            raise RuntimeError(f"MuJoCo could not create an offscreen OpenGL context with MUJOCO_GL={gl} ({e}); "
                               "use MUJOCO_GL=egl or osmesa") from e
        self.cam_id = name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "rgbd")
        self.opt = mujoco.MjvOption()
        self._castshadow = m.light_castshadow.copy()
        self._hold_arm()

    # -- arm state ------------------------------------------------------------------------------
    def _hold_arm(self, q: np.ndarray | None = None, fingers: float | None = None) -> None:
        d = self.data
        d.ctrl[self.arm_act] = d.qpos[self.arm_qadr] if q is None else q
        d.ctrl[self.finger_act] = d.qpos[self.finger_qadr] if fingers is None else fingers

    def _place(self, layout) -> list[int]:
        active = super()._place(layout)  # resets the state: arm at OBSERVE (out of view), fingers open (park_qpos)
        self._hold_arm(panda.OBSERVE, panda.FINGER_OPEN)
        return active

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.arm_qadr].copy()

    @property
    def tcp_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.tcp].copy()

    @property
    def tcp_mat(self) -> np.ndarray:
        return self.data.site_xmat[self.tcp].reshape(3, 3).copy()

    @property
    def finger_opening(self) -> float:
        return float(self.data.qpos[self.finger_qadr].sum())

    def object_pos(self, k: int) -> np.ndarray:
        """Centre of asset ``k``'s body (simulator state: for trials and the physical checks only)."""
        return self.data.xpos[self.body_ids[k]].copy()

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, n)

    # -- the robot's camera ---------------------------------------------------------------------
    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's RGB-D view: rgb (H, W, 3) uint8, depth (H, W) uint16 mm with the pixels of the
        robot's own body and the container (geometry known to it) set to 0 = no return. Object labels
        are not read."""
        mujoco.mj_forward(self.model, self.data)
        self.model.light_castshadow[:] = self._castshadow
        rgb, depth, seg = self._images()
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        gid = np.where(is_geom & (seg[..., 0] >= 0), seg[..., 0], -1)
        own = np.zeros(gid.shape, bool)
        own[gid >= 0] = self.own_geom[gid[gid >= 0]]
        valid = (depth > 0) & (depth < self.model.vis.map.zfar * self.model.stat.extent * 0.99) & ~own
        depth_mm = np.where(valid, np.clip(np.round(depth * 1000.0), 0, 65535), 0).astype(np.uint16)
        return rgb, depth_mm

    def frame(self, camera: str | int | None = None, width: int | None = None, height: int | None = None) -> np.ndarray:
        """An RGB frame for videos (default: the robot camera)."""
        mujoco.mj_forward(self.model, self.data)
        self.model.light_castshadow[:] = self._castshadow & self.rcfg.video_shadows
        r = self.renderer
        r.update_scene(self.data, camera=self.cam_id if camera is None else camera, scene_option=self.opt)
        return r.render().copy()
