"""Writes a household object as URDF: one textured visual OBJ (a colour palette PNG) and a convex-hull collider.

The parts are merged into one mesh whose faces sample their part's palette cell, so PyBullet's renderer
shows every part in its colour from a single visual shape. The object frame is the centre of the
bounding box and the centre of mass is put there too (PyBullet reports base poses at the centre of
mass, so this keeps body poses equal to URDF frames); the collider's base is flattened so round parts
(handles, tubes) rest without rolling, and the whole object is first tilted onto its nearest stable face.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from progport.errors import ConfigError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.objects import object_spec
from progport.tasks.assets.objects.parts import RGB, Part
from progport.tasks.assets.urdf import (
    Contact,
    Link,
    ObjTexture,
    Shape,
    link_urdf,
    mesh_inertia,
    write_mtl,
    write_obj,
)

OBJECT_VERSION = 3  # bump when the meshes or the URDF layout change (sizes are part of the key too)
CELL = 4  # palette cell size in texture pixels
FLAT_BASE = 0.003  # hull vertices this close to the lowest point are pressed onto it (m)
LATERAL_FRICTION = 0.5
ROLLING_FRICTION = 0.002
SPINNING_FRICTION = 0.002


def object_urdf(name: str, cache: AssetCache | None = None) -> Path:
    """Path of the cached URDF of household object ``name`` at its natural size, built on first use.

    Load it with PyBullet's ``globalScaling`` (``Scene.add(scale=...)``) to resize it.
    """
    spec = object_spec(name)
    cache = cache or AssetCache()
    params = {"name": spec.name, "size": spec.size, "mass": spec.mass, "v": OBJECT_VERSION}
    return cache.get("household-object", params, lambda folder: write_parts(spec.build(), folder, spec.mass))


def merged(parts: Sequence[Part]) -> tuple[trimesh.Trimesh, np.ndarray]:
    """All parts in one mesh re-centred on its bounding box, and each face's palette index."""
    mesh = trimesh.util.concatenate([part.mesh for part in parts])
    if not isinstance(mesh, trimesh.Trimesh):
        raise ConfigError(f"an object builder returned {len(parts)} parts that do not form one mesh")
    palette = _palette(parts)
    face_cell = np.concatenate([np.full(len(part.mesh.faces), palette.index(part.color)) for part in parts])
    level(mesh)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh, face_cell


def level(mesh: trimesh.Trimesh) -> None:
    """Tilt ``mesh`` in place onto the stable resting face of its convex hull nearest to its built pose.

    Builders lay parts out by eye (a dipper's handle end floats, a screwdriver's tip too); this turns
    the object the few degrees physics would, so it rests in the pose it was built in.
    """
    hull = trimesh.convex.convex_hull(mesh.vertices)
    transforms, _ = trimesh.poses.compute_stable_poses(hull, center_mass=mesh.bounds.mean(axis=0))
    down = np.array([0.0, 0.0, -1.0])
    normals = [t[:3, :3].T @ down for t in transforms]
    best = max(normals, key=lambda n: float(n @ down))
    axis = np.cross(best, down)
    if np.linalg.norm(axis) > 1e-9:  # the smallest rotation taking ``best`` onto ``down`` (no yaw)
        angle = float(np.arccos(np.clip(best @ down, -1.0, 1.0)))
        mesh.apply_transform(trimesh.transformations.rotation_matrix(angle, axis))


def _palette(parts: Sequence[Part]) -> list[RGB]:
    colors: list[RGB] = []
    for part in parts:
        if part.color not in colors:
            colors.append(part.color)
    return colors


def write_parts(parts: Sequence[Part], folder: Path, mass: float) -> str:
    """Write ``visual.obj``/``.mtl``/``.png``, ``collision.obj`` and ``object.urdf`` into ``folder``."""
    mesh, face_cell = merged(parts)
    palette = _palette(parts)
    texture = np.zeros((CELL, CELL * len(palette), 3), dtype=np.uint8)
    for i, color in enumerate(palette):
        texture[:, i * CELL : (i + 1) * CELL] = color
    Image.fromarray(texture).save(folder / "visual.png")
    write_mtl(folder / "visual.mtl", "palette", "visual.png")
    # One UV per palette cell and one flat normal per face (crisp part boundaries).
    cells = tuple(((i + 0.5) / len(palette), 0.5) for i in range(len(palette)))
    uv_map = ObjTexture("visual.mtl", "palette", cells, face_cell)
    write_obj(folder / "visual.obj", [mesh], digits=5, normal_digits=4, named=False, texture=uv_map)
    hull = collision_hull(mesh.vertices)
    write_obj(folder / "collision.obj", [hull], digits=8, normal_digits=None, named=False)
    (folder / "object.urdf").write_text(_urdf(mesh, hull, mass))
    return "object.urdf"


def collision_hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of ``points`` with the vertices near the bottom pressed flat onto the lowest level."""
    pts = np.array(points, dtype=np.float64)
    low = pts[:, 2].min()
    pts[pts[:, 2] < low + FLAT_BASE, 2] = low
    return trimesh.convex.convex_hull(pts)


def _urdf(mesh: trimesh.Trimesh, hull: trimesh.Trimesh, mass: float) -> str:
    """URDF of one rigid link: the textured visual (its MTL's colours), the hull colliding and weighing.

    The inertia is that of a uniform solid filling the hull, about the link origin (the COM is put there).
    """
    unit = (1.0, 1.0, 1.0)
    visual = Shape("mesh", unit, rgba=None, mesh="visual.obj", extent=tuple(mesh.extents), collision=False)
    collider = Shape("mesh", unit, mesh="collision.obj", extent=tuple(hull.extents), visual=False)
    contact = Contact(LATERAL_FRICTION, ROLLING_FRICTION, SPINNING_FRICTION, restitution=None)
    link = Link(shapes=(visual, collider), mass=mass, contact=contact, inertia=mesh_inertia(hull, mass))
    return link_urdf("household_object", link, link_name="base_link")
