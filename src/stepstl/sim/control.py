"""Cartesian end-effector control: damped-least-squares IK onto the arm's joint servos.

The controller holds a *reference* pose (tcp position and yaw, tool pointing down) that moves
toward the commanded target at no more than the speed limits; every control period it solves
IK from the previous joint solution (warm start, a few DLS iterations on a kinematics-only
``MjData``) and writes the joint targets into the position servos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stepstl.errors import SimError
from stepstl.sim._mujoco import mujoco
from stepstl.sim.builder import ModelIndex

#: A joint configuration with the tool pointing down over the table; IK starts from here.
HOME_GUESS = np.array([0.0, 0.9, -1.9, 1.0, 0.0, 0.0])


@dataclass(frozen=True)
class ControllerConfig:
    """Cartesian controller settings.

    Attributes:
        max_speed: limit on the reference's linear speed (m/s).
        max_yaw_rate: limit on the reference's yaw rate (rad/s).
        damping: DLS damping ``lambda`` (the solve is ``J^T (J J^T + lambda^2 I)^-1 e``).
        iterations: IK iterations per control period.
        max_joint_step: largest joint change per IK iteration (rad).
        rotation_weight: weight of the orientation error against the position error (m/rad).
        mode: ``"ik"`` (joint targets for the position servos, the default) or ``"osc"``
            (operational-space control: the servos become torque motors and a task-space
            impedance is computed at every physics step).
        osc_kp_pos: OSC translational stiffness (N/m per unit task inertia, i.e. 1/s^2).
        osc_kp_rot: OSC rotational stiffness (1/s^2).
        osc_damping_ratio: OSC damping ratio.
    """

    max_speed: float = 0.3
    max_yaw_rate: float = 2.0
    damping: float = 0.02
    iterations: int = 4
    max_joint_step: float = 0.2
    rotation_weight: float = 0.3
    mode: str = "ik"
    osc_kp_pos: float = 900.0
    osc_kp_rot: float = 400.0
    osc_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in ("ik", "osc"):
            raise SimError(f"ControllerConfig.mode must be 'ik' or 'osc', got {self.mode!r}")
        for name in ("max_speed", "max_yaw_rate", "damping", "max_joint_step",
                     "rotation_weight", "osc_kp_pos", "osc_kp_rot", "osc_damping_ratio"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise SimError(f"ControllerConfig.{name} must be a positive number, got {value!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise SimError(f"ControllerConfig.iterations must be an integer >= 1, "
                           f"got {self.iterations!r}")


def yaw_matrix(yaw: float) -> np.ndarray:
    """Tool-down orientation with the jaw-closing axis at ``yaw``: ``Rz(yaw)``, shape (3, 3)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tcp_yaw(xmat: np.ndarray) -> float:
    """Yaw of the jaw-closing axis (the tcp frame's x axis) in the table plane (rad)."""
    r = np.asarray(xmat).reshape(3, 3)
    return math.atan2(r[1, 0], r[0, 0])


class CartesianController:
    """DLS inverse kinematics for the tcp site, warm-started every control period.

    Args:
        model: the compiled ``mujoco.MjModel``.
        index: ids from :func:`stepstl.sim.builder.index_model`.
        config: settings.
    """

    def __init__(self, model, index: ModelIndex, config: ControllerConfig | None = None) -> None:
        self.model = model
        self.index = index
        self.config = config or ControllerConfig()
        self._kin = mujoco.MjData(model)
        self._qadr = np.array(index.arm_qpos)
        self._dof = np.array(index.arm_dof)
        jnt = [int(np.where(model.jnt_qposadr == a)[0][0]) for a in index.arm_qpos]
        self._lo = model.jnt_range[jnt, 0].copy()
        self._hi = model.jnt_range[jnt, 1].copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.q_target = HOME_GUESS.copy()
        self._mass: np.ndarray | None = None
        self.ref_pos = np.zeros(3)
        self.ref_yaw = 0.0

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """tcp position (3,) and rotation (3, 3) for arm joints ``q`` (6,)."""
        self._kin.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self._kin)
        s = self.index.tcp_site
        return self._kin.site_xpos[s].copy(), self._kin.site_xmat[s].reshape(3, 3).copy()

    def solve(self, pos: np.ndarray, yaw: float, q0: np.ndarray, iterations: int | None = None,
              tol: float = 1e-5) -> tuple[np.ndarray, float]:
        """Damped-least-squares IK for a tool-down pose.

        Args:
            pos: target tcp position, shape (3,).
            yaw: target yaw (rad).
            q0: initial joints, shape (6,).
            iterations: iteration budget (defaults to the config's).
            tol: stop when the weighted 6-D error norm falls below this.

        Returns:
            ``(q, err)``: joints shape (6,) and the final weighted error norm.
        """
        cfg = self.config
        rdes = yaw_matrix(yaw)
        q = np.clip(np.asarray(q0, dtype=float).copy(), self._lo, self._hi)
        lam2 = cfg.damping**2
        err_norm = math.inf
        for _ in range(cfg.iterations if iterations is None else iterations):
            p, r = self.forward(q)
            ep = pos - p
            # 0.5 * sum_i r_i x rdes_i, written as the vee of the skew part of Rdes R^T.
            a = rdes @ r.T
            er = 0.5 * np.array([a[2, 1] - a[1, 2], a[0, 2] - a[2, 0], a[1, 0] - a[0, 1]])
            e = np.concatenate([ep, cfg.rotation_weight * er])
            err_norm = float(np.linalg.norm(e))
            if err_norm < tol:
                break
            mujoco.mj_comPos(self.model, self._kin)
            mujoco.mj_jacSite(self.model, self._kin, self._jacp, self._jacr, self.index.tcp_site)
            jac = np.vstack([self._jacp[:, self._dof],
                             cfg.rotation_weight * self._jacr[:, self._dof]])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), e)
            step = np.max(np.abs(dq))
            if step > cfg.max_joint_step:
                dq *= cfg.max_joint_step / step
            q = np.clip(q + dq, self._lo, self._hi)
        return q, err_norm

    def reset(self, pos: np.ndarray, yaw: float) -> np.ndarray:
        """Solve the home pose from :data:`HOME_GUESS` and make it the reference.

        Returns:
            The joint solution, shape (6,).

        Raises:
            SimError: the pose is out of reach (IK residual above 1 mm).
        """
        q, err = self.solve(np.asarray(pos, float), yaw, HOME_GUESS, iterations=200, tol=1e-7)
        if err > 1e-3:
            raise SimError(f"the home pose {list(pos)} (yaw {yaw}) is out of the arm's reach "
                           f"(IK residual {err:.4f}); choose a tcp position closer to the base")
        self.q_target = q
        self.ref_pos = np.asarray(pos, float).copy()
        self.ref_yaw = float(yaw)
        return q

    def track(self, target_pos: np.ndarray, target_yaw: float, dt: float) -> np.ndarray:
        """Move the reference toward a target within the speed limits and solve IK.

        Args:
            target_pos: commanded tcp position, shape (3,).
            target_yaw: commanded yaw (rad); the reference turns the short way round.
            dt: control period (s).

        Returns:
            Joint targets for the servos, shape (6,).
        """
        cfg = self.config
        delta = np.asarray(target_pos, float) - self.ref_pos
        dist = float(np.linalg.norm(delta))
        max_step = cfg.max_speed * dt
        if dist > max_step:
            delta *= max_step / dist
        self.ref_pos = self.ref_pos + delta
        dyaw = (target_yaw - self.ref_yaw + math.pi) % (2 * math.pi) - math.pi
        dyaw = max(-cfg.max_yaw_rate * dt, min(cfg.max_yaw_rate * dt, dyaw))
        self.ref_yaw = self.ref_yaw + dyaw
        if cfg.mode == "ik":
            self.q_target, _ = self.solve(self.ref_pos, self.ref_yaw, self.q_target)
        return self.q_target

    def osc_torques(self, data) -> np.ndarray:
        """Operational-space joint torques that pull the tcp toward the reference pose.

        ``tau = J^T Lambda (Kp e - Kd J qdot)`` with the task-space inertia
        ``Lambda = (J M^-1 J^T)^-1`` of the arm (damped), the 6-D pose error ``e`` (position,
        and orientation toward tool-down at the reference yaw) and critical damping. Gravity is
        compensated by the bodies' ``gravcomp``. Call once per physics step.

        Args:
            data: the simulation's ``MjData`` (positions and kinematics current).

        Returns:
            Joint torques for the six arm motors, shape (6,).
        """
        cfg = self.config
        m, s = self.model, self.index.tcp_site
        mujoco.mj_jacSite(m, data, self._jacp, self._jacr, s)
        jac = np.vstack([self._jacp[:, self._dof], self._jacr[:, self._dof]])
        if self._mass is None or self._mass.shape[0] != m.nv:
            self._mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, data, self._mass)
        mass = self._mass[np.ix_(self._dof, self._dof)]
        lam_inv = jac @ np.linalg.solve(mass, jac.T)
        lam = np.linalg.inv(lam_inv + 1e-6 * np.eye(6))
        p = data.site_xpos[s]
        r = data.site_xmat[s].reshape(3, 3)
        a = yaw_matrix(self.ref_yaw) @ r.T
        er = 0.5 * np.array([a[2, 1] - a[1, 2], a[0, 2] - a[2, 0], a[1, 0] - a[0, 1]])
        v = jac @ data.qvel[self._dof]
        kp = np.array([cfg.osc_kp_pos] * 3 + [cfg.osc_kp_rot] * 3)
        kd = 2.0 * cfg.osc_damping_ratio * np.sqrt(kp)
        acc = kp * np.concatenate([self.ref_pos - p, er]) - kd * v
        return jac.T @ (lam @ acc)
