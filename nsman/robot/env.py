"""``gymnasium.Env`` ``NSMAN/Tabletop-v0``: the Panda at the NS-MAN table.

- ``reset(seed, options={"scene": "scattered" | "crowded", "n_objects": int})`` samples a layout of
  catalogue objects (distractors sharing an attribute in every scene), settles it, and puts the arm
  in its observe pose (out of the camera's view), then moves it to the top-down home pose
  (``options["work_pose"]=False`` leaves it out of view);
- ``step(action)``: ``action`` in [-1, 1]^5 = (dx, dy, dz, dyaw, gripper): an end-effector delta of
  at most ``max_delta`` metres / ``max_dyaw`` radians per step (top-down, solved by the mink IK of
  :mod:`nsman.robot.control`), gripper > 0 opens, < 0 closes; one step is ``control_dt`` of physics;
- observation: a dict with ``proprio`` (7 joint angles, finger opening, TCP position, TCP closing
  direction; 12 floats) and, with ``obs_mode="rgbd"``, the robot camera's ``rgb`` and ``depth``
  (uint16 mm, the robot's own pixels removed);
- reward: 1.0 on the step where any object first stands >= 5 cm above its resting height while
  held (a lift), else 0; ``terminated`` when that happens and ``terminate_on_lift`` is set.

The program executor's actions run as controllers on top of it: :meth:`TabletopEnv.perceive`
(the robot's RGB-D through the SceneEncoder) and :meth:`TabletopEnv.execute` (an
:class:`~nsman.dsl.executor.ActionRequest` on that perceived scene through :mod:`nsman.robot.skills`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from nsman.robot import panda
from nsman.robot.control import ArmController, MotionError, topdown_rotation
from nsman.robot.skills import SkillOutcome, Skills
from nsman.robot.world import RobotConfig, RobotWorld
from nsman.scene.sample import LayoutConfig, sample_layout

ENV_ID = "NSMAN/Tabletop-v0"
# the robot's placement area: the layout sampler's, trimmed to what the arm reaches top-down
ROBOT_AREA = dict(half_x=0.38, y_min=0.2, y_max=0.62)
SCENE_SIZES = {"scattered": (4, 6), "crowded": (7, 9)}


def robot_layout(rng: np.random.Generator, mode: str, world: RobotWorld, scene_id: str = "",
                 n_objects: int | None = None, distractors: tuple[int, int] = (1, 3)):
    lo, hi = SCENE_SIZES[mode]
    n = int(n_objects if n_objects is not None else rng.integers(lo, hi + 1))
    dis = int(rng.integers(distractors[0], distractors[1] + 1))
    cfg = LayoutConfig(n_objects=n, mode=mode, distractors=min(dis, n - 1), **ROBOT_AREA)
    return sample_layout(rng, cfg, world.catalogue, world.workspace, scene_id)


class TabletopEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, obs_mode: str = "state", render_mode: str | None = None, max_delta: float = 0.02,
                 max_dyaw: float = 0.2, control_dt: float = 0.1, max_episode_steps: int = 200,
                 terminate_on_lift: bool = False, encoder_cfg: Any = None, robot: RobotConfig | None = None):
        if obs_mode not in ("state", "rgbd"):
            raise ValueError(f"obs_mode: {obs_mode!r} is not one of state, rgbd")
        self.obs_mode, self.render_mode = obs_mode, render_mode
        self.world = RobotWorld(robot or RobotConfig())
        self.controller = ArmController(self.world)
        self.skills = Skills(self.controller)
        self.max_delta, self.max_dyaw, self.control_dt = max_delta, max_dyaw, control_dt
        self.max_episode_steps, self.terminate_on_lift = max_episode_steps, terminate_on_lift
        self.encoder_cfg = encoder_cfg
        self._encoder = None
        self.action_space = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
        prop = spaces.Box(-10.0, 10.0, shape=(12,), dtype=np.float32)  # rad, m
        obs = {"proprio": prop}
        if obs_mode == "rgbd":
            h, w = self.world.camera.height, self.world.camera.width
            obs["rgb"] = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
            obs["depth"] = spaces.Box(0, 65535, shape=(h, w), dtype=np.uint16)
        self.observation_space = spaces.Dict(obs)
        self.layout = None
        self.gt = None
        self._steps = 0
        self._lifted = False

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        mode = options.get("scene", "scattered")
        if mode not in SCENE_SIZES:
            raise ValueError(f"options.scene: {mode!r} is not one of {', '.join(SCENE_SIZES)}")
        self.layout = options.get("layout") or robot_layout(self.np_random, mode, self.world, options.get("scene_id", ""),
                                                             options.get("n_objects"))
        self.gt = self.world.render(self.layout)  # settles; the arm in its observe pose
        self.controller = ArmController(self.world)
        self.skills = Skills(self.controller)
        self._rest = {o.instance: float(self.world.object_pos(self.world.index[o.instance])[2]) for o in self.layout.objects}
        self._steps, self._lifted = 0, False
        self._yaw = None
        if options.get("work_pose", True):  # arm from its observe pose to the top-down home pose
            self.skills.to_work_pose()
        return self._obs(), self._info()

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(5), -1.0, 1.0)
        c, w = self.controller, self.world
        if self._yaw is None:
            self._yaw = c.tcp_phi()
        target = w.tcp_pos + a[:3] * self.max_delta
        target[2] = max(target[2], 0.0155)
        self._yaw = self._yaw + a[3] * self.max_dyaw
        q, ok = c.ik.solve(c.commanded(), target, topdown_rotation(self._yaw), iters=50)
        if ok:
            w.data.ctrl[w.arm_act] = q
        if a[4] > 0:
            c.fingers = panda.FINGER_OPEN
        elif a[4] < 0:
            c.fingers = panda.FINGER_CLOSE
        c._run(self.control_dt, w.data.ctrl[w.arm_act].copy())
        self._steps += 1
        lifted = self._any_lifted()
        reward = 1.0 if lifted and not self._lifted else 0.0
        self._lifted = self._lifted or lifted
        terminated = bool(self.terminate_on_lift and lifted)
        truncated = self._steps >= self.max_episode_steps
        info = self._info()
        info["ik_ok"] = bool(ok)
        return self._obs(), reward, terminated, truncated, info

    def render(self):
        return self.world.frame()

    def close(self):
        self.world.close()

    # -- observations -------------------------------------------------------------------------
    def _obs(self) -> dict:
        w = self.world
        prop = np.concatenate([w.q, [w.finger_opening], w.tcp_pos, [self.controller.tcp_phi()]]).astype(np.float32)
        out = {"proprio": prop}
        if self.obs_mode == "rgbd":
            out["rgb"], out["depth"] = w.observe()
        return out

    def _info(self) -> dict:
        return {"scene_id": self.layout.scene_id if self.layout is not None else "", "sim_time": self.controller.sim_time}

    def _any_lifted(self) -> bool:
        w = self.world
        if w.finger_opening < 0.004:
            return False
        return any(float(w.object_pos(w.index[n])[2]) - z0 >= 0.05 for n, z0 in self._rest.items())

    # -- the program executor's actions on top of the env -------------------------------------
    @property
    def encoder(self):
        if self._encoder is None:
            from nsman.perception.scene_encoder import SceneEncoder

            self._encoder = SceneEncoder(self.encoder_cfg if self.encoder_cfg is not None else {"encoder": "none"},
                                         workspace=self.world.workspace)
        return self._encoder

    def perceive(self, scene_id: str = ""):
        """The robot's own RGB-D (arm moved out of view first) through the SceneEncoder."""
        if np.abs(self.controller.commanded() - panda.OBSERVE).max() > 1e-3:
            self.skills.to_observe_pose()
        rgb, depth = self.world.observe()
        self.skills.look(depth, self.world.camera)  # grasp candidates are checked against this view
        return self.encoder.encode(rgb, depth, self.world.camera, scene_id=scene_id), rgb, depth

    def execute(self, request, perceived) -> SkillOutcome:
        """Run an ActionRequest (grasp / pick_and_place / sort, ids of ``perceived``) as a controller."""
        try:
            self.skills.to_work_pose()
            if request.action == "grasp":
                return self.skills.grasp(perceived, request.targets[0])
            if request.action == "pick_and_place":
                return self.skills.pick_and_place(perceived, request.targets[0], request.targets[1], request.relation)
            if request.action == "sort":
                return self.skills.sort(perceived, list(request.targets))
        except MotionError as e:
            return SkillOutcome(False, "reach", str(e))
        return SkillOutcome(False, "plan", f"unknown action {request.action!r}")


def register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="nsman.robot.env:TabletopEnv", max_episode_steps=200)


register()
