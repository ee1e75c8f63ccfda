"""Hand tools lying flat on the table, long axis along x (working end at +x)."""

from __future__ import annotations

import numpy as np
from shapely.geometry import box as rect

from progport.tasks.assets.objects.parts import (
    BLACK,
    CHARCOAL,
    DARK_STEEL,
    DARK_WOOD,
    GLASS,
    ORANGE,
    RED,
    STEEL,
    WOOD,
    X_AXIS,
    Y_AXIS,
    YELLOW,
    Part,
    box,
    cone,
    cylinder,
    extrusion,
    torus,
)
from progport.tasks.assets.objects.spec import household_object


def _handle_rod(radius: float, length: float, x0: float, color: tuple[int, int, int], z: float) -> Part:
    """A rod along x from ``x0`` to ``x0 + length`` with its axis at height ``z``."""
    return cylinder(radius, length, (x0 + length / 2, 0.0, z), color, axis=X_AXIS, sections=16)


@household_object("hammer", size=(0.155, 0.102, 0.024), mass=0.25)
def hammer() -> tuple[Part, ...]:
    return (
        box((0.115, 0.022, 0.018), (-0.0175, 0.0, 0.011), WOOD),
        box((0.035, 0.024, 0.02), (-0.058, 0.0, 0.011), BLACK),
        box((0.026, 0.06, 0.024), (0.062, 0.0, 0.012), DARK_STEEL),
        cylinder(0.012, 0.018, (0.062, 0.038, 0.012), DARK_STEEL, axis=Y_AXIS),
        box((0.02, 0.025, 0.012), (0.066, -0.04, 0.014), DARK_STEEL, yaw=0.35),
    )


@household_object("screwdriver", size=(0.154, 0.027, 0.027), mass=0.08)
def screwdriver() -> tuple[Part, ...]:
    return (
        cylinder(0.013, 0.05, (-0.05, 0.0, 0.013), RED, axis=X_AXIS, sections=6),
        cylinder(0.011, 0.012, (-0.081, 0.0, 0.013), YELLOW, axis=X_AXIS, sections=6),
        cylinder(0.009, 0.01, (-0.02, 0.0, 0.013), YELLOW, axis=X_AXIS, sections=12),
        _handle_rod(0.0035, 0.07, -0.015, STEEL, 0.013),
        box((0.012, 0.007, 0.0015), (0.061, 0.0, 0.013), STEEL),
    )


@household_object("scissors", size=(0.147, 0.066, 0.008), mass=0.06)
def scissors() -> tuple[Part, ...]:
    blade = [(0.0, -0.006), (0.085, -0.001), (0.085, 0.002), (0.0, 0.006)]
    blades = tuple(
        extrusion(
            [(x * np.cos(a) - y * np.sin(a), x * np.sin(a) + y * np.cos(a)) for x, y in blade],
            0.003,
            z,
            STEEL,
        )
        for a, z in ((0.1, 0.0), (-0.1, 0.003))
    )
    loops = tuple(torus(0.013, 0.004, (-0.045, s * 0.016, 0.004), ORANGE) for s in (-1, 1))
    arms = tuple(
        box((0.025, 0.008, 0.006), (-0.018, s * 0.006, 0.003), ORANGE, yaw=-s * 0.35) for s in (-1, 1)
    )
    return (*blades, *loops, *arms, cylinder(0.004, 0.008, (0.0, 0.0, 0.004), DARK_STEEL, sections=12))


@household_object("c clamp", size=(0.101, 0.099, 0.016), mass=0.2)
def c_clamp() -> tuple[Part, ...]:
    frame = rect(-0.04, -0.035, 0.045, 0.035).difference(rect(-0.028, -0.023, 0.046, 0.023))
    return (
        extrusion(frame, 0.012, 0.001, (220, 70, 30)),
        cylinder(0.0045, 0.07, (0.036, -0.025, 0.007), STEEL, axis=Y_AXIS, sections=12),
        cylinder(0.008, 0.004, (0.036, 0.012, 0.007), DARK_STEEL, axis=Y_AXIS),
        cylinder(0.004, 0.05, (0.036, -0.06, 0.007), STEEL, axis=X_AXIS, sections=12),
    )


@household_object("can opener", size=(0.144, 0.046, 0.03), mass=0.15)
def can_opener() -> tuple[Part, ...]:
    grips = tuple(
        box((0.1, 0.014, 0.012), (-0.03, s * 0.012, 0.006), (180, 30, 40), yaw=s * 0.08) for s in (-1, 1)
    )
    return (
        *grips,
        box((0.04, 0.036, 0.01), (0.035, 0.0, 0.005), STEEL),
        cylinder(0.014, 0.016, (0.05, 0.0, 0.012), DARK_STEEL),
        cylinder(0.004, 0.012, (0.05, 0.0, 0.024), STEEL, sections=12),
        box((0.012, 0.045, 0.006), (0.05, 0.0, 0.027), CHARCOAL),
    )


@household_object("magnifying glass", size=(0.152, 0.077, 0.018), mass=0.1)
def magnifying_glass() -> tuple[Part, ...]:
    return (
        torus(0.035, 0.004, (0.033, 0.0, 0.008), BLACK),
        cylinder(0.034, 0.003, (0.033, 0.0, 0.008), GLASS),
        _handle_rod(0.008, 0.075, -0.08, BLACK, 0.008),
        cylinder(0.009, 0.012, (-0.0, 0.0, 0.008), DARK_STEEL, axis=X_AXIS, sections=16),
    )


@household_object("red and black flashlight", size=(0.123, 0.038, 0.039), mass=0.15)
def red_and_black_flashlight() -> tuple[Part, ...]:
    z = 0.019
    return (
        _handle_rod(0.014, 0.085, -0.06, RED, z),
        cylinder(0.019, 0.03, (0.04, 0.0, z), BLACK, axis=X_AXIS),
        cylinder(0.016, 0.002, (0.0555, 0.0, z), GLASS, axis=X_AXIS),
        cylinder(0.015, 0.012, (-0.059, 0.0, z), BLACK, axis=X_AXIS),
        box((0.012, 0.008, 0.006), (-0.01, 0.0, z + 0.014), BLACK),
    )


@household_object("spatula with red head", size=(0.15, 0.055, 0.011), mass=0.06)
def spatula_with_red_head() -> tuple[Part, ...]:
    slots = tuple(box((0.04, 0.004, 0.001), (0.05, y, 0.0065), (150, 20, 20)) for y in (-0.012, 0.0, 0.012))
    return (
        box((0.06, 0.055, 0.006), (0.045, 0.0, 0.003), RED),
        *slots,
        box((0.09, 0.014, 0.01), (-0.03, 0.0, 0.005), BLACK),
        cylinder(0.003, 0.011, (-0.068, 0.0, 0.005), STEEL, sections=12),
    )


@household_object("honey dipper", size=(0.153, 0.032, 0.036), mass=0.04)
def honey_dipper() -> tuple[Part, ...]:
    z = 0.016
    grooves = tuple(cylinder(0.016, 0.005, (0.035 + 0.009 * i, 0.0, z), WOOD, axis=X_AXIS) for i in range(5))
    return (
        *grooves,
        cylinder(0.01, 0.05, (0.053, 0.0, z), DARK_WOOD, axis=X_AXIS),
        _handle_rod(0.005, 0.085, -0.065, WOOD, z),
        cone(0.006, 0.01, (-0.065, 0.0, z), WOOD, axis=(-1.0, 0.0, 0.0)),
    )
