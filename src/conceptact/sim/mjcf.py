"""MJCF for the project's SO-100-style arm and the task scenes, generated as a string from primitive geoms.

Mesh models render about 10× slower on these CPUs (SPEC §3), so every part is a box, capsule or cylinder.
The arm follows the SO-100's kinematic chain and rough dimensions (shoulder axis 9.5 cm above the table,
11.5 cm upper arm, 13.5 cm forearm, 8.3 cm from the wrist-flex axis to the grasp point). Its gripper is a
parallel pair of box-shaped fingers on slide joints (one actuated joint ``gripper``, the other mirrored by an
equality constraint) so grasps rest on contact friction alone: no weld, no attachment.

Every scene holds one instance of each of the ten object types; objects an episode does not use are parked
under the table with gravity compensation on, so one compiled model (and one renderer) serves every
configuration of a task.
"""

from __future__ import annotations

import math

from conceptact.sim.layout import (
    CUBE_HALF,
    CYL_HALF_HEIGHT,
    CYL_RADIUS,
    OBJECT_MASS,
    OBJECT_TYPES,
    RECT_HALF,
    RGBA,
    Layout,
)

# Joint names and limits (degrees; SO-100 conventions, see the env for the gripper's 0–100 scale).
ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
JOINT_NAMES = (*ARM_JOINTS, "gripper")
JOINT_LIMITS_DEG = {
    "shoulder_pan": (-110.0, 110.0),
    "shoulder_lift": (-100.0, 100.0),
    "elbow_flex": (-70.0, 130.0),
    "wrist_flex": (-100.0, 100.0),
    "wrist_roll": (-160.0, 160.0),
}
GRIPPER_TRAVEL = 0.035  # metres each finger slides from closed (gripper 0) to fully open (gripper 100)
FINGER_GAP = 0.002  # each finger's inner face sits this far from the centre line when closed
GRASP_TIP_OFFSET = 0.012  # grasp site → fingertip along the approach axis
# Physics runs at 15 sub-steps per 30 Hz control step: stiff enough for stacking contacts, cheap enough
# for > 100 rendered env steps/s.
CONTROL_HZ = 30
SUBSTEPS = 15
TIMESTEP = 1.0 / (CONTROL_HZ * SUBSTEPS)

PARK_Z = -0.30  # parked objects float here, under the table top, out of every camera's view


def _f(*values: float) -> str:
    return " ".join(f"{v:.5g}" for v in values)


def _joint_range(name: str) -> str:
    lo, hi = JOINT_LIMITS_DEG[name]
    return _f(math.radians(lo), math.radians(hi))


def _arm() -> str:
    # Zero pose: upper arm vertical, forearm and gripper pointing forward (+x). Positive flex angles bend
    # the chain forward/down, so "gripper pointing down" means lift + elbow + wrist_flex ≈ 90°.
    arm_joint = 'damping="1.0" armature="0.01"'
    wrist_joint = 'damping="0.3" armature="0.004"'
    finger = f'type="box" size="0.0225 0.004 0.012" friction="1.5 0.02 0.002" condim="4" rgba="{_f(*GREY)}"'
    return f"""
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.045 0.015" pos="0 0 0.015" rgba="{_f(*DARK)}"/>
      <body name="turret" pos="0 0 0.03" gravcomp="1">
        <inertial pos="0 0 0.03" mass="0.15" diaginertia="1e-4 1e-4 1e-4"/>
        <joint name="shoulder_pan" axis="0 0 1" range="{_joint_range("shoulder_pan")}" {arm_joint}/>
        <geom type="box" size="0.025 0.03 0.03" pos="0 0 0.03" rgba="{_f(*ORANGE)}"/>
        <body name="upper_arm" pos="0 0 0.065" gravcomp="1">
          <inertial pos="0 0 0.06" mass="0.12" diaginertia="2e-4 2e-4 3e-5"/>
          <joint name="shoulder_lift" axis="0 1 0" range="{_joint_range("shoulder_lift")}" {arm_joint}/>
          <geom type="capsule" fromto="0 0 0 0 0 0.115" size="0.017" rgba="{_f(*ORANGE)}"/>
          <body name="forearm" pos="0 0 0.115" gravcomp="1">
            <inertial pos="0.065 0 0" mass="0.10" diaginertia="3e-5 2e-4 2e-4"/>
            <joint name="elbow_flex" axis="0 1 0" range="{_joint_range("elbow_flex")}" {arm_joint}/>
            <geom type="capsule" fromto="0 0 0 0.135 0 0" size="0.015" rgba="{_f(*ORANGE)}"/>
            <body name="wrist" pos="0.135 0 0" gravcomp="1">
              <inertial pos="0.015 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="wrist_flex" axis="0 1 0" range="{_joint_range("wrist_flex")}" {wrist_joint}/>
              <geom type="capsule" fromto="0 0 0 0.03 0 0" size="0.014" rgba="{_f(*DARK)}"/>
              <body name="hand" pos="0.03 0 0" gravcomp="1">
                <inertial pos="0.01 0 0" mass="0.06" diaginertia="2e-5 2e-5 2e-5"/>
                <joint name="wrist_roll" axis="1 0 0" range="{_joint_range("wrist_roll")}" {wrist_joint}/>
                <geom name="palm" type="box" size="0.01 0.042 0.016" pos="0.01 0 0" rgba="{_f(*DARK)}"/>
                <site name="grasp" pos="{0.02 + 0.045 - GRASP_TIP_OFFSET} 0 0" size="0.004" rgba="1 0 1 0"/>
                <camera name="wrist" pos="0.0 0 0.04" xyaxes="0 -1 0 {_f(math.sin(0.35), 0, math.cos(0.35))}"
                        fovy="75"/>
                <body name="finger_left" pos="0.02 0 0" gravcomp="1">
                  <inertial pos="0.0225 0.01 0" mass="0.015" diaginertia="3e-6 3e-6 3e-6"/>
                  <joint name="gripper" type="slide" axis="0 1 0" range="0 {GRIPPER_TRAVEL}" damping="2"
                         armature="0.01"/>
                  <geom name="finger_left" pos="0.0225 {FINGER_GAP + 0.004} 0" {finger}/>
                </body>
                <body name="finger_right" pos="0.02 0 0" gravcomp="1">
                  <inertial pos="0.0225 -0.01 0" mass="0.015" diaginertia="3e-6 3e-6 3e-6"/>
                  <joint name="gripper_mirror" type="slide" axis="0 -1 0" range="0 {GRIPPER_TRAVEL}"
                         damping="2" armature="0.01"/>
                  <geom name="finger_right" pos="0.0225 {-FINGER_GAP - 0.004} 0" {finger}/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""


ORANGE = (0.95, 0.55, 0.15, 1.0)
DARK = (0.18, 0.18, 0.2, 1.0)
GREY = (0.45, 0.45, 0.48, 1.0)
AREA_RGBA = {"A": (0.93, 0.93, 0.93, 1.0), "B": (0.30, 0.30, 0.33, 1.0), "C": (0.93, 0.93, 0.93, 1.0)}


def object_body_name(shape: str, color: str) -> str:
    return f"obj_{shape}_{color}"


def _object(shape: str, color: str, index: int) -> str:
    if shape == "cube":
        geom = f'type="box" size="{_f(CUBE_HALF, CUBE_HALF, CUBE_HALF)}"'
    elif shape == "rectangle":
        geom = f'type="box" size="{_f(*RECT_HALF)}"'
    else:
        geom = f'type="cylinder" size="{_f(CYL_RADIUS, CYL_HALF_HEIGHT)}"'
    name = object_body_name(shape, color)
    park = f"{_f(-0.2 + 0.1 * index, 0.0, PARK_Z)}"
    return f"""
    <body name="{name}" pos="{park}" gravcomp="1">
      <freejoint name="{name}"/>
      <geom name="{name}" {geom} mass="{OBJECT_MASS[shape]}" rgba="{_f(*RGBA[color])}"
            friction="1.0 0.01 0.001" condim="4"/>
    </body>"""


def _markers(layout: Layout) -> str:
    parts = []
    for spot in layout.pickups:
        parts.append(
            f'<geom name="pickup_{spot.name}" type="cylinder" size="0.022 0.0004" '
            f'pos="{_f(spot.x, spot.y, 0.0004)}" rgba="0.62 0.56 0.48 1" '
            'contype="0" conaffinity="0"/>'
        )
    for spot in layout.areas:
        half = spot.size / 2
        parts.append(
            f'<geom name="area_{spot.name}" type="box" size="{_f(half, half, 0.0005)}" '
            f'pos="{_f(spot.x, spot.y, 0.0005)}" rgba="{_f(*AREA_RGBA[spot.name])}" '
            f'contype="0" conaffinity="0"/>'
        )
    return "\n    ".join(parts)


FRONT_CAMERA = ((0.46, -0.16, 0.30), (0.08, 0.0, 0.02))  # (position, point looked at)


def _look_at(pos: tuple[float, float, float], target: tuple[float, float, float]) -> str:
    """MJCF ``xyaxes`` for a camera at ``pos`` looking at ``target`` with world z up in the image."""
    forward = [t - p for p, t in zip(pos, target, strict=True)]
    norm = math.sqrt(sum(v * v for v in forward))
    fx, fy, fz = (v / norm for v in forward)
    right = (fy, -fx, 0.0)  # forward × z
    rn = math.hypot(right[0], right[1])
    rx, ry = right[0] / rn, right[1] / rn
    up = (ry * fz, -rx * fz, rx * fy - ry * fx)  # right × forward
    return _f(rx, ry, 0.0, *up)


def scene_xml(layout: Layout) -> str:
    """The full scene: table, spot markers, the arm, ten parked objects, and the ``scene``/``wrist``/``front``
    cameras (``front`` is a showcase view for pictures; policies see ``scene`` and ``wrist``).
    """
    objects = "".join(_object(s, c, i) for i, (s, c) in enumerate(OBJECT_TYPES))
    return f"""<mujoco model="conceptact_so100">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP:.8f}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.88 0.9 0.93" rgb2="0.62 0.66 0.72" width="32"
             height="32"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0.3 0.2 1.2" dir="-0.2 -0.15 -1" directional="true" diffuse="0.45 0.45 0.45"
           castshadow="true"/>
    <geom name="table" type="box" size="0.36 0.40 0.01" pos="0.1 0 -0.01" rgba="0.78 0.70 0.58 1"/>
    {_markers(layout)}
    <camera name="scene" pos="0.105 0 0.52" xyaxes="0 -1 0 1 0 0" fovy="50"/>
    <camera name="front" pos="{_f(*FRONT_CAMERA[0])}" xyaxes="{_look_at(*FRONT_CAMERA)}" fovy="45"/>
    {_arm()}
    {objects}
  </worldbody>
  <equality>
    <joint joint1="gripper_mirror" joint2="gripper" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>
  <contact>
    <exclude body1="base" body2="turret"/>
    <exclude body1="hand" body2="finger_left"/>
    <exclude body1="hand" body2="finger_right"/>
    <exclude body1="finger_left" body2="finger_right"/>
  </contact>
  <actuator>
    <position name="shoulder_pan" joint="shoulder_pan" kp="30" forcerange="-3 3"/>
    <position name="shoulder_lift" joint="shoulder_lift" kp="30" forcerange="-3 3"/>
    <position name="elbow_flex" joint="elbow_flex" kp="30" forcerange="-3 3"/>
    <position name="wrist_flex" joint="wrist_flex" kp="12" forcerange="-1.5 1.5"/>
    <position name="wrist_roll" joint="wrist_roll" kp="12" forcerange="-1.5 1.5"/>
    <position name="gripper" joint="gripper" kp="300" forcerange="-5 5" ctrlrange="0 {GRIPPER_TRAVEL}"/>
  </actuator>
</mujoco>
"""
