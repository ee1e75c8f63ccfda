"""One corpus image from the sprite atlas: a random background, 1-5 objects, their masks and captions.

Everything is drawn from the generator handed in (one per shard), so an image depends on nothing
else. Kinds are drawn by their ``weight`` (each hole kind rarely). Views stay near top-down, as the
benchmark's heightmap is: a sprite of tilt 0-34 degrees, turned by a random in-plane angle, scaled
so the object is ``SIZE_RANGE`` pixels across (its kind's own ``size`` for a rope or a hole; at
96 x 96, proportionally at other sizes), tinted (colourable kinds: 40% a benchmark colour, else an XKCD
one), lit by a random brightness ramp, and laid where it overlaps no earlier object's box. An
object's mask is its sprite's ``region`` (a board's hole, not the board).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from PIL import Image

from progport.pipeline.clip.captions import Placed, image_caption, region_caption
from progport.pipeline.clip.concepts import Inventory, Kind
from progport.pipeline.clip.corpus_format import CorpusItem, RegionCaption
from progport.pipeline.clip.sprites import Atlas

SIZE_RANGE: Final = (8.0, 40.0)  # object width in pixels at REFERENCE_SIZE
REFERENCE_SIZE: Final = 96
MAX_OBJECTS: Final = 5
BENCHMARK_COLOUR_SHARE: Final = 0.4
MIN_PIXELS: Final = 6  # an object showing fewer mask pixels is dropped (too small to name)
_TABLE: Final = np.array([41, 41, 43], dtype=np.float32)  # the benchmark table's colour


@dataclass(frozen=True)
class Scene:
    """What one image is drawn from: the atlas, the concept inventory and the image size."""

    atlas: Atlas
    inventory: Inventory
    size: int

    def kind_sprites(self) -> dict[str, np.ndarray]:
        return {k.name: self.atlas.of_kind(k.name) for k in self.inventory.kinds}

    def kind_odds(self) -> np.ndarray:
        """The cumulative share of draws of each kind of the inventory, in order (ends at 1)."""
        weights = np.cumsum([k.weight for k in self.inventory.kinds])
        return weights / weights[-1]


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
            [up, *(np.asarray(Image.fromarray(coarse[..., c]).resize((size, size), Image.Resampling.BICUBIC)) for c in (1, 2))],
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
    rows, cols = np.nonzero(alpha)
    crop = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    rgba = np.dstack([atlas.rgb[index], alpha.astype(np.uint8) * 255])[crop]
    out = _turned(Image.fromarray(rgba, "RGBA"), angle, width)
    own = out[..., 3] / 255.0
    if np.array_equal(region, alpha):
        return out[..., :3], own, own
    part = _turned(Image.fromarray(region[crop].astype(np.uint8) * 255, "L"), angle, width)
    return out[..., :3], own, part / 255.0


def _turned(image: Image.Image, angle: float, width: int) -> np.ndarray:
    """``image`` turned by ``angle`` degrees (grown to hold it) and scaled so its larger side is ``width``."""
    image = image.rotate(angle, resample=Image.Resampling.BILINEAR, expand=True)
    scale = width / max(image.size)
    shape = (max(1, round(image.size[0] * scale)), max(1, round(image.size[1] * scale)))
    return np.asarray(image.resize(shape, Image.Resampling.BILINEAR), dtype=np.float32)


def compose(scene: Scene, sprites: dict[str, np.ndarray], rng: np.random.Generator) -> CorpusItem:
    """One captioned image with its instance mask."""
    size = scene.size
    image = background(size, rng)
    mask = np.zeros((size, size), np.uint8)
    kinds = scene.inventory.kinds
    boxes: list[tuple[int, int, int, int]] = []
    placed: list[tuple[Kind, str | None, tuple[float, float]]] = []
    light_gain = rng.uniform(0.8, 1.15)
    odds = scene.kind_odds()
    for _ in range(int(rng.integers(1, MAX_OBJECTS + 1))):
        kind = kinds[min(int(np.searchsorted(odds, rng.random(), side="right")), len(kinds) - 1)]
        choices = sprites[kind.name]
        index = int(choices[int(rng.integers(len(choices)))])
        width = round(rng.uniform(*(kind.size or SIZE_RANGE)) * size / REFERENCE_SIZE)
        rgb, alpha, named = _sprite(scene, index, width, float(rng.uniform(0, 360)))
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
        region[named >= 0.5] = label
        boxes.append((top, left, top + h, left + w))
        placed.append((kind, colour, (top + h / 2, left + w / 2)))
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
        if all(top >= b[2] - 1 or top + h <= b[0] + 1 or left >= b[3] - 1 or left + w <= b[1] + 1 for b in boxes):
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
    image: np.ndarray, mask: np.ndarray, placed: list[tuple[Kind, str | None, tuple[float, float]]],
    rng: np.random.Generator,
) -> CorpusItem:  # fmt: skip
    """The item, dropping objects that show fewer than ``MIN_PIXELS`` (relabelling the rest in order)."""
    counts = np.bincount(mask.ravel(), minlength=len(placed) + 1)
    keep = [k for k in range(1, len(placed) + 1) if counts[k] >= MIN_PIXELS]
    relabel = np.zeros(len(placed) + 1, np.uint8)
    relabel[keep] = np.arange(1, len(keep) + 1)
    mask = relabel[mask]
    kept = [placed[k - 1] for k in keep]
    regions = tuple(
        RegionCaption(region_caption(kind, colour, rng), colour, kind.name, int(counts[k]))
        for (kind, colour, _), k in zip(kept, keep, strict=True)
    )
    objects = [Placed(kind, colour, centre) for kind, colour, centre in kept]
    caption = image_caption(objects, rng) if objects else "an empty surface."
    return CorpusItem(image=image, mask=mask, caption=caption, objects=regions)
