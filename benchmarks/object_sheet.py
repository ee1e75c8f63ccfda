"""Render every household object (top-down and oblique) with PyBullet into one labelled PNG contact sheet.

Usage: ``python benchmarks/object_sheet.py [OUT.png] [--settle]``. Each object is dropped on a grey
table and rendered with the TinyRenderer; the sheet shows whether the objects are recognisable.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb
from PIL import Image, ImageDraw

from progport.core.vocabulary import TEST_OBJECTS, TRAIN_OBJECTS
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.objects import HOUSEHOLD_OBJECTS, object_spec
from progport.tasks.assets.objects.writer import object_urdf

TILE = 200  # pixels per view
EXTENT = 0.1  # half-width of the view (m)


def _ortho(half: float, near: float, far: float) -> list[float]:
    m = np.array(
        [
            [1 / half, 0, 0, 0],
            [0, 1 / half, 0, 0],
            [0, 0, -2 / (far - near), -(far + near) / (far - near)],
            [0, 0, 0, 1],
        ]
    )
    return [float(v) for v in m.T.flatten()]


def render(client: int, top: bool) -> np.ndarray:
    """One TILE x TILE view of the object at the origin: orthographic from above, or perspective at 45 deg."""
    if top:
        view = pb.computeViewMatrix((0, 0, 1), (0, 0, 0), (-1, 0, 0), physicsClientId=client)
        proj = _ortho(EXTENT, 0.5, 1.5)
    else:
        view = pb.computeViewMatrix((0.25, -0.25, 0.25), (0, 0, 0.03), (0, 0, 1), physicsClientId=client)
        proj = pb.computeProjectionMatrixFOV(40, 1.0, 0.05, 2.0, physicsClientId=client)
    _, _, rgba, _, _ = pb.getCameraImage(
        TILE, TILE, view, proj, shadow=0, renderer=pb.ER_TINY_RENDERER, physicsClientId=client
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(TILE, TILE, 4)[:, :, :3]


def object_views(name: str, cache: AssetCache, settle: bool) -> np.ndarray:
    """Top-down and oblique views of ``name`` side by side (dropped and settled when ``settle``)."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.8, physicsClientId=client)
        table = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=(0.3, 0.3, 0.01), physicsClientId=client)
        look = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=(0.3, 0.3, 0.01), rgbaColor=(0.45, 0.45, 0.45, 1), physicsClientId=client
        )
        pb.createMultiBody(0, table, look, basePosition=(0, 0, -0.01), physicsClientId=client)
        spec = object_spec(name)
        body = pb.loadURDF(
            str(object_urdf(name, cache)), (0, 0, spec.size[2] / 2 + 0.002), physicsClientId=client
        )
        if settle:
            for _ in range(240):
                pb.stepSimulation(physicsClientId=client)
        del body
        return np.concatenate([render(client, True), render(client, False)], axis=1)
    finally:
        pb.disconnect(client)


def contact_sheet(names: list[str], cache: AssetCache, settle: bool, columns: int = 4) -> Image.Image:
    """All objects' views tiled in a grid with their names and split (train/test) as captions."""
    rows = -(-len(names) // columns)
    sheet = Image.new("RGB", (columns * 2 * TILE, rows * (TILE + 16)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for k, name in enumerate(names):
        x, y = (k % columns) * 2 * TILE, (k // columns) * (TILE + 16)
        sheet.paste(Image.fromarray(object_views(name, cache, settle)), (x, y + 16))
        split = "test" if name in TEST_OBJECTS else "train"
        draw.text((x + 4, y + 2), f"{name} ({split})", fill=(0, 0, 0))
    return sheet


def main(argv: list[str]) -> None:
    out = Path(argv[0]) if argv and not argv[0].startswith("--") else Path("object_sheet.png")
    names = [n for n in (*TRAIN_OBJECTS, *TEST_OBJECTS) if n in HOUSEHOLD_OBJECTS]
    with tempfile.TemporaryDirectory() as tmp:
        contact_sheet(names, AssetCache(tmp), settle="--settle" in argv).save(out)
    print(f"wrote {out} ({len(names)} objects)")


if __name__ == "__main__":
    main(sys.argv[1:])
