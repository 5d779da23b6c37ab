"""Jacobian task-space control: end-effector twist → joint velocities (damped least squares).

``q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ v  +  (I − J⁺J) q̇₀`` with a secondary task ``q̇₀`` that pushes joints away
from their limits, then a per-joint velocity clamp and a clamp that stops any joint from being
commanded past its limit (minus a margin) in one step. This is the "Jacobian-based task space
controller" of the paper's Sec. III-D.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from taskgames.sim.arm import IIWA14_VEL_LIMITS, ArmHandle


def orientation_error(R_current: np.ndarray, R_target: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) that turns ``R_current`` into ``R_target``, in the world frame."""
    return Rotation.from_matrix(R_target @ R_current.T).as_rotvec()


class TaskSpaceController:
    """Damped least-squares resolution of an end-effector twist with joint-limit avoidance.

    Parameters
    ----------
    arm : ArmHandle
    damping : float
        λ of the damped pseudo-inverse (m); larger is safer near singularities, less exact.
    limit_gain : float
        Gain of the null-space push away from joint limits (1/s).
    limit_margin : float
        Joints are never commanded closer than this to a limit (rad).
    vel_limits : ndarray, shape (7,)
        Joint speed limits (rad/s); the iiwa 14's by default.
    site_id : int, optional
        The controlled point: the TCP by default, or a site on something the gripper holds
        rigidly (e.g. the lip of a cup, so that tilting turns about the lip).
    """

    def __init__(self, arm: ArmHandle, *, damping: float = 0.05, limit_gain: float = 1.0,
                 limit_margin: float = 0.05, vel_limits=IIWA14_VEL_LIMITS,
                 site_id: int | None = None) -> None:
        if damping < 0:
            raise ValueError(f"damping must be >= 0, got {damping!r}")
        self.arm = arm
        self.damping = float(damping)
        self.limit_gain = float(limit_gain)
        self.limit_margin = float(limit_margin)
        self.vel_limits = np.asarray(vel_limits, dtype=float)
        self.site_id = site_id
        self._mid = (arm.lower + arm.upper) / 2
        self._half = (arm.upper - arm.lower) / 2

    def joint_velocities(self, twist, *, weights=None) -> np.ndarray:
        """Joint velocities (7,) for an end-effector twist (6,) = (v [m/s], ω [rad/s]) in the world.

        ``weights`` (6,) scales the rows of the task (e.g. 0 for directions left free).
        """
        twist = np.asarray(twist, dtype=float)
        if twist.shape != (6,):
            raise ValueError(f"twist must have shape (6,) = (vx, vy, vz, wx, wy, wz), "
                             f"got {twist.shape}")
        J = self.arm.jacobian(self.site_id)
        if weights is not None:
            w = np.asarray(weights, dtype=float)
            J, twist = J * w[:, None], twist * w
        JJt = J @ J.T + (self.damping ** 2) * np.eye(6)
        qdot = J.T @ np.linalg.solve(JJt, twist)
        q = self.arm.data.qpos[self.arm.qpos_adr]
        # Gradient of Σ((q − mid)/half)⁴: negligible mid-range, strong near a limit.
        push = -self.limit_gain * 4 * ((q - self._mid) / self._half) ** 3 / self._half
        J_pinv = J.T @ np.linalg.solve(JJt, np.eye(6))
        qdot = qdot + (np.eye(7) - J_pinv @ J) @ push
        scale = np.max(np.abs(qdot) / self.vel_limits)
        if scale > 1.0:  # scale all joints together so the direction of motion is kept
            qdot = qdot / scale
        return qdot

    def step(self, twist, dt: float, *, weights=None) -> np.ndarray:
        """Resolve ``twist`` and advance the joint servo targets by ``dt``; returns q̇ (7,)."""
        qdot = self.joint_velocities(twist, weights=weights)
        target = self.arm.target + qdot * dt
        lo, hi = self.arm.lower + self.limit_margin, self.arm.upper - self.limit_margin
        target = np.clip(target, lo, hi)
        qdot = (target - self.arm.target) / dt
        self.arm.command_velocity(qdot, dt)
        return qdot

    @staticmethod
    def pose_twist(p, R, p_target, R_target, *, k_pos: float = 2.0, k_rot: float = 2.0,
                   max_speed: float = 0.3) -> np.ndarray:
        """Proportional twist (6,) that drives pose (p, R) to (p_target, R_target)."""
        v = k_pos * (np.asarray(p_target) - np.asarray(p))
        n = np.linalg.norm(v)
        if n > max_speed:
            v *= max_speed / n
        return np.concatenate([v, k_rot * orientation_error(R, R_target)])

