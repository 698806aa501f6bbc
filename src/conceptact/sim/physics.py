"""The compiled scene: joint I/O in SO-100 units, object placement, physical measurements and rendering.

Kept apart from the gymnasium env so the demonstrator, the tests and the benchmark can drive the same
physics without the env's bookkeeping.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from conceptact.sim.layout import OBJECT_TYPES, Layout, half_height
from conceptact.sim.mjcf import (
    ARM_JOINTS,
    GRIPPER_TRAVEL,
    JOINT_LIMITS_DEG,
    PARK_Z,
    SUBSTEPS,
    object_body_name,
    scene_xml,
)
from conceptact.sim.tasks import ObjectState

GRIPPER_GEOMS = ("finger_left", "finger_right", "palm")
LIFT_CLEARANCE = 0.012  # an object's bottom this high above the table counts as lifted
REST_SPEED = 0.03  # m/s; slower counts as resting
ACTION_LOW = np.array([JOINT_LIMITS_DEG[j][0] for j in ARM_JOINTS] + [0.0], dtype=np.float32)
ACTION_HIGH = np.array([JOINT_LIMITS_DEG[j][1] for j in ARM_JOINTS] + [100.0], dtype=np.float32)


def to_sim(action: np.ndarray) -> np.ndarray:
    """SO-100 units (5 joints in degrees, gripper 0 closed – 100 open) → actuator targets (rad, metres)."""
    a = np.clip(np.asarray(action, dtype=np.float64), ACTION_LOW, ACTION_HIGH)
    return np.concatenate([np.radians(a[:5]), [a[5] / 100.0 * GRIPPER_TRAVEL]])


def from_sim(q: np.ndarray) -> np.ndarray:
    return np.concatenate([np.degrees(q[:5]), [q[5] / GRIPPER_TRAVEL * 100.0]]).astype(np.float32)


class Scene:
    """One task layout compiled once; ``place`` swaps which objects are on the table."""

    def __init__(self, layout: Layout):
        self.layout = layout
        self.model = mujoco.MjModel.from_xml_string(scene_xml(layout))
        self.data = mujoco.MjData(self.model)
        m = self.model
        joints = (*ARM_JOINTS, "gripper")
        self.qadr = np.array([m.joint(j).qposadr[0] for j in joints])
        self.vadr = np.array([m.joint(j).dofadr[0] for j in joints])
        self.mirror_qadr = m.joint("gripper_mirror").qposadr[0]
        self.grasp_site = m.site("grasp").id
        self.gripper_geoms = {m.geom(g).id for g in GRIPPER_GEOMS}
        self.finger_geoms = (m.geom("finger_left").id, m.geom("finger_right").id)
        self.bodies = {t: m.body(object_body_name(*t)).id for t in OBJECT_TYPES}
        self.geoms = {t: m.geom(object_body_name(*t)).id for t in OBJECT_TYPES}
        self.obj_qadr = {t: m.joint(object_body_name(*t)).qposadr[0] for t in OBJECT_TYPES}
        self.obj_vadr = {t: m.joint(object_body_name(*t)).dofadr[0] for t in OBJECT_TYPES}
        self.active: list[tuple[str, str]] = []
        self.grasped: list[bool] = []
        self.grasp_order: list[int] = []  # active-object indices in the order they were first grasped

    # --- episode setup ------------------------------------------------------------------------------
    def reset(
        self,
        joints_deg: np.ndarray,
        objects: Sequence[Mapping[str, str]],
        rng: np.random.Generator,
        jitter: float = 0.008,
        yaw_jitter: float = math.radians(15),
    ) -> None:
        """Arm to ``joints_deg``; the configuration's objects onto their spots with random jitter."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q = to_sim(joints_deg)
        d.qpos[self.qadr] = q
        d.qpos[self.mirror_qadr] = q[5]
        d.ctrl[:] = q
        self.active = [(o["shape"], o["color"]) for o in objects]
        self.grasped = [False] * len(objects)
        self.grasp_order = []
        for i, t in enumerate(OBJECT_TYPES):  # park everything, spaced so parked objects never touch
            self._set_object(t, (-0.2 + 0.1 * i, 0.0, PARK_Z), 0.0)
            m.body_gravcomp[self.bodies[t]] = 1.0
        for obj, t in zip(objects, self.active, strict=True):
            spot = self.layout.pickup(obj.get("location") or obj["zone"])
            x, y = spot.x + rng.uniform(-jitter, jitter), spot.y + rng.uniform(-jitter, jitter)
            yaw = math.atan2(spot.y, spot.x) + rng.uniform(-yaw_jitter, yaw_jitter)
            self._set_object(t, (x, y, half_height(t[0]) + 0.0005), yaw)
            m.body_gravcomp[self.bodies[t]] = 0.0
        mujoco.mj_forward(m, d)

    def _set_object(self, t: tuple[str, str], pos: Sequence[float], yaw: float) -> None:
        a = self.obj_qadr[t]
        self.data.qpos[a : a + 3] = pos
        self.data.qpos[a + 3 : a + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.data.qvel[self.obj_vadr[t] : self.obj_vadr[t] + 6] = 0.0

    # --- stepping -----------------------------------------------------------------------------------
    def step(self, action: np.ndarray) -> None:
        """One 30 Hz control step: hold the joint targets for ``SUBSTEPS`` physics steps."""
        self.data.ctrl[:] = to_sim(action)
        mujoco.mj_step(self.model, self.data, nstep=SUBSTEPS)
        self._update_grasped()

    def joints_deg(self) -> np.ndarray:
        return from_sim(self.data.qpos[self.qadr])

    # --- measurements -------------------------------------------------------------------------------
    def _contacts(self) -> set[tuple[int, int]]:
        c = self.data.contact
        n = self.data.ncon
        return {(int(a), int(b)) for a, b in zip(c.geom1[:n], c.geom2[:n], strict=True)}

    @staticmethod
    def _touching(pairs: set[tuple[int, int]], geom: int, others: set[int] | Sequence[int]) -> set[int]:
        """The geoms among ``others`` in contact with ``geom``."""
        return {b if a == geom else a for a, b in pairs if (a == geom and b in others) or (b == geom and a in others)}

    def _update_grasped(self) -> None:
        pairs = self._contacts()
        for i, t in enumerate(self.active):
            if self.grasped[i]:
                continue
            fingers = self._touching(pairs, self.geoms[t], self.finger_geoms)
            if len(fingers) == 2 and self._extent_z(t)[0] > LIFT_CLEARANCE:
                self.grasped[i] = True
                self.grasp_order.append(i)

    def _extent_z(self, t: tuple[str, str]) -> tuple[float, float]:
        """(bottom, top) height of an object's geom, exact for boxes and cylinders at any orientation."""
        g = self.geoms[t]
        z = self.data.geom_xpos[g][2]
        rz = np.abs(self.data.geom_xmat[g].reshape(3, 3)[2])  # |world z| in the geom frame's axes
        size = self.model.geom_size[g]
        if self.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            half = rz[2] * size[1] + size[0] * math.sqrt(max(0.0, 1 - rz[2] ** 2))
        else:
            half = float(rz @ size)
        return z - half, z + half

    def object_states(self) -> list[ObjectState]:
        pairs = self._contacts()
        states = []
        for i, t in enumerate(self.active):
            v = self.data.qvel[self.obj_vadr[t] : self.obj_vadr[t] + 3]
            bottom, top = self._extent_z(t)
            states.append(
                ObjectState(
                    shape=t[0],
                    color=t[1],
                    pos=tuple(float(x) for x in self.data.xpos[self.bodies[t]]),
                    bottom_z=float(bottom),
                    top_z=float(top),
                    resting=bool(np.linalg.norm(v) < REST_SPEED),
                    touching_gripper=bool(self._touching(pairs, self.geoms[t], self.gripper_geoms)),
                    grasped=self.grasped[i],
                    grasp_rank=self.grasp_order.index(i) if self.grasped[i] else None,
                )
            )
        return states

    def object_pose(self, index: int) -> tuple[np.ndarray, float]:
        """(position, yaw) of the ``index``-th active object; yaw of its local x axis about world z."""
        t = self.active[index]
        mat = self.data.xmat[self.bodies[t]].reshape(3, 3)
        return self.data.xpos[self.bodies[t]].copy(), math.atan2(mat[1, 0], mat[0, 0])


class Cameras:
    """Offscreen renders of named cameras at one size (one MuJoCo renderer shared by all cameras).

    Shadows and the skybox cost about 2× and 1.3× per frame on CPU renderers, so policy cameras go without;
    pictures for people turn them on.
    """

    def __init__(self, model: mujoco.MjModel, height: int, width: int, shadows: bool = False, skybox: bool = False):
        # Importing torchvision (torch._dynamo → triton, which carries its own LLVM) after Mesa's EGL renderer
        # has loaded LLVM segfaults, and collect-then-train in one process does exactly that; the other order
        # is safe, so torchvision is loaded before the first renderer (a no-op where a policy already did).
        import torchvision  # noqa: F401

        self.renderer = mujoco.Renderer(model, height, width)
        self.shadows, self.skybox = shadows, skybox

    def render(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        self.renderer.update_scene(data, camera=camera)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.skybox
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()
