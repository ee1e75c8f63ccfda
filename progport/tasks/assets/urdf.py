"""Generic URDF writing: single-link bodies made of boxes, cylinders, spheres and meshes.

Every generated asset goes through ``link_urdf``, so inertia, friction and colours are written the same
way everywhere. Shapes are described by frozen ``Shape`` records; sizes are full extents in metres.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import quoteattr

import numpy as np

from progport.errors import ConfigError

ShapeKind = Literal["box", "cylinder", "sphere", "mesh"]
RGBA = tuple[float, float, float, float]
WHITE: RGBA = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Shape:
    """One geometry of a link.

    ``size``: box (x, y, z) extents; cylinder (radius, length) along z; sphere (radius,);
    mesh: scale (sx, sy, sz) of the file ``mesh`` (relative to the URDF's folder).
    ``extent``: for meshes, the scaled bounding-box extents (used for the link's inertia).
    """

    kind: ShapeKind
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: RGBA = WHITE
    mesh: str | None = None
    extent: tuple[float, float, float] | None = None
    visual: bool = True
    collision: bool = True

    def __post_init__(self) -> None:
        expected = {"box": 3, "cylinder": 2, "sphere": 1, "mesh": 3}[self.kind]
        if len(self.size) != expected:
            raise ConfigError(f"{self.kind} shape needs {expected} size values, got {self.size}")
        if any(s <= 0 for s in self.size):
            raise ConfigError(f"{self.kind} shape has a non-positive size {self.size}")
        if self.kind == "mesh" and not self.mesh:
            raise ConfigError("mesh shape needs a mesh file name")

    def bounds(self) -> np.ndarray:
        """Axis-aligned (2, 3) bounds in the link frame, ignoring rotation beyond 90-degree turns."""
        if self.kind == "box":
            half = np.asarray(self.size) / 2
        elif self.kind == "cylinder":
            half = np.array([self.size[0], self.size[0], self.size[1] / 2])
        elif self.kind == "sphere":
            half = np.full(3, self.size[0])
        else:
            half = np.asarray(self.extent or (0.05, 0.05, 0.05)) / 2
        rot = _rpy_matrix(self.rpy)
        half = np.abs(rot) @ half
        centre = np.asarray(self.xyz)
        return np.stack([centre - half, centre + half])

    def geometry_xml(self) -> str:
        """The URDF ``<geometry>`` child element of this shape."""
        if self.kind == "box":
            return f'<box size="{_fmt(self.size)}"/>'
        if self.kind == "cylinder":
            return f'<cylinder radius="{self.size[0]:.6g}" length="{self.size[1]:.6g}"/>'
        if self.kind == "sphere":
            return f'<sphere radius="{self.size[0]:.6g}"/>'
        return f'<mesh filename={quoteattr(str(self.mesh))} scale="{_fmt(self.size)}"/>'


@dataclass(frozen=True)
class Contact:
    """Contact parameters of a link (PyBullet reads them from the URDF ``<contact>`` tag)."""

    lateral_friction: float = 0.5
    rolling_friction: float = 0.0001
    spinning_friction: float = 0.0001
    restitution: float = 0.0


@dataclass(frozen=True)
class Link:
    """A rigid link: its shapes, mass (0 = static when loaded without a fixed base) and contact."""

    shapes: tuple[Shape, ...]
    mass: float = 0.1
    contact: Contact = field(default_factory=Contact)

    def bounds(self) -> np.ndarray:
        """Axis-aligned (2, 3) bounds of all shapes in the link frame (zeros if none)."""
        if not self.shapes:
            return np.zeros((2, 3))
        boxes = np.stack([s.bounds() for s in self.shapes])
        return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])


def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return np.asarray(rz @ ry @ rx)


def inertia_of(link: Link) -> tuple[float, float, float]:
    """Diagonal inertia of a solid box spanning the link's bounds (a fair approximation for props)."""
    ext = link.bounds()[1] - link.bounds()[0]
    m = max(link.mass, 1e-6)
    ixx = m / 12 * (ext[1] ** 2 + ext[2] ** 2)
    iyy = m / 12 * (ext[0] ** 2 + ext[2] ** 2)
    izz = m / 12 * (ext[0] ** 2 + ext[1] ** 2)
    return (max(ixx, 1e-7), max(iyy, 1e-7), max(izz, 1e-7))


def link_xml(name: str, link: Link) -> str:
    """The ``<link>`` element of ``link`` named ``name`` (inertial frame at the link origin)."""
    ixx, iyy, izz = inertia_of(link)
    c = link.contact
    parts = [
        f"  <link name={quoteattr(name)}>",
        "    <contact>",
        f'      <lateral_friction value="{c.lateral_friction:.6g}"/>',
        f'      <rolling_friction value="{c.rolling_friction:.6g}"/>',
        f'      <spinning_friction value="{c.spinning_friction:.6g}"/>',
        f'      <restitution value="{c.restitution:.6g}"/>',
        "    </contact>",
        "    <inertial>",
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <mass value="{link.mass:.6g}"/>',
        f'      <inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>',
        "    </inertial>",
    ]
    for i, shape in enumerate(link.shapes):
        origin = f'<origin xyz="{_fmt(shape.xyz)}" rpy="{_fmt(shape.rpy)}"/>'
        if shape.visual:
            parts += [
                "    <visual>",
                f"      {origin}",
                f"      <geometry>{shape.geometry_xml()}</geometry>",
                f'      <material name="m{i}"><color rgba="{_fmt(shape.rgba)}"/></material>',
                "    </visual>",
            ]
        if shape.collision:
            parts += [
                "    <collision>",
                f"      {origin}",
                f"      <geometry>{shape.geometry_xml()}</geometry>",
                "    </collision>",
            ]
    parts.append("  </link>")
    return "\n".join(parts)


def link_urdf(name: str, link: Link) -> str:
    """URDF text of a one-link robot ``name``."""
    if not link.shapes:
        raise ConfigError(f"asset {name!r} has no shapes")
    return f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>\n{link_xml("base", link)}\n</robot>\n'


def write_link_urdf(folder: str | os.PathLike[str], name: str, link: Link) -> str:
    """Write ``<folder>/<name>.urdf`` for ``link``; returns the file name (for ``AssetCache.get``)."""
    filename = f"{name}.urdf"
    Path(folder, filename).write_text(link_urdf(name, link))
    return filename
