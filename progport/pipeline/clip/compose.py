"""One corpus image from the sprite atlas: a random background, 1-5 objects, their masks and captions.

Everything is drawn from the generator handed in (one per shard), so an image depends on nothing
else. Kinds are drawn by their ``weight`` (each hole kind rarely). Views stay near top-down, as the
benchmark's heightmap is: a sprite of tilt 0-34 degrees, turned by a random in-plane angle, scaled
so the object is ``SIZE_RANGE`` pixels across (its kind's own ``size`` for a rope or a hole; at
96 x 96, proportionally at other sizes), tinted (colourable kinds: 40% a benchmark colour, else an XKCD
one), lit by a random brightness ramp, and laid where it overlaps no earlier object's box. An
object's mask is its sprite's ``region`` (a board's hole, not the board). A sprite's named parts (a
square outline's tips and corners, a two-tone stand's sides) are carved out of its object's mask as
objects of their own, each labelled ``part_of`` it (the object's whole extent is its own pixels and its
parts', which may leave it few of its own: a stand's pegs); a part is carved only where it shows
``MIN_PIXELS``, and a stand's sides only where the side named lighter is drawn clearly lighter
(``SIDE_CONTRAST``: not so under a near-black tint).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Final

import numpy as np
from PIL import Image

from progport.pipeline.clip.captions import Placed, image_caption, part_caption, region_caption
from progport.pipeline.clip.concepts import DARKER_SIDE, LIGHTER_SIDE, Inventory, Kind
from progport.pipeline.clip.corpus_format import CorpusItem, RegionCaption
from progport.pipeline.clip.sprites import Atlas

SIZE_RANGE: Final = (8.0, 40.0)  # object width in pixels at REFERENCE_SIZE
REFERENCE_SIZE: Final = 96
MAX_OBJECTS: Final = 5
BENCHMARK_COLOUR_SHARE: Final = 0.4
MIN_PIXELS: Final = 6  # an object showing fewer mask pixels is dropped (too small to name)
SIDE_CONTRAST: Final = (8.0, 0.85)  # a lighter side's mean luma at least 8 above the darker's, which is
# at most 0.85 of it (so the image's light ramp cannot swap them)
_TABLE: Final = np.array([41, 41, 43], dtype=np.float32)  # the benchmark table's colour
_LUMA: Final = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)  # Rec. 709 weights of R, G, B


@dataclass(frozen=True)
class Scene:
    """What one image is drawn from: the atlas, the concept inventory and the image size."""

    atlas: Atlas
    inventory: Inventory
    size: int

    def kind_sprites(self) -> dict[str, np.ndarray]:
        return {k.name: self.atlas.of_kind(k.name) for k in self.inventory.kinds}

    @functools.cached_property
    def kind_odds(self) -> np.ndarray:
        """The cumulative share of draws of each kind of the inventory, in order (ends at 1); computed once
        per scene, which draws every image of a corpus worker."""
        weights = np.cumsum([k.weight for k in self.inventory.kinds])
        return weights / weights[-1]


@dataclass(frozen=True)
class Drawn:
    """An object or part as drawn: its kind, colour name, box centre (row, col) and, for a part, its
    name and the index of its object among the drawn ones."""

    kind: Kind
    colour: str | None
    centre: tuple[float, float]
    part: str | None = None
    parent: int | None = None


def luminance(rgb: np.ndarray) -> np.ndarray:
    """The luma of RGB values (..., 3) on their own scale (Rec. 709 weights)."""
    return np.asarray(rgb, np.float32) @ _LUMA


def background(size: int, rng: np.random.Generator) -> np.ndarray:
    """A float32 (size, size, 3) background: a table-like grey, a solid colour, a gradient or noise."""
    style = rng.random()
    if style < 0.3:  # greys around the benchmark table's dark grey up to light greys
        base = np.full(3, rng.uniform(20, 200), np.float32) + rng.normal(0, 4, 3).astype(np.float32)
        if rng.random() < 0.3:
            base = _TABLE + rng.normal(0, 6, 3).astype(np.float32)
        image = np.broadcast_to(base, (size, size, 3)).astype(np.float32)
    elif style < 0.5:
        image = np.broadcast_to(rng.uniform(0, 255, 3).astype(np.float32), (size, size, 3)).copy()
    elif style < 0.75:  # a linear gradient between two colours, any direction
        a, b = rng.uniform(0, 255, (2, 3)).astype(np.float32)
        angle = rng.uniform(0, 2 * np.pi)
        ramp = np.cos(angle) * np.arange(size)[:, None] + np.sin(angle) * np.arange(size)[None, :]
        ramp = ((ramp - ramp.min()) / max(float(np.ptp(ramp)), 1e-6)).astype(np.float32)[..., None]
        image = a * (1 - ramp) + b * ramp
    else:  # smooth noise around a colour, plus fine grain
        cells = int(rng.integers(3, 12))
        coarse = rng.normal(0, rng.uniform(10, 50), (cells, cells, 3)).astype(np.float32)
        up = np.asarray(Image.fromarray(coarse[..., 0]).resize((size, size), Image.Resampling.BICUBIC))
        smooth = np.stack(
            [
                up,
                *(
                    np.asarray(Image.fromarray(coarse[..., c]).resize((size, size), Image.Resampling.BICUBIC))
                    for c in (1, 2)
                ),
            ],
            axis=-1,
        )
        image = rng.uniform(30, 220, 3).astype(np.float32) + smooth
    grain = rng.uniform(0, 8)
    return image + rng.normal(0, grain, (size, size, 1)).astype(np.float32)


def _colour(scene: Scene, rng: np.random.Generator) -> str:
    inventory = scene.inventory
    if rng.random() < BENCHMARK_COLOUR_SHARE:
        names = inventory.benchmark_colours
    else:
        names = tuple(c for c in inventory.colours if c not in inventory.benchmark_colours)
    return names[int(rng.integers(len(names)))]


def _sprite(scene: Scene, index: int, width: int, angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sprite ``index`` turned by ``angle`` degrees and scaled to ``width`` pixels: RGB float, alpha
    0..1 and its region 0..1 (the alpha itself unless the region is a part of it)."""
    atlas = scene.atlas
    alpha, region = atlas.alpha[index], atlas.region[index]
    crop = _crop(alpha)
    rgba = np.dstack([atlas.rgb[index], alpha.astype(np.uint8) * 255])[crop]
    out = _turned(Image.fromarray(rgba, "RGBA"), angle, width)
    own = out[..., 3] / 255.0
    if np.array_equal(region, alpha):
        return out[..., :3], own, own
    part = _turned(Image.fromarray(region[crop].astype(np.uint8) * 255, "L"), angle, width)
    return out[..., :3], own, part / 255.0


def _crop(alpha: np.ndarray) -> tuple[slice, slice]:
    """The bounding box of a sprite's silhouette."""
    rows, cols = np.nonzero(alpha)
    return slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1)


def _turned(
    image: Image.Image, angle: float, width: int, resample: Image.Resampling = Image.Resampling.BILINEAR
) -> np.ndarray:
    """``image`` turned by ``angle`` degrees (grown to hold it) and scaled so its larger side is ``width``."""
    image = image.rotate(angle, resample=resample, expand=True)
    scale = width / max(image.size)
    shape = (max(1, round(image.size[0] * scale)), max(1, round(image.size[1] * scale)))
    return np.asarray(image.resize(shape, resample), dtype=np.float32)


def _parts(
    scene: Scene, index: int, width: int, angle: float, own: np.ndarray, window: np.ndarray
) -> list[tuple[str, np.ndarray]]:
    """The named parts of sprite ``index`` as drawn (turned and scaled as ``_sprite`` does it; ``own``
    its object's pixels, ``window`` the image under them): (name, pixels) of the parts carved out."""
    atlas = scene.atlas
    names = [str(name) for name in atlas.part_names[index] if name]
    if not names:
        return []
    crop = _crop(atlas.alpha[index])
    labels = _turned(Image.fromarray(atlas.parts[index][crop], "L"), angle, width, Image.Resampling.NEAREST)
    parts = [(name, own & (labels == i)) for i, name in enumerate(names, start=1)]
    parts = [(name, pixels) for name, pixels in parts if int(pixels.sum()) >= MIN_PIXELS]
    sides = {name: pixels for name, pixels in parts if name in (LIGHTER_SIDE, DARKER_SIDE)}
    if sides and not (len(sides) == 2 and _clearly_lighter(window, sides[LIGHTER_SIDE], sides[DARKER_SIDE])):
        parts = [(name, pixels) for name, pixels in parts if name not in sides]
    return parts


def _clearly_lighter(window: np.ndarray, lighter: np.ndarray, darker: np.ndarray) -> bool:
    """Whether the pixels ``lighter`` of ``window`` are lighter than ``darker`` by ``SIDE_CONTRAST``."""
    light, dark = (float(luminance(window[pixels]).mean()) for pixels in (lighter, darker))
    above, ratio = SIDE_CONTRAST
    return light - dark >= above and dark <= ratio * light


def compose(scene: Scene, sprites: dict[str, np.ndarray], rng: np.random.Generator) -> CorpusItem:
    """One captioned image with its instance mask."""
    size = scene.size
    image = background(size, rng)
    mask = np.zeros((size, size), np.uint8)
    kinds = scene.inventory.kinds
    boxes: list[tuple[int, int, int, int]] = []
    placed: list[Drawn] = []
    light_gain = rng.uniform(0.8, 1.15)
    odds = scene.kind_odds
    for _ in range(int(rng.integers(1, MAX_OBJECTS + 1))):
        kind = kinds[min(int(np.searchsorted(odds, rng.random(), side="right")), len(kinds) - 1)]
        choices = sprites[kind.name]
        index = int(choices[int(rng.integers(len(choices)))])
        width = round(rng.uniform(*(kind.size or SIZE_RANGE)) * size / REFERENCE_SIZE)
        angle = float(rng.uniform(0, 360))
        rgb, alpha, named = _sprite(scene, index, width, angle)
        h, w = alpha.shape
        spot = _free_spot(boxes, h, w, size, rng)
        if spot is None or int((named >= 0.5).sum()) < MIN_PIXELS:
            continue
        top, left = spot
        colour = _colour(scene, rng) if kind.colourable else None
        shade = rgb * rng.uniform(0.85, 1.1)
        if colour is not None:
            shade = shade / 255.0 * np.asarray(scene.inventory.colours[colour], np.float32)
        window = image[top : top + h, left : left + w]
        if rng.random() < 0.3:  # a soft shadow below and to the side
            window *= 1 - 0.35 * np.roll(alpha, (1, 1), axis=(0, 1))[..., None]
        window[:] = window * (1 - alpha[..., None]) + shade * alpha[..., None]
        label = len(placed) + 1
        region = mask[top : top + h, left : left + w]
        own = named >= 0.5
        region[own] = label
        boxes.append((top, left, top + h, left + w))
        placed.append(Drawn(kind, colour, (top + h / 2, left + w / 2)))
        for part, pixels in _parts(scene, index, width, angle, own, window):
            region[pixels] = len(placed) + 1
            placed.append(Drawn(kind, colour, placed[label - 1].centre, part, label - 1))
    image = _lit(image, light_gain, rng)
    return _captioned(np.clip(np.rint(image), 0, 255).astype(np.uint8), mask, placed, rng)


def _free_spot(
    boxes: list[tuple[int, int, int, int]], h: int, w: int, size: int, rng: np.random.Generator
) -> tuple[int, int] | None:
    """A top-left corner where an h x w box fits inside the image and meets no earlier box (20 tries)."""
    if h > size or w > size:
        return None
    for _ in range(20):
        top, left = int(rng.integers(0, size - h + 1)), int(rng.integers(0, size - w + 1))
        if all(
            top >= b[2] - 1 or top + h <= b[0] + 1 or left >= b[3] - 1 or left + w <= b[1] + 1 for b in boxes
        ):
            return top, left
    return None


def _lit(image: np.ndarray, gain: float, rng: np.random.Generator) -> np.ndarray:
    """The whole picture under a random light: overall gain and a linear brightness ramp."""
    size = image.shape[0]
    angle = rng.uniform(0, 2 * np.pi)
    strength = rng.uniform(0, 0.25)
    axis = (np.cos(angle) * np.arange(size)[:, None] + np.sin(angle) * np.arange(size)[None, :]) / size
    ramp = 1 + strength * (axis - axis.mean())
    return image * (gain * ramp.astype(np.float32))[..., None]


def _captioned(
    image: np.ndarray, mask: np.ndarray, placed: list[Drawn], rng: np.random.Generator
) -> CorpusItem:
    """The item, dropping objects that show fewer than ``MIN_PIXELS`` with their parts (relabelling the
    rest in order; a part that small given back to its object first). The image caption names the
    whole objects only."""
    if any(drawn.part is not None for drawn in placed):
        mask = _folded(mask, placed)
    counts = np.bincount(mask.ravel(), minlength=len(placed) + 1)
    whole = counts.copy()  # an object's pixels with its parts' (a part's: its own)
    for k, drawn in enumerate(placed, start=1):
        if drawn.parent is not None:
            whole[drawn.parent + 1] += counts[k]
    keep = [k for k in range(1, len(placed) + 1) if whole[k] >= MIN_PIXELS]
    relabel = np.zeros(len(placed) + 1, np.uint8)
    relabel[keep] = np.arange(1, len(keep) + 1)
    mask = relabel[mask]
    regions = []
    for k in keep:
        drawn = placed[k - 1]
        if drawn.part is None or drawn.parent is None:
            caption, kind, part_of = region_caption(drawn.kind, drawn.colour, rng), drawn.kind.name, None
        else:
            caption, kind = part_caption(drawn.part, drawn.colour, rng), drawn.part
            part_of = int(relabel[drawn.parent + 1]) - 1
        regions.append(RegionCaption(caption, drawn.colour, kind, int(counts[k]), part_of))
    objects = [Placed(d.kind, d.colour, d.centre) for d in (placed[k - 1] for k in keep) if d.part is None]
    caption = image_caption(objects, rng) if objects else "an empty surface."
    return CorpusItem(image=image, mask=mask, caption=caption, objects=tuple(regions))


def _folded(mask: np.ndarray, placed: list[Drawn]) -> np.ndarray:
    """``mask`` with every part under ``MIN_PIXELS`` given back to its object (carved parts show that
    many, but a later object's box may cover a row of an earlier one)."""
    home = np.arange(len(placed) + 1, dtype=np.uint8)
    counts = np.bincount(mask.ravel(), minlength=len(placed) + 1)
    for k, drawn in enumerate(placed, start=1):
        if drawn.parent is not None and counts[k] < MIN_PIXELS:
            home[k] = drawn.parent + 1
    return home[mask]
