"""Object catalogue and table layout shared by the scene builder, the tasks and the demonstrator.

Units are metres and radians; the robot base sits at the world origin on the table top (z = 0) and faces +x.
Pickup spots and areas lie on arcs around the base so every one is reachable with the gripper pointing
straight down (the SO-100's reach is about 0.25 m at table height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SHAPES = ("cube", "rectangle", "cylinder")
COLORS = ("red", "green", "yellow", "blue")
# Paper appendix (both tasks): which colours each shape comes in.
SHAPE_COLORS: dict[str, tuple[str, ...]] = {
    "cube": ("red", "green", "yellow"),
    "rectangle": ("red", "blue", "green", "yellow"),
    "cylinder": ("red", "blue", "green"),
}
OBJECT_TYPES: tuple[tuple[str, str], ...] = tuple((s, c) for s in SHAPES for c in SHAPE_COLORS[s])

RGBA = {
    "red": (0.85, 0.12, 0.10, 1.0),
    "green": (0.12, 0.65, 0.22, 1.0),
    "yellow": (0.95, 0.82, 0.10, 1.0),
    "blue": (0.12, 0.30, 0.90, 1.0),
}

# Every object is 3 cm across its grasp axis so one gripper opening serves all; the rectangular prism lies
# flat (6 × 3 × 2.5 cm) so it can carry another object; the cylinder stands upright (it only goes on top).
CUBE_HALF = 0.015
RECT_HALF = (0.030, 0.015, 0.0125)
CYL_RADIUS, CYL_HALF_HEIGHT = 0.015, 0.0175
OBJECT_MASS = {"cube": 0.025, "rectangle": 0.035, "cylinder": 0.02}


def half_height(shape: str) -> float:
    """Half of the object's height when resting upright, i.e. its centre's height above its support."""
    return {"cube": CUBE_HALF, "rectangle": RECT_HALF[2], "cylinder": CYL_HALF_HEIGHT}[shape]


def grasp_symmetry(shape: str) -> float:
    """Yaw period of the object's grasp axes: a cube can be gripped across either face pair (π/2), a
    rectangle only across its short side (π), a cylinder anywhere (0 means any yaw).
    """
    return {"cube": math.pi / 2, "rectangle": math.pi, "cylinder": 0.0}[shape]


@dataclass(frozen=True)
class Spot:
    """A named place on the table: a pickup location / zone or a collection area (square, side ``size``)."""

    name: str
    x: float
    y: float
    size: float = 0.0

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        half = self.size / 2 + margin
        return abs(x - self.x) <= half and abs(y - self.y) <= half


def _polar(name: str, radius: float, degrees: float, size: float = 0.0) -> Spot:
    a = math.radians(degrees)
    return Spot(name, round(radius * math.cos(a), 4), round(radius * math.sin(a), 4), size)


AREA_SIZE = 0.09
PICK_RADIUS = 0.20
AREA_RADIUS = 0.18


@dataclass(frozen=True)
class Layout:
    """Where a task's objects start (``pickups``) and where they go (``areas``)."""

    pickups: tuple[Spot, ...]
    areas: tuple[Spot, ...]

    def pickup(self, name: str) -> Spot:
        return next(s for s in self.pickups if s.name == name)

    def area(self, name: str) -> Spot:
        return next(s for s in self.areas if s.name == name)


# Task 1: locations 1–5 from the robot's left to its right; area A on the left, B on the right.
SORTING_LAYOUT = Layout(
    pickups=tuple(_polar(str(i + 1), PICK_RADIUS, deg) for i, deg in enumerate((40, 20, 0, -20, -40))),
    areas=(_polar("A", AREA_RADIUS, 80, AREA_SIZE), _polar("B", AREA_RADIUS, -80, AREA_SIZE)),
)
# Task 2: zones 1–3 from left to right and one collection area on the right where the stack is built.
ORDERING_LAYOUT = Layout(
    pickups=tuple(_polar(str(i + 1), PICK_RADIUS, deg) for i, deg in enumerate((45, 15, -15))),
    areas=(_polar("C", AREA_RADIUS, -70, AREA_SIZE),),
)
