"""Coloured mesh parts and the primitive helpers the household-object builders compose.

A builder returns a tuple of ``Part`` (a trimesh mesh in metres plus one RGB colour); the writer merges
them into one textured OBJ. Every helper places its part by the centre ``at`` (x, y, z) so builders read
like a parts list: length along x, width along y, height along z, table at z = 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import trimesh
from shapely.geometry import Polygon

RGB = tuple[int, int, int]
Vec3 = tuple[float, float, float]

# Material colours shared by the builders (0-255 RGB).
WOOD: Final[RGB] = (176, 126, 80)
DARK_WOOD: Final[RGB] = (120, 80, 48)
STEEL: Final[RGB] = (172, 176, 182)
DARK_STEEL: Final[RGB] = (100, 104, 110)
BLACK: Final[RGB] = (28, 28, 30)
CHARCOAL: Final[RGB] = (58, 58, 62)
WHITE: Final[RGB] = (245, 245, 242)
PORCELAIN: Final[RGB] = (236, 234, 226)
GLASS: Final[RGB] = (170, 210, 230)
RED: Final[RGB] = (214, 40, 40)
YELLOW: Final[RGB] = (245, 200, 30)
GREEN: Final[RGB] = (60, 160, 70)
BLUE: Final[RGB] = (40, 90, 190)
ORANGE: Final[RGB] = (240, 130, 30)
BROWN: Final[RGB] = (120, 78, 45)
TAN: Final[RGB] = (200, 160, 110)
SKIN: Final[RGB] = (245, 200, 160)
PINK: Final[RGB] = (240, 150, 190)
GOLD: Final[RGB] = (220, 180, 60)
CARDBOARD: Final[RGB] = (196, 160, 112)

X_AXIS: Final[Vec3] = (1.0, 0.0, 0.0)
Y_AXIS: Final[Vec3] = (0.0, 1.0, 0.0)
Z_AXIS: Final[Vec3] = (0.0, 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class Part:
    """One coloured piece of an object: a triangle mesh (metres, object frame) and its RGB colour."""

    mesh: trimesh.Trimesh
    color: RGB


def _placed(mesh: trimesh.Trimesh, at: Sequence[float], axis: Sequence[float] = Z_AXIS) -> trimesh.Trimesh:
    """Rotate ``mesh`` so its +z points along ``axis``, then move its origin to ``at``."""
    direction = np.asarray(axis, dtype=np.float64)
    direction /= np.linalg.norm(direction)
    if not np.allclose(direction, (0.0, 0.0, 1.0)):
        mesh.apply_transform(trimesh.geometry.align_vectors((0.0, 0.0, 1.0), direction))
    mesh.apply_translation(np.asarray(at, dtype=np.float64))
    return mesh


def box(size: Vec3, at: Sequence[float], color: RGB, yaw: float = 0.0, pitch: float = 0.0) -> Part:
    """A box of ``size`` (x, y, z) centred at ``at``, tilted by ``pitch`` about y, then turned by ``yaw`` about z."""
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_transform(trimesh.transformations.euler_matrix(0.0, pitch, yaw, axes="sxyz"))
    return Part(_placed(mesh, at), color)


def cylinder(
    radius: float,
    length: float,
    at: Sequence[float],
    color: RGB,
    axis: Sequence[float] = Z_AXIS,
    sections: int = 32,
) -> Part:
    """A cylinder centred at ``at`` whose axis points along ``axis`` (fewer sections give a prism)."""
    return Part(_placed(trimesh.creation.cylinder(radius, length, sections=sections), at, axis), color)


def ellipsoid(radii: Vec3, at: Sequence[float], color: RGB, subdivisions: int = 2) -> Part:
    """An axis-aligned ellipsoid with semi-axes ``radii`` centred at ``at``."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh.apply_scale(np.asarray(radii, dtype=np.float64))
    return Part(_placed(mesh, at), color)


def cone(
    radius: float, height: float, base: Sequence[float], color: RGB, axis: Sequence[float] = Z_AXIS
) -> Part:
    """A cone whose base disc is centred at ``base`` and whose tip points along ``axis``."""
    return Part(_placed(trimesh.creation.cone(radius, height, sections=24), base, axis), color)


def revolved(
    profile: Sequence[tuple[float, float]], at: Sequence[float], color: RGB, sections: int = 40
) -> Part:
    """A solid of revolution about the vertical axis through ``at`` from a closed (radius, z) outline."""
    mesh = trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=sections)
    if mesh.volume < 0:  # a clockwise outline gives inward normals
        mesh.invert()
    return Part(_placed(mesh, at), color)


def ring(
    r_in: float, r_out: float, height: float, at: Sequence[float], color: RGB, axis: Sequence[float] = Z_AXIS
) -> Part:
    """A flat annulus (a tube of wall ``r_out - r_in``) centred at ``at`` around ``axis``."""
    return Part(_placed(trimesh.creation.annulus(r_in, r_out, height, sections=40), at, axis), color)


def torus(
    major: float, minor: float, at: Sequence[float], color: RGB, axis: Sequence[float] = Z_AXIS
) -> Part:
    """A torus of centre-line radius ``major`` and tube radius ``minor`` around ``axis``."""
    mesh = trimesh.creation.torus(major, minor, major_sections=32, minor_sections=12)
    return Part(_placed(mesh, at, axis), color)


def extrusion(outline: Sequence[tuple[float, float]] | Polygon, height: float, z0: float, color: RGB) -> Part:
    """A vertical prism over a 2-D ``outline`` (x, y points or a shapely polygon) from ``z0`` to ``z0 + height``."""
    polygon = outline if isinstance(outline, Polygon) else Polygon(outline)
    mesh = trimesh.creation.extrude_polygon(polygon, height)
    mesh.apply_translation((0.0, 0.0, z0))
    return Part(mesh, color)


def stripes(size: Vec3, at: Sequence[float], colors: Sequence[RGB], count: int) -> tuple[Part, ...]:
    """A box of ``size`` cut into ``count`` equal slabs along x, coloured in turn from ``colors``."""
    width = size[0] / count
    x0 = at[0] - size[0] / 2 + width / 2
    return tuple(
        box((width, size[1], size[2]), (x0 + i * width, at[1], at[2]), colors[i % len(colors)])
        for i in range(count)
    )


def legs(
    xs: Sequence[float], half_width: float, height: float, radius: float, color: RGB
) -> tuple[Part, ...]:
    """Vertical legs of ``height`` standing on the table at x in ``xs`` and y = +-``half_width`` (figurines)."""
    return tuple(
        cylinder(radius, height, (x, side * half_width, height / 2), color, sections=12)
        for x in xs
        for side in (-1.0, 1.0)
    )
