"""Apparel and linen: fedoras (an oval brim and a pinched crown), a sandal, striped folded towels."""

from __future__ import annotations

from shapely import affinity
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from progport.tasks.assets.objects.parts import (
    BLACK,
    CHARCOAL,
    GREEN,
    RED,
    RGB,
    WHITE,
    X_AXIS,
    YELLOW,
    Part,
    extrusion,
    revolved,
    stripes,
    torus,
)
from progport.tasks.assets.objects.spec import household_object


def fedora(color: RGB, band: RGB) -> tuple[Part, ...]:
    """A hat with an upturned oval brim, a crown with a dented top and a ribbon band."""
    brim = [(0.0, 0.0), (0.066, 0.0), (0.07, 0.01), (0.067, 0.011), (0.062, 0.004), (0.0, 0.004)]
    crown = [(0.0, 0.0), (0.042, 0.0), (0.038, 0.06), (0.02, 0.07), (0.0, 0.062)]
    parts = (
        revolved(brim, (0.0, 0.0, 0.0), color),
        revolved(crown, (0.0, 0.0, 0.002), color),
        revolved([(0.0, 0.0), (0.0425, 0.0), (0.0415, 0.014), (0.0, 0.014)], (0.0, 0.0, 0.004), band),
    )
    for part in parts:
        part.mesh.apply_scale((1.0, 0.86, 1.0))
    return parts


@household_object("black fedora", size=(0.14, 0.12, 0.072), mass=0.1)
def black_fedora() -> tuple[Part, ...]:
    return fedora((30, 30, 32), (90, 90, 96))


@household_object("brown fedora", size=(0.14, 0.12, 0.072), mass=0.1)
def brown_fedora() -> tuple[Part, ...]:
    return fedora((130, 88, 52), (40, 28, 20))


@household_object("black sandal", size=(0.139, 0.062, 0.042), mass=0.15)
def black_sandal() -> tuple[Part, ...]:
    foot = unary_union([_ellipse(0.035, 0.034, 0.031), _ellipse(-0.04, 0.03, 0.026)]).convex_hull
    straps = []
    for x in (0.03, -0.02):
        strap = torus(0.027, 0.0035, (x, 0.0, 0.012), (45, 45, 50), axis=X_AXIS)
        strap.mesh.update_faces(strap.mesh.triangles_center[:, 2] > 0.014)
        strap.mesh.remove_unreferenced_vertices()
        straps.append(strap)
    return (
        extrusion(foot, 0.012, 0.0, BLACK),
        extrusion(foot.buffer(-0.004), 0.002, 0.012, CHARCOAL),
        *straps,
    )


def _ellipse(x: float, rx: float, ry: float) -> Polygon:
    """An ellipse centred at (``x``, 0) with semi-axes ``rx``, ``ry``."""
    return affinity.scale(Point(x, 0.0).buffer(1.0, 24), rx, ry, origin=(x, 0.0))


def folded_towel(colors: tuple[RGB, RGB]) -> tuple[Part, ...]:
    """A towel folded into a flat rectangle with stripes across it."""
    return stripes((0.12, 0.08, 0.03), (0.0, 0.0, 0.015), colors, 7)


@household_object("green and yellow striped towel", size=(0.12, 0.08, 0.03), mass=0.15)
def green_and_yellow_striped_towel() -> tuple[Part, ...]:
    return folded_towel((GREEN, YELLOW))


@household_object("red and white striped towel", size=(0.12, 0.08, 0.03), mass=0.15)
def red_and_white_striped_towel() -> tuple[Part, ...]:
    return folded_towel((RED, WHITE))
