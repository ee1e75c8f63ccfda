"""The sprite atlas: every object model rendered once by PyBullet from a few near-top-down views.

Building a PyBullet scene per corpus image costs tens of milliseconds; rendering each model once
(RGB + mask, tilts 0-34 degrees, four azimuths, two lights) and compositing the sprites in numpy
costs about one. Colourable kinds are rendered white, so a sprite holds their shading only and is
tinted per image; household objects and hole boards are rendered in their own colours. A sprite's
``region`` is the pixels its caption names: its whole silhouette, or for a board with a hole the
hole's floor alone (parts marked ``region`` in ``structures``, told apart by PyBullet's segmentation).
Its ``parts`` map labels the pixels of the model's named parts (a square outline's tips and corners, a
two-tone stand's sides), each part its own body, so compose can caption them as regions of their own.
The atlas is built once per machine into the asset cache (``progport.tasks.assets.cache``), keyed
by everything that shapes it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Final

import numpy as np

from progport.pipeline.clip import structures
from progport.pipeline.clip.concepts import PRIMITIVES, Kind, hole_shape, letter_kind
from progport.pipeline.clip.glyphs import FONTS, glyph_outline
from progport.pipeline.clip.structures import Part

SPRITE_VERSION: Final = 3  # bump when the models, views or lights change (2: structures, holes, regions; 3: parts)
SPRITE_SIZE: Final = 64  # pixels of a rendered view
TILTS: Final = (0.0, 17.0, 34.0)  # degrees from straight down
AZIMUTHS: Final = (0.0, 90.0, 180.0, 270.0)  # degrees, for the tilted views
LIGHTS: Final = (  # (direction, ambient, diffuse): the benchmark's light and a low side light
    ((0.3, 0.2, 1.0), 0.65, 0.35),
    ((-0.7, 0.5, 0.6), 0.45, 0.55),
)
_DISTANCE: Final = 10.0  # metres: a near-orthographic view
_FILL: Final = 1.08  # frame half-width over the model's bounding radius
MAX_PARTS: Final = 4  # named parts of one model (a square outline's four corners)


@dataclass(frozen=True)
class Atlas:
    """Rendered sprites: ``rgb`` (N, S, S, 3) uint8, ``alpha`` (N, S, S) bool, ``kind`` (N,) index into
    ``kinds``, ``tilt`` (N,) degrees, ``region`` (N, S, S) bool the pixels the caption names (within
    ``alpha``: all of it but for a hole), ``parts`` (N, S, S) uint8 (0: no part, i: the sprite's i-th
    named part, within ``region``) and ``part_names`` (N, MAX_PARTS) str ("" past the sprite's parts)."""

    rgb: np.ndarray
    alpha: np.ndarray
    kind: np.ndarray
    tilt: np.ndarray
    kinds: tuple[str, ...]
    region: np.ndarray
    parts: np.ndarray
    part_names: np.ndarray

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
    """Meshes of a simple colourable primitive in its natural size (metres, resting on z = 0)."""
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


Model = Callable[[], list[Any]] | str  # a builder of meshes or ``Part``s, or a household object's name


def model_builders(kinds: tuple[Kind, ...]) -> list[tuple[str, Model]]:
    """(kind, builder) of every model: a builder returns white meshes or ``Part``s; a string names a
    household object. Kinds of ``structures.structure_models()`` get its models (besides a kit shape's own)."""
    from progport.tasks.assets.shapes import SHAPE_SPECS

    extra = structures.structure_models()
    models: list[tuple[str, Model]] = []
    for kind in kinds:
        models += [(kind.name, builder) for builder in extra.get(kind.name, ())]
        if kind.family == "shape":
            models.append((kind.name, partial(_kit_shape, kind.name)))
        elif kind.family in ("letter", "digit"):
            char = kind.name.split()[1]
            models += [(kind.name, partial(_glyph, char, font)) for font in FONTS]
            if kind.family == "letter" and letter_kind(char) in SHAPE_SPECS:  # the kit's own letter too
                models.append((kind.name, partial(_kit_shape, kind.name)))
        elif kind.family == "primitive" and kind.name not in extra:
            assert kind.name in PRIMITIVES
            models.append((kind.name, partial(_primitive, kind.name)))
        elif kind.family == "hole":
            models += [(kind.name, builder) for builder in structures.hole_models(str(hole_shape(kind)))]
        elif kind.family == "object":
            models.append((kind.name, kind.name))
    return models


@dataclass(frozen=True)
class Loaded:
    """A model in the client: its bodies, those whose pixels are the region, bounding-box centre and
    radius, and the body and name of each named part (in the model's order)."""

    bodies: tuple[int, ...]
    region: tuple[int, ...]
    centre: np.ndarray
    radius: float
    parts: tuple[tuple[int, str], ...] = ()


def _load(client: Any, model: Model, cache: Any) -> Loaded:
    """Load a model into ``client``: one visual-only body per colour and region flag of its parts, and
    one per named part (two corners of one colour stay two bodies)."""
    import trimesh

    if isinstance(model, str):
        from progport.tasks.assets.objects.writer import object_urdf

        body = client.loadURDF(str(object_urdf(model, cache)))
        low, high = (np.asarray(v) for v in client.getAABB(body))  # a visual-only body has no useful AABB
        return Loaded((body,), (), (low + high) / 2, float(np.linalg.norm(high - low) / 2))
    parts = [p if isinstance(p, Part) else Part(p) for p in model()]
    if len([p for p in parts if p.part]) > MAX_PARTS:
        raise ValueError(f"a model has at most {MAX_PARTS} named parts")
    groups: dict[tuple[tuple[float, ...], bool, str | None, int], list[Any]] = {}
    for i, part in enumerate(parts):
        groups.setdefault((part.rgba, part.region, part.part, i if part.part else -1), []).append(part.mesh)
    bodies, region, named = [], [], []
    for (rgba, is_region, name, _), meshes in groups.items():
        mesh: Any = trimesh.util.concatenate(meshes)
        mesh.unmerge_vertices()
        shape = client.createVisualShape(
            client.GEOM_MESH,
            vertices=mesh.vertices.tolist(),
            indices=mesh.faces.ravel().tolist(),
            normals=np.repeat(mesh.face_normals, 3, axis=0).tolist(),
            rgbaColor=list(rgba),
        )
        bodies.append(client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape))
        if is_region:
            region.append(bodies[-1])
        if name:
            named.append((bodies[-1], name))
    whole: Any = trimesh.util.concatenate([p.mesh for p in parts])
    centre, radius = whole.bounds.mean(axis=0), float(np.linalg.norm(whole.extents) / 2)
    return Loaded(tuple(bodies), tuple(region), centre, radius, tuple(named))


def _render(client: Any, model: Loaded, tilt: float, azimuth: float, light: int) -> Any:
    """One view of the loaded model: RGB (S, S, 3) uint8, its mask and its region (S, S) bool, its part
    labels (S, S) uint8."""
    centre, radius = model.centre, model.radius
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
    bodies = np.asarray(seg).reshape(SPRITE_SIZE, SPRITE_SIZE)
    alpha = bodies >= 0
    parts = np.zeros(bodies.shape, np.uint8)
    for label, (body, _) in enumerate(model.parts, start=1):
        parts[bodies == body] = label
    return rgb, alpha, np.isin(bodies, model.region) if model.region else alpha, parts


def render_atlas(kinds: tuple[Kind, ...], cache: Any) -> Atlas:
    """Render every model of ``kinds`` from every view (a few seconds; household meshes cached on disk)."""
    from progport.tasks.client import Client

    names = tuple(k.name for k in kinds)
    rgbs, alphas, regions, parts, part_names, kind_ids, tilts = [], [], [], [], [], [], []
    client = Client()
    try:
        for kind, model in model_builders(kinds):
            loaded = _load(client, model, cache)
            named = [name for _, name in loaded.parts] + [""] * (MAX_PARTS - len(loaded.parts))
            for tilt, azimuth, light in _views():
                rgb, alpha, region, part = _render(client, loaded, tilt, azimuth, light)
                rgbs.append(rgb)
                alphas.append(alpha)
                regions.append(region)
                parts.append(part)
                part_names.append(named)
                kind_ids.append(names.index(kind))
                tilts.append(tilt)
            for body in loaded.bodies:
                client.removeBody(body)
    finally:
        client.close()
    return Atlas(
        np.stack(rgbs), np.stack(alphas), np.asarray(kind_ids, np.int16), np.asarray(tilts), names, np.stack(regions),
        np.stack(parts), np.asarray(part_names, dtype=str),
    )  # fmt: skip


def model_description(model: Model) -> str:
    """A model as the atlas key records it: its builder and arguments ("ring(0.034, 0.015, 0.015)"), so a
    changed size or curve renders a new atlas even where SPRITE_VERSION was not bumped."""
    if isinstance(model, partial):
        return f"{model.func.__qualname__}{model.args!r}"
    return model if isinstance(model, str) else getattr(model, "__qualname__", type(model).__name__)


def atlas_key(kinds: tuple[Kind, ...]) -> dict[str, Any]:
    """What the atlas of ``kinds`` depends on (its asset-cache key)."""
    from progport.tasks.assets.objects.writer import OBJECT_VERSION

    return {
        "v": SPRITE_VERSION, "size": SPRITE_SIZE, "tilts": TILTS, "azimuths": AZIMUTHS, "lights": LIGHTS,
        "kinds": [k.name for k in kinds], "fonts": FONTS, "objects": OBJECT_VERSION,
        "corner_reach": structures.CORNER_REACH,
        "models": [f"{kind}: {model_description(model)}" for kind, model in model_builders(kinds)],
    }  # fmt: skip


def atlas_file(kinds: tuple[Kind, ...], cache_root: Path | None = None) -> Path:
    """The cached atlas file of ``kinds`` (rendered on first use)."""
    from progport.tasks.assets.cache import AssetCache

    cache = AssetCache(cache_root)

    def build(folder: Path) -> str:
        atlas = render_atlas(kinds, cache)
        np.savez(
            folder / "atlas.npz", rgb=atlas.rgb, alpha=atlas.alpha, kind=atlas.kind, tilt=atlas.tilt,
            kinds=np.asarray(atlas.kinds), region=atlas.region, parts=atlas.parts, part_names=atlas.part_names,
        )  # fmt: skip
        return "atlas.npz"

    return cache.get("clip-sprites", atlas_key(kinds), build)


def load_atlas(path: Path) -> Atlas:
    """An atlas written by ``atlas_file``."""
    with np.load(path, allow_pickle=False) as data:
        return Atlas(
            data["rgb"], data["alpha"], data["kind"], data["tilt"], tuple(str(k) for k in data["kinds"]),
            data["region"], data["parts"], data["part_names"],
        )  # fmt: skip
