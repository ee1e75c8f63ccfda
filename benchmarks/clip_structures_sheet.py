"""A picture of clip-corpus images showing the structural kinds: rings, ropes, square outlines, peg
stands and holes, each image beside its instance mask and above its region captions.

Usage: ``python benchmarks/clip_structures_sheet.py [OUT.png] [--seed 11]`` (default
``docs/images/clip-corpus-structures.png``). The images are drawn exactly as ``progport clip corpus``
draws them (``compose.compose`` on the shared sprite atlas) from an inventory holding only these kinds.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from progport.pipeline.clip.compose import Scene, compose
from progport.pipeline.clip.concepts import inventory
from progport.pipeline.clip.sprites import atlas_file, load_atlas

KINDS = ("ring", "square", "rope", "stand", "star hole", "letter R shape hole", "circle hole", "block")
CELL, TEXT, COLUMNS, IMAGES = 160, 64, 4, 8


def _mask_picture(mask: np.ndarray) -> np.ndarray:
    """Each instance label in its own colour, the background black."""
    palette = np.array(
        [[0, 0, 0], [230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48]]
    )
    return palette[np.minimum(mask, len(palette) - 1)].astype(np.uint8)


def sheet(seed: int) -> Image.Image:
    full = inventory()
    chosen = replace(full, kinds=tuple(full.kind(name) for name in KINDS))
    scene = Scene(load_atlas(atlas_file(full.kinds)), chosen, 64)
    by_kind, rng = scene.kind_sprites(), np.random.default_rng(seed)
    items = [compose(scene, by_kind, rng) for _ in range(IMAGES)]
    rows = -(-len(items) // COLUMNS)
    picture = Image.new("RGB", (COLUMNS * 2 * CELL, rows * (CELL + TEXT)), "white")
    draw = ImageDraw.Draw(picture)
    for k, item in enumerate(items):
        left, top = (k % COLUMNS) * 2 * CELL, (k // COLUMNS) * (CELL + TEXT)
        for offset, array in ((0, item.image), (CELL, _mask_picture(item.mask))):
            picture.paste(
                Image.fromarray(array).resize((CELL, CELL), Image.Resampling.NEAREST), (left + offset, top)
            )
        lines = [f"{i + 1}. {r.caption}" for i, r in enumerate(item.objects)]
        draw.multiline_text((left + 4, top + CELL + 2), "\n".join(lines[:5]), fill="black", spacing=1)
    return picture


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=Path("docs/images/clip-corpus-structures.png"))
    parser.add_argument("--seed", type=int, default=11)  # its eight images show every kind
    args = parser.parse_args()
    sheet(args.seed).save(args.out, optimize=True)
    print(f"{args.out}: {args.out.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
