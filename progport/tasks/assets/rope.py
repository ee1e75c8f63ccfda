"""Align-rope assets: a rope of beads tied by ball-joint constraints and a 3-sided square outline.

As in Ravens, each bead is its own rigid body and neighbours are tied at their midpoints, so the
rope bends freely but keeps its length. Beads collide as spheres with rolling friction (Ravens uses
cubes, but a tilted cube levers its neighbour's joint into the table, and the rope then jumps).
The square is three flat bars without collision; its open side is local +x, so with a small yaw it
faces the front of the table (world +x) and "front left tip" etc. agree with world geometry.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Contact, Link, Shape, write_link_urdf
from progport.tasks.geometry import Pose, apply

ROPE_RGBA = (0.84, 0.66, 0.44, 1.0)  # hemp; deliberately none of the benchmark's colour words
SQUARE_RGBA = (0.92, 0.92, 0.9, 1.0)


@dataclass(frozen=True)
class RopeSpec:
    """Geometry and physics of the rope: ``n_beads`` beads ``spacing`` apart (centre to centre)."""

    n_beads: int = 20
    bead_size: float = 0.01  # diameter of the collision sphere
    visual_radius: float = 0.0075  # spheres overlap slightly so the rope looks continuous
    spacing: float = 0.2828 / 20
    mass: float = 0.1
    friction: float = 0.5
    rolling_friction: float = 0.001
    max_force: float = 100.0

    @property
    def length(self) -> float:
        """Distance between the end beads' centres when the rope is straight."""
        return self.spacing * (self.n_beads - 1)


@dataclass(frozen=True)
class SquareSpec:
    """The 3-sided outline: side length between its corner points, bar width and bar height."""

    side: float = 0.2828
    bar_width: float = 0.006
    bar_height: float = 0.001


# Named points of the outline in units of its side, local frame: open side +x ("front"), left -y.
SQUARE_POINTS: dict[str, tuple[float, float]] = {
    "front left tip": (0.5, -0.5),
    "front right tip": (0.5, 0.5),
    "back left corner": (-0.5, -0.5),
    "back right corner": (-0.5, 0.5),
}


def bead_urdf(cache: AssetCache, spec: RopeSpec) -> Path:
    """URDF of one bead (white; the task colours it)."""
    params = {
        "e": spec.bead_size,
        "r": spec.visual_radius,
        "m": spec.mass,
        "mu": spec.friction,
        "roll": spec.rolling_friction,
    }

    def build(folder: Path) -> str:
        e = spec.bead_size
        link = Link(
            shapes=(
                Shape("sphere", (spec.visual_radius,), collision=False),
                Shape("sphere", (e / 2,), visual=False),
            ),
            mass=spec.mass,
            contact=Contact(
                lateral_friction=spec.friction,
                rolling_friction=spec.rolling_friction,
                spinning_friction=spec.rolling_friction,
            ),
        )
        return write_link_urdf(folder, "bead", link)

    return cache.get("rope-bead", params, build)


def square_urdf(cache: AssetCache, spec: SquareSpec) -> Path:
    """URDF of the outline: flat bars along its left, right and back sides, visual only.

    Without collision, beads aligned along a side lie flat on the table over the bar.
    """
    params = {"s": spec.side, "w": spec.bar_width, "h": spec.bar_height}

    def build(folder: Path) -> str:
        s, w, h = spec.side, spec.bar_width, spec.bar_height
        bars = (  # centre (x, y) and extents (x, y)
            ((0.0, -s / 2), (s, w)),  # left side, tip to corner
            ((0.0, s / 2), (s, w)),  # right side
            ((-s / 2, 0.0), (w, s + w)),  # back side, overlapping both corners
        )
        shapes = tuple(
            Shape("box", (sx, sy, h), xyz=(x, y, h / 2), collision=False) for (x, y), (sx, sy) in bars
        )
        return write_link_urdf(folder, "square_outline", Link(shapes=shapes, mass=0.0))

    return cache.get("rope-square", params, build)


def square_point(spec: SquareSpec, pose: Pose, name: str) -> np.ndarray:
    """World (x, y) of a named tip or corner (a key of ``SQUARE_POINTS``) of the outline at ``pose``."""
    lx, ly = SQUARE_POINTS[name]
    return apply(pose, [[lx * spec.side, ly * spec.side, 0.0]])[0, :2]


def bead_targets(start: np.ndarray, end: np.ndarray, n_beads: int) -> np.ndarray:
    """(n, 2) evenly spaced bead targets from ``start`` to ``end``: bead i at (i + 1/2) / n of the way.

    With ``spacing = side / n`` the straight rope exactly spans them (as in Ravens' align-rope).
    """
    frac = (np.arange(n_beads) + 0.5) / n_beads
    return np.asarray(start, dtype=np.float64) + frac[:, None] * (np.asarray(end) - np.asarray(start))


def tie_beads(client: Any, beads: Sequence[int], spec: RopeSpec) -> list[int]:
    """Tie consecutive beads with ball joints at their current midpoints; returns the constraint ids."""
    constraints = []
    for a, b in itertools.pairwise(beads):
        pa, qa = client.getBasePositionAndOrientation(a)
        pb_, qb = client.getBasePositionAndOrientation(b)
        mid = 0.5 * (np.asarray(pa) + np.asarray(pb_))
        ia, ib = client.invertTransform(pa, qa), client.invertTransform(pb_, qb)
        in_a = client.multiplyTransforms(ia[0], ia[1], mid.tolist(), (0, 0, 0, 1))[0]
        in_b = client.multiplyTransforms(ib[0], ib[1], mid.tolist(), (0, 0, 0, 1))[0]
        cid = client.createConstraint(a, -1, b, -1, client.JOINT_POINT2POINT, (0, 0, 0), in_a, in_b)
        client.changeConstraint(cid, maxForce=spec.max_force)
        constraints.append(int(cid))
    return constraints


def rope_curve(rng: np.random.Generator, spec: RopeSpec, max_turn: float = 0.8) -> np.ndarray:
    """A random smooth planar rope shape: (n, 2) points ``spacing`` apart, centred on the origin.

    Headings follow a smoothed random walk of at most ``max_turn`` radians per bead; shapes where
    two beads that are not neighbours come closer than 1.5 bead sizes are drawn again.
    """
    apart = ~np.eye(spec.n_beads, k=0, dtype=bool) & ~np.eye(spec.n_beads, k=1, dtype=bool)
    apart &= apart.T
    while True:
        turns = np.convolve(
            rng.uniform(-max_turn, max_turn, size=spec.n_beads - 1), np.ones(3) / 3, mode="same"
        )
        heading = rng.uniform(-math.pi, math.pi) + np.cumsum(turns)
        steps = spec.spacing * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        points = np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])
        gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)
        if gaps[apart].min() >= 1.5 * spec.bead_size:
            return np.asarray(points - points.mean(axis=0))
