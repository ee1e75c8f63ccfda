"""Towers-of-Hanoi assets: a stand with three pegs on a two-tone base and three rings that fit over them.

The base's -y half is lighter brown and its +y half darker brown (the "lighter/darker brown side" of
the instructions); pegs stand at local y = -spacing, 0, +spacing. A ring collides as a circle of
convex sectors that tile it without overlap, so its hole stays open for the peg (PyBullet would
fill a single concave mesh with its convex hull) and stacked rings push each other straight apart;
it is drawn as a smooth annulus mesh. Ring origins are the centres of their bottom faces.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from shapely.geometry import Polygon

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.polygon_mesh import extrude
from progport.tasks.assets.urdf import Contact, Link, Shape, write_link_urdf, write_obj
from progport.tasks.geometry import Pose, apply

LIGHTER_BROWN = (0.80, 0.66, 0.50, 1.0)
DARKER_BROWN = (0.42, 0.28, 0.18, 1.0)
PEG_RGBA = (0.60, 0.46, 0.34, 1.0)


@dataclass(frozen=True)
class StandSpec:
    """Base box (x depth, y length, thickness), peg spacing along y, peg radius and height above the base."""

    depth: float = 0.12
    length: float = 0.36
    thickness: float = 0.01
    peg_spacing: float = 0.12
    peg_radius: float = 0.005
    peg_height: float = 0.06

    def peg_offsets(self) -> np.ndarray:
        """(3, 3) peg feet (on the base's top) in the stand's frame: lighter side, middle, darker side."""
        return np.array([[0.0, k * self.peg_spacing, self.thickness] for k in (-1, 0, 1)])


@dataclass(frozen=True)
class RingSpec:
    """One ring: outer and inner radius, height, mass and the number of collision boxes around it."""

    outer: float
    inner: float = 0.015
    height: float = 0.015
    mass: float = 0.05
    segments: int = 12  # collision sectors around the ring
    friction: float = 0.5


RINGS: tuple[RingSpec, ...] = (RingSpec(outer=0.034), RingSpec(outer=0.042), RingSpec(outer=0.05))
"""Smallest first: ring 0 tops the initial tower."""


def stand_urdf(cache: AssetCache, spec: StandSpec) -> Path:
    """URDF of the fixed stand: two base halves of different browns and three cylindrical pegs."""
    params = {
        "d": spec.depth,
        "l": spec.length,
        "t": spec.thickness,
        "s": spec.peg_spacing,
        "r": spec.peg_radius,
        "h": spec.peg_height,
        "rgba": (LIGHTER_BROWN, DARKER_BROWN, PEG_RGBA),
    }

    def build(folder: Path) -> str:
        d, quarter, t = spec.depth, spec.length / 4, spec.thickness
        halves = tuple(
            Shape("box", (d, 2 * quarter, t), xyz=(0.0, sign * quarter, t / 2), rgba=rgba)
            for sign, rgba in ((-1, LIGHTER_BROWN), (1, DARKER_BROWN))
        )
        pegs = tuple(
            Shape(
                "cylinder",
                (spec.peg_radius, spec.peg_height),
                xyz=(float(x), float(y), float(z) + spec.peg_height / 2),
                rgba=PEG_RGBA,
            )
            for x, y, z in spec.peg_offsets()
        )
        return write_link_urdf(folder, "hanoi_stand", Link(shapes=halves + pegs, mass=0.0))

    return cache.get("hanoi-stand", params, build)


def ring_urdf(cache: AssetCache, spec: RingSpec) -> Path:
    """URDF of one ring (white; the task colours it): annulus mesh to draw, a circle of sectors to collide."""
    params = {
        "R": spec.outer,
        "r": spec.inner,
        "h": spec.height,
        "m": spec.mass,
        "n": spec.segments,
        "mu": spec.friction,
        "collision": "sectors",
        "v": 2,
    }

    def build(folder: Path) -> str:
        mesh = trimesh.creation.annulus(spec.inner, spec.outer, spec.height, sections=64)
        mesh.apply_translation((0.0, 0.0, spec.height / 2))
        write_obj(folder / "ring.obj", [mesh], digits=8, normal_digits=None, named=False)
        extent = (2 * spec.outer, 2 * spec.outer, spec.height)
        visual = Shape("mesh", (1.0, 1.0, 1.0), mesh="ring.obj", extent=extent, collision=False)
        write_obj(folder / "ring_collision.obj", [extrude(p, spec.height) for p in ring_sectors(spec)])
        collision = Shape("mesh", (1.0, 1.0, 1.0), mesh="ring_collision.obj", extent=extent, visual=False)
        link = Link(
            shapes=(visual, collision), mass=spec.mass, contact=Contact(lateral_friction=spec.friction)
        )
        return write_link_urdf(folder, "hanoi_ring", link)

    return cache.get("hanoi-ring", params, build)


def ring_sectors(spec: RingSpec) -> list[Polygon]:
    """The ring's outline cut into ``segments`` convex quadrilaterals (vertices on both circles)."""
    angles = np.linspace(0.0, 2 * math.pi, spec.segments + 1)
    return [
        Polygon(
            [
                (spec.inner * math.cos(a), spec.inner * math.sin(a)),
                (spec.outer * math.cos(a), spec.outer * math.sin(a)),
                (spec.outer * math.cos(b), spec.outer * math.sin(b)),
                (spec.inner * math.cos(b), spec.inner * math.sin(b)),
            ]
        )
        for a, b in itertools.pairwise(angles)
    ]


def tower_bottoms(base_z: float, gap: float = 0.001) -> list[float]:
    """Bottom heights of ``RINGS`` stacked on a peg whose foot is at ``base_z`` (largest lowest).

    Each level starts ``gap`` higher than touching, so contact margins do not make the tower jump.
    """
    return [base_z + sum(r.height + gap for r in RINGS[i + 1 :]) + gap for i in range(len(RINGS))]


def peg_points(spec: StandSpec, stand_pose: Pose) -> np.ndarray:
    """(3, 3) world points of the peg feet (on the base's top), lighter side first."""
    return apply(stand_pose, spec.peg_offsets())
