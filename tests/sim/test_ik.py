"""Damped least-squares IK reaches every pickup spot and area with the gripper pointing down."""

import math

import numpy as np
import pytest

from conceptact.sim.ik import ArmIK, down_pose
from conceptact.sim.layout import ORDERING_LAYOUT, SORTING_LAYOUT
from conceptact.sim.physics import Scene


@pytest.mark.parametrize("layout", [SORTING_LAYOUT, ORDERING_LAYOUT])
def test_reaches_every_spot(layout):
    ik = ArmIK(Scene(layout).model)
    for spot in (*layout.pickups, *layout.areas):
        for dx, dy, z in [(0, 0, 0.017), (0.02, -0.02, 0.017), (0, 0, 0.12)]:
            target = np.array([spot.x + dx, spot.y + dy, z])
            yaw = math.atan2(target[1], target[0]) + math.pi / 2 + 0.4
            q, err = ik.solve(None, target, down_pose(yaw), iters=200)
            pos, rot = ik.forward(q)
            assert err < 1e-3 and np.linalg.norm(pos - target) < 1e-3, (spot, dx, dy, z)
            assert rot[:, 0] @ np.array([0, 0, -1.0]) > 0.999  # approach axis points down
            assert abs(rot[:, 1] @ np.array([math.cos(yaw), math.sin(yaw), 0])) > 0.999
