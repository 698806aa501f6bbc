"""Damped least-squares inverse kinematics for the arm's grasp site, on MuJoCo Jacobians.

The solver works on its own ``MjData`` (kinematics only), so planning never disturbs the simulation. The
arm has five joints; a pose with the gripper pointing straight down and a chosen closing direction is five
constraints (the flex axes are parallel, so the sideways tilt of the approach axis is always zero and its
Jacobian row is empty), which damping handles without special cases.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from conceptact.sim.mjcf import ARM_JOINTS, JOINT_LIMITS_DEG

ROT_WEIGHT = 0.25  # metres per radian: 1 cm of position error weighs like ~2.3° of orientation error


def down_pose(yaw: float) -> np.ndarray:
    """Grasp-site rotation (columns = site axes in world) pointing down with the fingers closing along
    ``yaw``: site x (approach) = −z, site y (closing) = (cos yaw, sin yaw, 0).
    """
    x = np.array([0.0, 0.0, -1.0])
    y = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    return np.stack([x, y, np.cross(x, y)], axis=1)


class ArmIK:
    def __init__(self, model: mujoco.MjModel, site: str = "grasp", damping: float = 0.01):
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = model.site(site).id
        self.qadr = np.array([model.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.dofs = np.array([model.joint(j).dofadr[0] for j in ARM_JOINTS])
        self.lo = np.radians([JOINT_LIMITS_DEG[j][0] for j in ARM_JOINTS])
        self.hi = np.radians([JOINT_LIMITS_DEG[j][1] for j in ARM_JOINTS])
        self.damping = damping
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position (3,) and rotation (3, 3) at arm joints ``q`` (rad)."""
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def solve(
        self, q0: np.ndarray | None, pos: np.ndarray, rot: np.ndarray, iters: int = 50, tol: float = 2e-4
    ) -> tuple[np.ndarray, float]:
        """Joints (rad, (5,)) reaching ``pos``/``rot`` from ``q0``, and the final position error (m).

        Each iteration: e = [Δp; w·Δθ] (6,), J = [Jp; w·Jr] (6, 5), Δq = Jᵀ(JJᵀ + λ²I)⁻¹e, clipped to limits.
        Without ``q0`` it starts from a gripper-down pose facing the target: far from the answer (e.g. the
        zero pose for a target 80° to the side) plain DLS can stall against a joint limit.
        """
        if q0 is None:
            q0 = np.array([math.atan2(pos[1], pos[0]), 0.5, 0.3, 0.8, 0.0])
        q = np.array(q0, dtype=np.float64)
        err = math.inf
        for _ in range(iters):
            cur_p, cur_r = self.forward(q)
            dp = pos - cur_p
            # Orientation error as a rotation vector: ½ Σ_i cur_i × target_i (small-angle exact).
            dr = 0.5 * sum(np.cross(cur_r[:, i], rot[:, i]) for i in range(3))
            err = float(np.linalg.norm(dp))
            if err < tol and np.linalg.norm(dr) < 20 * tol:
                break
            mujoco.mj_comPos(self.model, self.data)
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
            jac = np.vstack([self._jacp[:, self.dofs], ROT_WEIGHT * self._jacr[:, self.dofs]])  # (6, 5)
            e = np.concatenate([dp, ROT_WEIGHT * dr])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + self.damping**2 * np.eye(6), e)
            q = np.clip(q + dq, self.lo, self.hi)
        return q, err
