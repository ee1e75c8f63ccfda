"""Toys: a school bus and a wooden-style train on wheels, and a ball puzzle of coloured segments."""

from __future__ import annotations

import numpy as np
import trimesh

from progport.tasks.assets.objects.parts import (
    BLACK,
    BLUE,
    GREEN,
    ORANGE,
    RED,
    RGB,
    Y_AXIS,
    YELLOW,
    Part,
    box,
    cone,
    cylinder,
)
from progport.tasks.assets.objects.spec import household_object


def wheels(xs: tuple[float, ...], half_track: float, radius: float, color: RGB) -> tuple[Part, ...]:
    """Pairs of wheels (axles along y) touching the table at x in ``xs``."""
    return tuple(
        cylinder(radius, 0.008, (x, s * half_track, radius), color, axis=Y_AXIS, sections=20)
        for x in xs
        for s in (-1, 1)
    )


@household_object("toy school bus", size=(0.136, 0.052, 0.058), mass=0.15)
def toy_school_bus() -> tuple[Part, ...]:
    bus_yellow = (250, 185, 20)
    return (
        box((0.11, 0.05, 0.048), (-0.0125, 0.0, 0.032), bus_yellow),
        box((0.025, 0.05, 0.026), (0.055, 0.0, 0.021), bus_yellow),
        *(box((0.085, 0.001, 0.012), (-0.01, s * 0.025, 0.042), (30, 34, 44)) for s in (-1, 1)),
        box((0.001, 0.044, 0.014), (0.043, 0.0, 0.044), (30, 34, 44)),
        *(box((0.11, 0.003, 0.002), (-0.0125, s * 0.024, 0.0565), BLACK) for s in (-1, 1)),
        *(box((0.004, 0.004, 0.002), (x, s * 0.019, 0.0565), RED) for x in (-0.065, 0.038) for s in (-1, 1)),
        box((0.003, 0.052, 0.006), (0.0675, 0.0, 0.011), BLACK),
        *wheels((-0.045, 0.045), 0.022, 0.01, BLACK),
    )


@household_object("toy train", size=(0.127, 0.054, 0.07), mass=0.15)
def toy_train() -> tuple[Part, ...]:
    return (
        box((0.11, 0.04, 0.012), (0.0, 0.0, 0.016), RED),
        cylinder(0.017, 0.065, (0.02, 0.0, 0.039), GREEN, axis=(1.0, 0.0, 0.0)),
        box((0.035, 0.044, 0.04), (-0.035, 0.0, 0.042), BLUE),
        box((0.045, 0.05, 0.005), (-0.035, 0.0, 0.0645), RED),
        cylinder(0.007, 0.02, (0.04, 0.0, 0.06), BLACK, sections=16),
        cone(0.012, 0.014, (0.056, 0.0, 0.012), YELLOW, axis=(1.0, 0.0, -0.3)),
        *wheels((-0.04, 0.0, 0.04), 0.023, 0.0085, YELLOW),
    )


@household_object("ball puzzle", size=(0.08, 0.079, 0.079), mass=0.1)
def ball_puzzle() -> tuple[Part, ...]:
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    sphere.apply_translation((0.0, 0.0, 0.04))
    centres = sphere.triangles_center - (0.0, 0.0, 0.04)
    sector = (np.floor((np.arctan2(centres[:, 1], centres[:, 0]) + np.pi) / (np.pi / 3)).astype(int)) % 6
    band = centres[:, 2] > 0.0
    colors: tuple[RGB, ...] = (RED, YELLOW, BLUE, GREEN, ORANGE, (140, 70, 170))
    parts = []
    for i in range(6):
        for top in (False, True):
            faces = np.flatnonzero((sector == i) & (band == top))
            piece = sphere.submesh([faces], append=True)
            parts.append(Part(piece, colors[(i + 3 * top) % 6]))
    return tuple(parts)
