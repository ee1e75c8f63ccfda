"""Planar outlines turned into simulator geometry: convex parts and extruded meshes.

Shared by the kitting shapes and the kit: PyBullet collides a dynamic mesh as its convex hull, so a
concave outline (a letter, a ring) is split into convex parts that become one OBJ object each
(``urdf.write_obj``).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

import numpy as np
import shapely
import trimesh
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from progport.errors import ConfigError

_AREA_TOL = 1e-12
MESH_FORMAT = 1  # bump when extrude or urdf.write_obj change what they write


def digest(polys: Sequence[Polygon]) -> str:
    """Short content hash of outlines (plus the mesh format): cache keys change whenever geometry does."""
    h = hashlib.sha256(str(MESH_FORMAT).encode())
    for poly in polys:
        h.update(shapely.to_wkb(poly, output_dimension=2, byte_order=1))
    return h.hexdigest()[:16]


def as_polygon(geom: BaseGeometry, what: str) -> Polygon:
    """``geom`` as a single valid polygon with counter-clockwise exterior; anything else is an error."""
    if isinstance(geom, MultiPolygon) and len(geom.geoms) == 1:
        geom = geom.geoms[0]
    if not isinstance(geom, Polygon) or geom.is_empty or not geom.is_valid:
        raise ConfigError(f"{what}: outline is not one valid polygon (got {geom.geom_type})")
    return orient(geom, sign=1.0)


def posed(poly: Polygon, x: float, y: float, yaw: float) -> Polygon:
    """``poly`` (in its local frame) rotated by ``yaw`` about the origin, then moved to (x, y)."""
    rotated = affinity.rotate(poly, yaw, origin=(0.0, 0.0), use_radians=True)
    return affinity.translate(rotated, x, y)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _is_convex(cycle: Sequence[int], pts: np.ndarray) -> bool:
    n = len(cycle)
    return all(_cross(pts[cycle[i - 1]], pts[cycle[i]], pts[cycle[(i + 1) % n]]) >= -1e-15 for i in range(n))


def _merge(a: list[int], b: list[int], i: int, j: int) -> list[int]:
    """Join cycles ``a`` (holding edge i->j) and ``b`` (holding j->i) along that edge."""
    ka, kb = a.index(j), b.index(i)
    a_path = a[ka:] + a[:ka]  # j ... i
    b_path = b[kb:] + b[:kb]  # i ... j
    return a_path[:-1] + b_path[:-1]


def convex_parts(poly: Polygon) -> list[Polygon]:
    """Split ``poly`` (holes allowed) into few convex polygons (Hertel-Mehlhorn over an ear-cut triangulation)."""
    poly = as_polygon(poly, "convex_parts")
    if abs(poly.convex_hull.area - poly.area) <= 1e-9 * poly.area and not poly.interiors:
        return [poly]
    verts, faces = trimesh.creation.triangulate_polygon(poly, engine="earcut")
    # Earcut keeps each ring's closing vertex; merge coincident vertices so shared edges match.
    keys = np.round(np.asarray(verts) / 1e-9).astype(np.int64)
    _, index, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    pts = np.asarray(verts)[index]
    cycles: list[list[int]] = []
    for tri in np.asarray(inverse).reshape(-1)[np.asarray(faces)]:
        cyc = [int(k) for k in tri]
        if len(set(cyc)) < 3:
            continue
        if _cross(pts[cyc[0]], pts[cyc[1]], pts[cyc[2]]) < 0:
            cyc.reverse()
        if abs(_cross(pts[cyc[0]], pts[cyc[1]], pts[cyc[2]])) > _AREA_TOL:
            cycles.append(cyc)
    merged = True
    while merged:
        merged = False
        edge_owner: dict[tuple[int, int], int] = {}
        for k, cyc in enumerate(cycles):
            for m in range(len(cyc)):
                edge_owner[(cyc[m], cyc[(m + 1) % len(cyc)])] = k
        for (i, j), ka in sorted(edge_owner.items()):
            kb = edge_owner.get((j, i))
            if kb is None or kb == ka:
                continue
            candidate = _merge(cycles[ka], cycles[kb], i, j)
            if len(set(candidate)) == len(candidate) and _is_convex(candidate, pts):
                cycles[ka] = candidate
                del cycles[kb]
                merged = True
                break
    return [orient(Polygon(pts[c]), sign=1.0) for c in cycles]


def extrude(poly: Polygon, height: float, z0: float = 0.0) -> trimesh.Trimesh:
    """A watertight prism of ``poly`` from z0 to z0 + height."""
    mesh = trimesh.creation.extrude_polygon(poly, height, engine="earcut")
    mesh.apply_translation((0.0, 0.0, z0))
    return mesh


def regular_polygon(n: int, radius: float = 1.0, phase: float = 0.0) -> Polygon:
    """A regular ``n``-gon of circumradius ``radius`` centred on the origin, first vertex at ``phase``."""
    angles = phase + 2.0 * math.pi * np.arange(n) / n
    return Polygon(np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1))
