"""Electronics and gadgets: an alarm clock lying face up, a tablet, a hard drive, a game cartridge, a mouse."""

from __future__ import annotations

import numpy as np

from progport.tasks.assets.objects.parts import (
    BLACK,
    CHARCOAL,
    DARK_STEEL,
    GREEN,
    RED,
    STEEL,
    WHITE,
    X_AXIS,
    Part,
    box,
    cylinder,
    ellipsoid,
)
from progport.tasks.assets.objects.spec import household_object


@household_object("alarm clock", size=(0.102, 0.082, 0.038), mass=0.2)
def alarm_clock() -> tuple[Part, ...]:
    z = 0.035
    marks = tuple(
        box((0.006, 0.002, 0.001), (0.028 * np.cos(a), 0.028 * np.sin(a), z + 0.0015), BLACK, yaw=float(a))
        for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    )
    return (
        cylinder(0.04, z, (0.0, 0.0, z / 2), RED),
        cylinder(0.034, 0.002, (0.0, 0.0, z), WHITE),
        *marks,
        box((0.018, 0.003, 0.001), (0.008, 0.0, z + 0.0018), BLACK),
        box((0.003, 0.024, 0.001), (0.0, -0.011, z + 0.0022), BLACK),
        *(ellipsoid((0.01, 0.016, 0.016), (0.042, s * 0.025, 0.018), STEEL) for s in (-1, 1)),
        box((0.014, 0.006, 0.006), (0.047, 0.0, 0.018), DARK_STEEL),
        *(cylinder(0.005, 0.01, (-0.043, s * 0.022, 0.008), RED, axis=X_AXIS, sections=12) for s in (-1, 1)),
    )


@household_object("tablet", size=(0.14, 0.1, 0.008), mass=0.3)
def tablet() -> tuple[Part, ...]:
    return (
        box((0.14, 0.1, 0.007), (0.0, 0.0, 0.0035), (60, 60, 66)),
        box((0.122, 0.086, 0.001), (0.0, 0.0, 0.0075), (18, 26, 44)),
        cylinder(0.0015, 0.001, (-0.066, 0.0, 0.0075), BLACK, sections=12),
    )


@household_object("hard drive", size=(0.12, 0.08, 0.021), mass=0.3)
def hard_drive() -> tuple[Part, ...]:
    text = tuple(box((0.03, 0.002, 0.0012), (-0.02, 0.012 - 0.007 * i, 0.0205), BLACK) for i in range(4))
    return (
        box((0.12, 0.08, 0.018), (0.0, 0.0, 0.009), (44, 110, 60)),
        box((0.118, 0.078, 0.002), (0.0, 0.0, 0.019), STEEL),
        cylinder(0.028, 0.001, (0.025, 0.0, 0.0205), (195, 198, 204)),
        box((0.05, 0.045, 0.001), (-0.02, 0.0, 0.0202), WHITE),
        *text,
        box((0.006, 0.05, 0.008), (-0.0565, 0.0, 0.006), BLACK),
    )


@household_object("nintendo cartridge", size=(0.101, 0.075, 0.019), mass=0.05)
def nintendo_cartridge() -> tuple[Part, ...]:
    ridges = tuple(
        box((0.002, 0.06, 0.001), (-0.044 + 0.004 * i, 0.0, 0.0185), (100, 100, 106)) for i in range(4)
    )
    return (
        box((0.1, 0.075, 0.018), (0.0, 0.0, 0.009), (128, 128, 134)),
        box((0.055, 0.05, 0.001), (0.012, 0.0, 0.0185), (240, 190, 40)),
        box((0.035, 0.03, 0.0012), (0.012, 0.0, 0.0188), (40, 80, 200)),
        box((0.01, 0.05, 0.001), (0.046, 0.0, 0.0185), RED),
        *ridges,
    )


@household_object("white razer mouse", size=(0.12, 0.064, 0.039), mass=0.1)
def white_razer_mouse() -> tuple[Part, ...]:
    shell = ellipsoid((0.06, 0.032, 0.034), (0.0, 0.0, 0.0), WHITE, subdivisions=3)
    shell.mesh.update_faces(shell.mesh.triangles_center[:, 2] > 0.0)
    shell.mesh.remove_unreferenced_vertices()
    base = cylinder(0.031, 0.002, (0.0, 0.0, 0.001), CHARCOAL)
    base.mesh.apply_scale((1.9, 1.0, 1.0))
    return (
        shell,
        base,
        box((0.05, 0.0015, 0.004), (0.034, 0.0, 0.026), (200, 200, 200), pitch=0.45),
        cylinder(0.006, 0.004, (0.034, 0.0, 0.027), CHARCOAL, axis=(0.0, 1.0, 0.0), sections=16),
        cylinder(0.006, 0.002, (-0.02, 0.0, 0.031), GREEN, axis=(-0.3, 0.0, 1.0), sections=16),
    )
