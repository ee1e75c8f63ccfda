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
from progport.tasks.assets.objects.parts import RGB, Part
from progport.tasks.assets.objects.spec import object_spec

OBJECT_VERSION = 2  # bump when the meshes or the URDF layout change (sizes are part of the key too)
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
    (folder / "visual.mtl").write_text("newmtl palette\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd visual.png\n")
    (folder / "visual.obj").write_text(_visual_obj(mesh, face_cell, len(palette)))
    hull = collision_hull(mesh.vertices)
    hull.export(folder / "collision.obj", file_type="obj", include_normals=False, include_texture=False)
    (folder / "object.urdf").write_text(_urdf(hull, mass))
    return "object.urdf"


def _visual_obj(mesh: trimesh.Trimesh, face_cell: np.ndarray, cells: int) -> str:
    """OBJ text with one UV per palette cell and one flat normal per face (crisp part boundaries)."""
    lines = ["mtllib visual.mtl"]
    lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in mesh.vertices]
    lines += [f"vt {(i + 0.5) / cells:.6f} 0.5" for i in range(cells)]
    lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in mesh.face_normals]
    lines.append("usemtl palette")
    for k, ((a, b, c), cell) in enumerate(zip(mesh.faces + 1, face_cell + 1, strict=True)):
        n = k + 1
        lines.append(f"f {a}/{cell}/{n} {b}/{cell}/{n} {c}/{cell}/{n}")
    return "\n".join(lines) + "\n"


def collision_hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of ``points`` with the vertices near the bottom pressed flat onto the lowest level."""
    pts = np.array(points, dtype=np.float64)
    low = pts[:, 2].min()
    pts[pts[:, 2] < low + FLAT_BASE, 2] = low
    return trimesh.convex.convex_hull(pts)


def _urdf(hull: trimesh.Trimesh, mass: float) -> str:
    """URDF of one rigid link with the inertia of a uniform solid filling the collision hull."""
    hull = hull.copy()
    hull.density = mass / hull.volume
    d = hull.center_mass  # inertia about the link origin (parallel axes): the URDF puts the COM there
    i = hull.moment_inertia + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return f"""<?xml version="1.0"?>
<robot name="household_object">
  <link name="base_link">
    <contact>
      <lateral_friction value="{LATERAL_FRICTION}"/>
      <rolling_friction value="{ROLLING_FRICTION}"/>
      <spinning_friction value="{SPINNING_FRICTION}"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{i[0, 0]:.3e}" ixy="{i[0, 1]:.3e}" ixz="{i[0, 2]:.3e}" iyy="{i[1, 1]:.3e}" iyz="{i[1, 2]:.3e}" izz="{i[2, 2]:.3e}"/>
    </inertial>
    <visual>
      <geometry><mesh filename="visual.obj"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="collision.obj"/></geometry>
    </collision>
  </link>
</robot>
"""
