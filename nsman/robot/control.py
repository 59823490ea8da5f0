"""Task-space control of the Panda: differential IK (mink, damped-least-squares fallback), a gripper
controller and straight-line Cartesian moves played through the position actuators.

IK runs on a model of the arm alone (the same MJCF, base at the same pose), so the world's free
objects never enter the QP. A Cartesian move is cut into waypoints (``step`` metres apart), each
solved warm-started from the previous one; the joint waypoints are then fed to the actuators one
control period after another, and the move ends with a settle (joint damping 100 makes the arm trail
the command: ENVIRONMENT.md measured up to 9 cm). Gravity compensation is on the arm bodies
(:mod:`nsman.robot.panda`).

Gripper poses are top-down and 4-DoF: a TCP position and the closing direction ``phi`` in the world
xy-plane (the fingers close along it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from nsman.robot import panda

# the finger frames are link7 turned -45 degrees about z; the fingers slide along their y axis
_FINGER_YAW = -math.pi / 4


def topdown_rotation(phi: float) -> np.ndarray:
    """TCP (link7) rotation for a top-down grasp closing along ``phi``: z down, fingers along phi."""
    # in the finger frame, y is the closing axis; link7 = finger frame turned +45 degrees about z
    y_f = np.array([math.cos(phi), math.sin(phi), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    x_f = np.cross(y_f, z)
    R_f = np.stack([x_f, y_f, z], 1)
    c, s = math.cos(-_FINGER_YAW), math.sin(-_FINGER_YAW)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return R_f @ Rz


def closing_direction(R_link7: np.ndarray) -> float:
    """phi of the fingers' closing axis for a link7 rotation (inverse of :func:`topdown_rotation`)."""
    c, s = math.cos(_FINGER_YAW), math.sin(_FINGER_YAW)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    y_f = (R_link7 @ Rz)[:, 1]
    return math.atan2(y_f[1], y_f[0])


class IKSolver:
    """Differential IK for the TCP site on an arm-only model; mink first, DLS as the fallback."""

    def __init__(self, base: tuple[float, float, float], quat: tuple[float, float, float, float],
                 use_mink: bool = True, tol: float = 1e-3, rot_tol: float = 1e-2):
        spec = mujoco.MjSpec()
        frame = spec.worldbody.add_frame()
        frame.pos, frame.quat = list(base), list(quat)
        spec.attach(panda.panda_spec(), prefix=panda.PREFIX, frame=frame)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.base = tuple(float(v) for v in base)
        m = self.model
        self.qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, panda.PREFIX + j)]
                              for j in panda.ARM_JOINTS])
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, panda.PREFIX + panda.TCP_SITE)
        self.lo, self.hi = m.jnt_range[:7, 0].copy(), m.jnt_range[:7, 1].copy()
        self.tol, self.rot_tol = tol, rot_tol
        self.use_mink = use_mink
        self.calls = {"mink": 0, "dls": 0, "failed": 0}
        if use_mink:
            import mink

            self._mink = mink
            self.config = mink.Configuration(m)
            self.task = mink.FrameTask(panda.PREFIX + panda.TCP_SITE, "site", position_cost=1.0, orientation_cost=0.5,
                                       lm_damping=1e-3)
            self.posture = mink.PostureTask(m, cost=1e-3)
            self.limits = [mink.ConfigurationLimit(m)]

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        d.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        return d.site_xpos[self.site].copy(), d.site_xmat[self.site].reshape(3, 3).copy()

    def _error(self, q, pos, R) -> tuple[float, float]:
        p, Rc = self.fk(q)
        dr = np.zeros(3)
        qe, qc = np.zeros(4), np.zeros(4)
        mujoco.mju_mat2Quat(qe, R.reshape(-1))
        mujoco.mju_mat2Quat(qc, Rc.reshape(-1))
        mujoco.mju_subQuat(dr, qe, qc)
        return float(np.linalg.norm(pos - p)), float(np.linalg.norm(dr))

    def solve(self, q0: np.ndarray, pos, R, iters: int = 200) -> tuple[np.ndarray, bool]:
        """Joint angles reaching (pos, R) from q0; (q, converged)."""
        pos = np.asarray(pos, float)
        # seeds: the given configuration, then the home pose turned towards the target
        seed = panda.HOME.copy()
        seed[0] = math.atan2(-(pos[0] - self.base[0]), pos[1] - self.base[1])
        best = None
        for q_start in (np.asarray(q0, float), seed):
            if self.use_mink:
                try:
                    q, ok = self._solve_mink(q_start, pos, R, iters)
                    if ok:
                        self.calls["mink"] += 1
                        return q, True
                except Exception:  # noqa: BLE001 - a solver failure falls back to DLS
                    pass
            q, ok = self._solve_dls(q_start, pos, R, iters)
            if ok:
                self.calls["dls"] += 1
                return q, True
            best = best if best is not None else q
        self.calls["failed"] += 1
        return best, False

    def solve_topdown(self, q0: np.ndarray, pos, phi: float, iters: int = 200) -> tuple[np.ndarray, bool, float]:
        """A top-down grasp pose: a parallel gripper closing along phi or phi + pi is the same grasp;
        tries phi first. Returns (q, converged, the phi used)."""
        best = None
        for a in (phi, phi + math.pi if phi < 0 else phi - math.pi):
            q, ok = self.solve(q0, pos, topdown_rotation(a), iters)
            if ok:
                return q, True, a
            best = best or (q, False, a)
        return best

    def _solve_mink(self, q0, pos, R, iters):
        mink = self._mink
        full = self.data.qpos.copy()
        full[self.qadr] = q0
        self.config.update(full)
        self.posture.set_target(full)
        self.task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), pos))
        dt = 0.05
        for _ in range(iters):
            v = mink.solve_ik(self.config, [self.task, self.posture], dt, "daqp", damping=1e-4, limits=self.limits)
            self.config.integrate_inplace(v, dt)
            q = self.config.q[self.qadr].copy()
            e, r = self._error(q, pos, R)
            if e < self.tol and r < self.rot_tol:
                return q, True
        return self.config.q[self.qadr].copy(), False

    def _solve_dls(self, q0, pos, R, iters, damping: float = 0.05):
        m, d = self.model, self.data
        q = np.array(q0, float)
        jac_p, jac_r = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        qe, qc, dr = np.zeros(4), np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(qe, np.asarray(R, float).reshape(-1))
        for _ in range(iters):
            p, Rc = self.fk(q)
            mujoco.mju_mat2Quat(qc, Rc.reshape(-1))
            mujoco.mju_subQuat(dr, qe, qc)  # in the current TCP frame; the Jacobian is in the world's
            err = np.concatenate([pos - p, Rc @ dr])
            if np.linalg.norm(pos - p) < self.tol and np.linalg.norm(dr) < self.rot_tol:
                return q, True
            mujoco.mj_jacSite(m, d, jac_p, jac_r, self.site)
            J = np.vstack([jac_p, jac_r])[:, :7]
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), err)
            q = np.clip(q + np.clip(dq, -0.2, 0.2), self.lo, self.hi)
        e, r = self._error(q, pos, R)
        return q, bool(e < self.tol and r < self.rot_tol)


@dataclass
class MotionConfig:
    step: float = 0.01  # m between Cartesian waypoints
    speed: float = 0.25  # m/s along a straight line
    settle: float = 0.5  # s after each move
    joint_speed: float = 1.0  # rad/s for joint-space moves
    grip_time: float = 0.8  # s to close / open


class MotionError(RuntimeError):
    """A move the IK could not solve (unreachable pose)."""


class ArmController:
    """Moves the world's Panda; ``on_step`` is called every control period (video frames, limits)."""

    def __init__(self, world, cfg: MotionConfig | None = None, use_mink: bool = True,
                 on_step: Callable[[], None] | None = None):
        self.world, self.cfg = world, cfg or MotionConfig()
        base = world.rcfg.base
        self.ik = IKSolver(base, (math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)), use_mink=use_mink)
        self.on_step = on_step
        self.fingers = panda.FINGER_OPEN
        self.period = 0.02  # s per setpoint
        self.sim_time = 0.0

    # -- low level ------------------------------------------------------------------------------
    def _run(self, seconds: float, q_target: np.ndarray | None = None) -> None:
        w = self.world
        n = max(1, int(round(self.period / w.model.opt.timestep)))
        for _ in range(max(1, int(round(seconds / self.period)))):
            if q_target is not None:
                w.data.ctrl[w.arm_act] = q_target
            w.data.ctrl[w.finger_act] = self.fingers
            w.step(n)
            self.sim_time += self.period
            if self.on_step is not None:
                self.on_step()

    def _play(self, qs: list[np.ndarray], dt: float) -> None:
        w = self.world
        n = max(1, int(round(dt / w.model.opt.timestep)))
        for q in qs:
            w.data.ctrl[w.arm_act] = q
            w.data.ctrl[w.finger_act] = self.fingers
            w.step(n)
            self.sim_time += n * w.model.opt.timestep
            if self.on_step is not None:
                self.on_step()

    def commanded(self) -> np.ndarray:
        return self.world.data.ctrl[self.world.arm_act].copy()

    # -- moves ----------------------------------------------------------------------------------
    def move_joints(self, q: np.ndarray, speed: float | None = None, settle: float | None = None) -> None:
        q0 = self.commanded()
        q = np.asarray(q, float)
        dist = float(np.abs(q - q0).max())
        n = max(2, int(math.ceil(dist / ((speed or self.cfg.joint_speed) * self.period))))
        self._play([q0 + (q - q0) * (i / n) for i in range(1, n + 1)], self.period)
        self._run(self.cfg.settle if settle is None else settle, q)

    def plan_line(self, pos, phi: float, start_q: np.ndarray | None = None) -> list[np.ndarray]:
        """Joint waypoints along the straight line from the commanded TCP pose to (pos, phi)."""
        q = self.commanded() if start_q is None else np.asarray(start_q, float)
        p0, R0 = self.ik.fk(q)
        p1, R1 = np.asarray(pos, float), topdown_rotation(phi)
        n = max(1, int(math.ceil(np.linalg.norm(p1 - p0) / self.cfg.step)))
        q0s, q1s = np.zeros(4), np.zeros(4)
        mujoco.mju_mat2Quat(q0s, R0.reshape(-1))
        mujoco.mju_mat2Quat(q1s, R1.reshape(-1))
        if np.dot(q0s, q1s) < 0:
            q1s = -q1s
        out = []
        for i in range(1, n + 1):
            t = i / n
            qq = (1 - t) * q0s + t * q1s
            qq /= np.linalg.norm(qq)
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, qq)
            q, ok = self.ik.solve(q, p0 + t * (p1 - p0), R.reshape(3, 3))
            if not ok:
                raise MotionError(f"IK: no solution for the TCP at {np.round(p0 + t * (p1 - p0), 3).tolist()} (phi {phi:.2f})")
            out.append(q)
        return out

    def move_line(self, pos, phi: float, speed: float | None = None, settle: float | None = None) -> None:
        qs = self.plan_line(pos, phi)
        dt = self.cfg.step / (speed or self.cfg.speed)
        self._play(qs, dt)
        self._run(self.cfg.settle if settle is None else settle, qs[-1])

    def move_to(self, pos, phi: float, settle: float | None = None) -> None:
        """Joint-space move to an IK solution (long transfers at a safe height)."""
        q, ok = self.ik.solve(self.commanded(), np.asarray(pos, float), topdown_rotation(phi))
        if not ok:
            raise MotionError(f"IK: no solution for the TCP at {np.round(pos, 3).tolist()} (phi {phi:.2f})")
        self.move_joints(q, settle=settle)

    def gripper(self, opening_per_finger: float, seconds: float | None = None) -> None:
        self.fingers = float(opening_per_finger)
        self._run(self.cfg.grip_time if seconds is None else seconds, self.commanded())

    def open(self) -> None:
        self.gripper(panda.FINGER_OPEN)

    def close(self, max_seconds: float = 2.0) -> None:
        """Squeeze until the fingers stop (on the object or fully shut)."""
        self.fingers = panda.FINGER_CLOSE
        w = self.world
        t, last = 0.0, w.finger_opening
        while t < max_seconds:
            self._run(0.1, self.commanded())
            t += 0.1
            now = w.finger_opening
            if t >= 0.4 and abs(now - last) < 2e-4:
                break
            last = now
        self._run(0.2, self.commanded())

    def tcp_phi(self) -> float:
        return closing_direction(self.world.tcp_mat)

    def best_phi(self, phi: float) -> float:
        """phi or phi + pi (the same grasp), whichever turns the wrist less from its current yaw."""
        cur = self.tcp_phi()
        alts = [phi, phi + math.pi, phi - math.pi]
        return min(alts, key=lambda a: abs((a - cur + math.pi) % (2 * math.pi) - math.pi) + 0.01 * abs(a))
