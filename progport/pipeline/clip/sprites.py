"""The sprite atlas: every object model rendered once by PyBullet from a few near-top-down views.

Building a PyBullet scene per corpus image costs tens of milliseconds; rendering each model once
(RGB + mask, tilts 0-34 degrees, four azimuths, two lights) and compositing the sprites in numpy
costs about one. Colourable kinds are rendered white, so a sprite holds their shading only and is
tinted per image; household objects are rendered in their own colours. The atlas is built once per
machine into the asset cache (``progport.tasks.assets.cache``), keyed by everything that shapes it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Final

import numpy as np

from progport.pipeline.clip.concepts import PRIMITIVES, Kind, letter_kind
from progport.pipeline.clip.glyphs import FONTS, glyph_outline

SPRITE_VERSION: Final = 1  # bump when the models, views or lights change
SPRITE_SIZE: Final = 64  # pixels of a rendered view
TILTS: Final = (0.0, 17.0, 34.0)  # degrees from straight down
AZIMUTHS: Final = (0.0, 90.0, 180.0, 270.0)  # degrees, for the tilted views
LIGHTS: Final = (  # (direction, ambient, diffuse): the benchmark's light and a low side light
    ((0.3, 0.2, 1.0), 0.65, 0.35),
    ((-0.7, 0.5, 0.6), 0.45, 0.55),
)
_DISTANCE: Final = 10.0  # metres: a near-orthographic view
_FILL: Final = 1.08  # frame half-width over the model's bounding radius


@dataclass(frozen=True)
class Atlas:
    """Rendered sprites: ``rgb`` (N, S, S, 3) uint8, ``alpha`` (N, S, S) bool, ``kind`` (N,) index into
    ``kinds``, ``tilt`` (N,) degrees; ``by_kind[k]`` the sprite indices of kind ``kinds[k]``."""

    rgb: np.ndarray
    alpha: np.ndarray
    kind: np.ndarray
    tilt: np.ndarray
    kinds: tuple[str, ...]

    def of_kind(self, name: str) -> np.ndarray:
        return np.flatnonzero(self.kind == self.kinds.index(name))


def _views() -> list[tuple[float, float, int]]:
    """(tilt, azimuth, light) of every rendered view (a straight-down view needs no azimuth)."""
    views = []
    for light in range(len(LIGHTS)):
        for tilt in TILTS:
            for azimuth in AZIMUTHS if tilt > 0 else (0.0,):
                views.append((tilt, azimuth, light))
    return views


def _extruded(polygon: Any, height: float = 0.02) -> Any:
    from progport.tasks.assets import polygon_mesh

    return polygon_mesh.extrude(polygon, height, 0.0)


def _primitive(name: str) -> list[Any]:
    """Meshes of a colourable primitive in its natural size (metres, resting on z = 0)."""
    import trimesh

    if name == "block":
        mesh = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
        return [mesh.apply_translation((0, 0, 0.02))]
    if name == "cylinder":
        return [trimesh.creation.cylinder(radius=0.02, height=0.04, sections=32).apply_translation((0, 0, 0.02))]
    if name == "bowl":
        ring = trimesh.creation.annulus(r_min=0.05, r_max=0.056, height=0.04, sections=48)
        floor = trimesh.creation.cylinder(radius=0.0501, height=0.004, sections=48)
        return [ring.apply_translation((0, 0, 0.02)), floor.apply_translation((0, 0, 0.002))]
    ix, iy, iz, wall = 0.12, 0.08, 0.05, 0.005  # "box": an open container, as the packing tasks' box
    ox, oy = ix + 2 * wall, iy + 2 * wall
    parts: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = [((ox, oy, wall), (0, 0, wall / 2))]
    parts += [((wall, oy, iz), (s * (ix + wall) / 2, 0, wall + iz / 2)) for s in (-1, 1)]
    parts += [((ix, wall, iz), (0, s * (iy + wall) / 2, wall + iz / 2)) for s in (-1, 1)]
    return [trimesh.creation.box(extents=e).apply_translation(at) for e, at in parts]


def _kit_shape(name: str) -> list[Any]:
    from progport.tasks.assets.shapes import outline

    return [_extruded(outline(name))]


def _glyph(char: str, font: str) -> list[Any]:
    return [_extruded(glyph_outline(char, font))]


def model_builders(kinds: tuple[Kind, ...]) -> list[tuple[str, Callable[[], list[Any]] | str]]:
    """(kind, builder) of every model: a builder returns white meshes; a string names a household object."""
    from progport.tasks.assets.shapes import SHAPE_SPECS

    models: list[tuple[str, Callable[[], list[Any]] | str]] = []
    for kind in kinds:
        if kind.family == "shape":
            models.append((kind.name, partial(_kit_shape, kind.name)))
        elif kind.family in ("letter", "digit"):
            char = kind.name.split()[1]
            models += [(kind.name, partial(_glyph, char, font)) for font in FONTS]
            if kind.family == "letter" and letter_kind(char) in SHAPE_SPECS:  # the kit's own letter too
                models.append((kind.name, partial(_kit_shape, kind.name)))
        elif kind.family == "primitive":
            assert kind.name in PRIMITIVES
            models.append((kind.name, partial(_primitive, kind.name)))
        else:
            models.append((kind.name, kind.name))
    return models


def _load(client: Any, model: Callable[[], list[Any]] | str, cache: Any) -> tuple[int, np.ndarray, float]:
    """Load a model into ``client``: (body id, bounding-box centre, bounding radius)."""
    import trimesh

    if isinstance(model, str):
        from progport.tasks.assets.objects.writer import object_urdf

        body = client.loadURDF(str(object_urdf(model, cache)))
    else:
        mesh: Any = trimesh.util.concatenate(model())
        mesh.unmerge_vertices()
        shape = client.createVisualShape(
            client.GEOM_MESH,
            vertices=mesh.vertices.tolist(),
            indices=mesh.faces.ravel().tolist(),
            normals=np.repeat(mesh.face_normals, 3, axis=0).tolist(),
            rgbaColor=[1.0, 1.0, 1.0, 1.0],
        )
        body = client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape)
        return body, mesh.bounds.mean(axis=0), float(np.linalg.norm(mesh.extents) / 2)
    low, high = (np.asarray(v) for v in client.getAABB(body))  # a visual-only body has no useful AABB
    return body, (low + high) / 2, float(np.linalg.norm(high - low) / 2)


def _render(client: Any, centre: np.ndarray, radius: float, tilt: float, azimuth: float, light: int) -> Any:
    """One view of the loaded body: RGB (S, S, 3) uint8 and its mask (S, S) bool."""
    t, a = math.radians(tilt), math.radians(azimuth)
    eye = centre + _DISTANCE * np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])
    view = client.computeViewMatrix(eye.tolist(), centre.tolist(), [-math.cos(a), -math.sin(a), 0.0])
    fov = math.degrees(2 * math.atan(_FILL * radius / _DISTANCE))
    proj = client.computeProjectionMatrixFOV(fov, 1.0, _DISTANCE - 2 * radius, _DISTANCE + 2 * radius)
    direction, ambient, diffuse = LIGHTS[light]
    _, _, rgba, _, seg = client.getCameraImage(
        SPRITE_SIZE, SPRITE_SIZE, view, proj, renderer=client.ER_TINY_RENDERER, lightDirection=list(direction),
        lightColor=[1.0, 1.0, 1.0], lightAmbientCoeff=ambient, lightDiffuseCoeff=diffuse,
        lightSpecularCoeff=0.0, shadow=0,
    )  # fmt: skip
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(SPRITE_SIZE, SPRITE_SIZE, 4)[..., :3]
    return rgb, np.asarray(seg).reshape(SPRITE_SIZE, SPRITE_SIZE) >= 0


def render_atlas(kinds: tuple[Kind, ...], cache: Any) -> Atlas:
    """Render every model of ``kinds`` from every view (a few seconds; household meshes cached on disk)."""
    from progport.tasks.client import Client

    names = tuple(k.name for k in kinds)
    rgbs, alphas, kind_ids, tilts = [], [], [], []
    client = Client()
    try:
        for kind, model in model_builders(kinds):
            body, centre, radius = _load(client, model, cache)
            for tilt, azimuth, light in _views():
                rgb, alpha = _render(client, centre, radius, tilt, azimuth, light)
                rgbs.append(rgb)
                alphas.append(alpha)
                kind_ids.append(names.index(kind))
                tilts.append(tilt)
            client.removeBody(body)
    finally:
        client.close()
    return Atlas(np.stack(rgbs), np.stack(alphas), np.asarray(kind_ids, np.int16), np.asarray(tilts), names)


def atlas_key(kinds: tuple[Kind, ...]) -> dict[str, Any]:
    """What the atlas of ``kinds`` depends on (its asset-cache key)."""
    from progport.tasks.assets.objects.writer import OBJECT_VERSION

    return {
        "v": SPRITE_VERSION, "size": SPRITE_SIZE, "tilts": TILTS, "azimuths": AZIMUTHS, "lights": LIGHTS,
        "kinds": [k.name for k in kinds], "fonts": FONTS, "objects": OBJECT_VERSION,
    }  # fmt: skip


def atlas_file(kinds: tuple[Kind, ...], cache_root: Path | None = None) -> Path:
    """The cached atlas file of ``kinds`` (rendered on first use)."""
    from progport.tasks.assets.cache import AssetCache

    cache = AssetCache(cache_root)

    def build(folder: Path) -> str:
        atlas = render_atlas(kinds, cache)
        np.savez(
            folder / "atlas.npz", rgb=atlas.rgb, alpha=atlas.alpha, kind=atlas.kind, tilt=atlas.tilt,
            kinds=np.asarray(atlas.kinds),
        )  # fmt: skip
        return "atlas.npz"

    return cache.get("clip-sprites", atlas_key(kinds), build)


def load_atlas(path: Path) -> Atlas:
    """An atlas written by ``atlas_file``."""
    with np.load(path, allow_pickle=False) as data:
        return Atlas(
            data["rgb"], data["alpha"], data["kind"], data["tilt"], tuple(str(k) for k in data["kinds"])
        )
