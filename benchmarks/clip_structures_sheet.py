"""A picture of clip-corpus images showing the structural kinds: rings, ropes, square outlines, peg
stands and holes, each image beside its instance mask and above its region captions; the parts carved
out of an object (a square outline's tips and corners, a two-tone stand's sides) are listed under it.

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
CELL, TEXT, COLUMNS, IMAGES = 160, 112, 4, 8


def _mask_picture(mask: np.ndarray) -> np.ndarray:
    """Each instance label in its own colour (a part's too), the background black."""
    palette = np.array(
        [[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180],
         [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128], [170, 110, 40]]
    )  # fmt: skip
    colours = np.vstack([[0, 0, 0], palette[np.arange(int(mask.max())) % len(palette)]])
    return colours[mask].astype(np.uint8)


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
        lines = [
            f"{i + 1}. {r.caption}"
            if r.part_of is None
            else f"   {i + 1}. {r.caption} ({r.kind} of {r.part_of + 1})"
            for i, r in enumerate(item.objects)
        ]
        draw.multiline_text((left + 4, top + CELL + 2), "\n".join(lines[:9]), fill="black", spacing=1)
    return picture


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=Path("docs/images/clip-corpus-structures.png"))
    parser.add_argument("--seed", type=int, default=34)  # its eight images show every kind and part
    args = parser.parse_args()
    sheet(args.seed).save(args.out, optimize=True)
    print(f"{args.out}: {args.out.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
