"""Scripted demonstrator: Cartesian pick-and-place waypoints solved to joints by damped least-squares IK.

It reads object poses from the simulator (privileged information a policy never gets) when each waypoint is
due, so later picks and placements see the scene as it really is (e.g. the current height of the stack).
Per episode it draws a speed factor per move, hover heights and small grasp / placement offsets from its own
generator, so demonstrations of one configuration differ the way human teleoperation would.

Usage (one action per control step)::

    env = make_env("sorting")
    demo = ScriptedDemonstrator(env, rng=np.random.default_rng(0))
    obs, info = env.reset(seed=0, options={"config": "cube-red-3"})
    demo.reset()
    while not demo.done:
        obs, reward, terminated, truncated, info = env.step(demo.act(obs))

``run_episode`` wraps that loop. Given an ``ActionNoise`` it executes perturbed targets while the recorded
action stays the demonstrator's own (DART, Laskey et al. 2017): the arm leaves the ideal path and the labels
show how to come back to it, which a perfect demonstrator's data never does.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from conceptact.sim.ik import ArmIK, down_pose
from conceptact.sim.layout import grasp_symmetry
from conceptact.sim.mjcf import GRASP_TIP_OFFSET

OPEN, CLOSED = 70.0, 0.0  # gripper targets (0–100): 5.3 cm between the pads is ample for 3 cm objects
TABLE_CLEARANCE = 0.005  # fingertips stay this far above the table while grasping


@dataclass(frozen=True)
class Waypoint:
    """A grasp-site pose in cylindrical coordinates around the base, reached over ``steps`` control steps.

    ``rho`` is the closing direction's yaw relative to the arm's natural one (θ + 90°), i.e. roughly the
    wrist roll; interpolating (r, θ, z, ρ) makes carries sweep around the base like a real arm.
    """

    r: float
    theta: float
    z: float
    rho: float
    gripper: float
    steps: int = 1

    @property
    def xyz(self) -> np.ndarray:
        return np.array([self.r * math.cos(self.theta), self.r * math.sin(self.theta), self.z])

    def distance(self, other: Waypoint) -> float:
        return float(np.linalg.norm(self.xyz - other.xyz)) + 0.03 * abs(self.rho - other.rho)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _nearest_rho(yaw: float, theta: float, period: float) -> float:
    """The closing-direction yaw equivalent to ``yaw`` modulo ``period`` with the least wrist roll."""
    rho = _wrap(yaw - theta - math.pi / 2)
    if period <= 0:
        return 0.0
    return (rho + period / 2) % period - period / 2


def _min_jerk(tau: float) -> float:
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


class ScriptedDemonstrator:
    """Drives ``env`` (a ``ConceptActEnv``) through the current configuration; call ``reset`` per episode."""

    def __init__(
        self,
        env,
        rng: np.random.Generator | None = None,
        speed: tuple[float, float] = (0.9, 1.2),
        place_override: tuple[float, float] | None = None,
        order_override: str | None = None,
    ):
        self.env = env.unwrapped
        self.rng = rng if rng is not None else np.random.default_rng()
        self.speed = speed
        # Deliberate mistakes, for testing scores and for failure data: sorting puts the object at
        # ``place_override`` (x, y); ordering stacks the zones in ``order_override`` (e.g. "213", or "12"
        # to stop after two objects) instead of the configuration's order.
        self.place_override = place_override
        self.order_override = order_override
        self.ik = ArmIK(self.env.scene.model)
        self.done = True

    # --- public API ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Start a new plan for the env's current configuration (call after ``env.reset``)."""
        scene = self.env.scene
        self.q = scene.data.qpos[scene.qadr[:5]].copy()
        pos, rot = self.ik.forward(self.q)
        theta = math.atan2(pos[1], pos[0])
        yaw = math.atan2(rot[1, 1], rot[0, 1])
        self.current = Waypoint(
            math.hypot(pos[0], pos[1]),
            theta,
            pos[2],
            _wrap(yaw - theta - math.pi / 2),
            float(self.env.scene.joints_deg()[5]),
        )
        self._plan = self._waypoints()
        self._segment: Iterator[Waypoint] = iter(())
        self.done = False

    def act(self, obs=None) -> np.ndarray:
        """Joint targets (6,) float32 in SO-100 units for the next control step; sets ``done`` at the end."""
        target = next(self._segment, None)
        while target is None:
            goal = next(self._plan, None)
            if goal is None:
                self.done = True
                target = self.current
                break
            self._segment = self._interpolate(self.current, goal)
            target = next(self._segment, None)
        return self._joints(target)

    # --- planning -----------------------------------------------------------------------------------
    def _waypoints(self) -> Iterator[Waypoint]:
        config = self.env.config
        if self.env.task.name == "sorting":
            yield from self._pick(0)
            if self.place_override is not None:
                xy = np.asarray(self.place_override, dtype=float)
            else:
                area = self.env.task.layout.area(config.target)
                xy = np.array(area.xy) + self.rng.uniform(-0.015, 0.015, 2)
            yield from self._place(0, xy, support=None)
        else:
            zones = [o["zone"] for o in config.objects]
            area = self.env.task.layout.areas[0]
            support = None
            for zone in self.order_override or config.target:
                index = zones.index(zone)
                yield from self._pick(index)
                if support is None:
                    xy = np.array(area.xy) + self.rng.uniform(-0.008, 0.008, 2)
                else:
                    xy = self.env.scene.object_pose(support)[0][:2] + self.rng.uniform(-0.002, 0.002, 2)
                yield from self._place(index, xy, support)
                support = index
        yield replace(self.current, steps=int(self.rng.integers(3, 7)))  # let the scene settle

    def _steps(self, a: Waypoint, b: Waypoint) -> int:
        return max(6, round((10 + 80 * a.distance(b)) * self.rng.uniform(*self.speed)))

    def _move(self, **changes) -> Waypoint:
        goal = replace(self.current, **changes)
        return replace(goal, steps=self._steps(self.current, goal))

    def _pick(self, index: int) -> Iterator[Waypoint]:
        scene = self.env.scene
        shape = scene.active[index][0]
        pos, yaw = scene.object_pose(index)
        xy = pos[:2] + self.rng.uniform(-0.002, 0.002, 2)
        r, theta = float(np.hypot(*xy)), math.atan2(xy[1], xy[0])
        # A cube or rectangle is gripped across its local y faces (a rectangle's short side).
        rho = _nearest_rho(yaw + math.pi / 2, theta, grasp_symmetry(shape))
        top = max(s.top_z for s in scene.object_states())
        grasp_z = max(float(pos[2]), GRASP_TIP_OFFSET + TABLE_CLEARANCE) + self.rng.uniform(-0.002, 0.002)
        yield self._move(r=r, theta=theta, z=top + self.rng.uniform(0.05, 0.07), rho=rho, gripper=OPEN)
        yield self._move(z=grasp_z)
        yield replace(self.current, gripper=CLOSED, steps=int(self.rng.integers(8, 11)))
        yield replace(self.current, steps=int(self.rng.integers(3, 6)))
        yield self._move(z=self._carry_z(index, grasp_z - pos[2] + _half(scene, index)))

    def _carry_z(self, index: int, site_above_bottom: float) -> float:
        others = [s.top_z for i, s in enumerate(self.env.scene.object_states()) if i != index]
        return max(0.10, max(others, default=0.0) + site_above_bottom + 0.03)

    def _place(self, index: int, xy: np.ndarray, support: int | None) -> Iterator[Waypoint]:
        scene = self.env.scene
        state = scene.object_states()[index]
        site = scene.data.site_xpos[scene.grasp_site]
        site_above_bottom = float(site[2] - state.bottom_z)
        r, theta = float(np.hypot(*xy)), math.atan2(xy[1], xy[0])
        rho = self.current.rho
        support_top = 0.0
        if support is not None:
            support_top = scene.object_states()[support].top_z
            rho = self._aligned_rho(index, support, theta)
        carry = self._carry_z(index, site_above_bottom)
        yield self._move(r=r, theta=theta, z=carry, rho=rho)
        yield replace(self.current, steps=int(self.rng.integers(2, 5)))
        # Close the loop once above the target: the object sits a few mm off the grasp site (grasp offsets,
        # tracking lag), which on a 3 cm support is the difference between a stack and a heap.
        held = scene.object_states()[index]
        site = scene.data.site_xpos[scene.grasp_site]
        fixed = self.current.xyz[:2] + (xy - np.array(held.pos[:2]))
        yield self._move(
            r=float(np.hypot(*fixed)),
            theta=math.atan2(fixed[1], fixed[0]),
            z=support_top + float(site[2] - held.bottom_z) + self.rng.uniform(0.003, 0.006),
        )
        yield replace(self.current, gripper=OPEN, steps=int(self.rng.integers(6, 9)))
        yield replace(self.current, steps=int(self.rng.integers(2, 5)))
        yield self._move(z=self.current.z + self.rng.uniform(0.05, 0.07))

    def _aligned_rho(self, held: int, support: int, theta: float) -> float:
        """Wrist roll that lines the held object's faces up with the object below (stacks stay stable)."""
        scene = self.env.scene
        _, held_yaw = scene.object_pose(held)
        _, support_yaw = scene.object_pose(support)
        hand_yaw = self.current.theta + math.pi / 2 + self.current.rho
        offset = held_yaw - hand_yaw  # fixed while held
        period = grasp_symmetry(scene.active[held][0])
        if period <= 0:
            return 0.0
        return _nearest_rho(support_yaw - offset, theta, period)

    # --- execution ----------------------------------------------------------------------------------
    def _interpolate(self, a: Waypoint, b: Waypoint) -> Iterator[Waypoint]:
        dtheta = _wrap(b.theta - a.theta)
        for i in range(1, b.steps + 1):
            s = _min_jerk(i / b.steps)
            self.current = Waypoint(
                a.r + s * (b.r - a.r),
                a.theta + s * dtheta,
                a.z + s * (b.z - a.z),
                a.rho + s * (b.rho - a.rho),
                a.gripper + s * (b.gripper - a.gripper),
            )
            yield self.current

    def _joints(self, w: Waypoint) -> np.ndarray:
        rot = down_pose(w.theta + math.pi / 2 + w.rho)
        self.q, _ = self.ik.solve(self.q, w.xyz, rot, iters=12)
        return np.concatenate([np.degrees(self.q), [w.gripper]]).astype(np.float32)


def _half(scene, index: int) -> float:
    state = scene.object_states()[index]
    return (state.top_z - state.bottom_z) / 2


class ActionNoise:
    """Temporally correlated noise on the executed arm-joint targets: an Ornstein–Uhlenbeck process per joint
    with stationary standard deviation ``scale_deg`` degrees and time constant ``tau_steps`` control steps.

    Independent per-step noise would be smoothed away by the position controllers; a perturbation held for a
    third of a second moves the arm a few millimetres off the path at 1° (the shoulder is ≈ 25 cm from the
    gripper), which is the size of error a policy makes. The gripper is never perturbed: the demonstrations
    must still succeed, and a grasp the labels call closed should be closed.
    """

    ARM_JOINTS = 5  # of the 6 targets; the sixth is the gripper

    def __init__(self, scale_deg: float, rng: np.random.Generator, tau_steps: float = 10.0):
        if not scale_deg > 0 or not tau_steps > 0:
            raise ValueError(f"ActionNoise: scale_deg={scale_deg} and tau_steps={tau_steps} must be > 0")
        self.scale, self.rng = float(scale_deg), rng
        self.keep = math.exp(-1.0 / tau_steps)
        self.state = self.rng.normal(0.0, self.scale, self.ARM_JOINTS)  # stationary from the first step

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """The target to execute for ``action`` this step (the process advances one step)."""
        out = np.asarray(action, dtype=np.float32).copy()
        out[: self.ARM_JOINTS] += self.state.astype(np.float32)
        fresh = self.rng.normal(0.0, self.scale * math.sqrt(1.0 - self.keep**2), self.ARM_JOINTS)
        self.state = self.keep * self.state + fresh
        return out


def run_episode(
    env,
    demo: ScriptedDemonstrator,
    seed: int | None = None,
    config: str | None = None,
    on_step=None,
    noise: ActionNoise | None = None,
) -> dict:
    """Reset ``env`` (to ``config``), run the demonstrator to its end (or truncation) and return the last
    ``info`` plus ``steps``. ``on_step(obs, action)`` sees each observation with the demonstrator's action in
    it; with ``noise``, ``noise(action)`` is what the arm executes.
    """
    obs, info = env.reset(seed=seed, options={"config": config} if config else None)
    demo.reset()
    steps = 0
    while not demo.done:
        action = demo.act(obs)
        if demo.done:
            break
        if on_step is not None:
            on_step(obs, action)
        obs, _, _, truncated, info = env.step(action if noise is None else noise(action))
        steps += 1
        if truncated:
            break
    return {**info, "steps": steps}
