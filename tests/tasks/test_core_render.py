"""Renderers: pixel alignment with workspace.py, and the measured gap between fast and CLIPort-faithful."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from progport.core import workspace as ws
from progport.tasks.camera import CliportRenderer
from progport.tasks.render import FastRenderer, create_renderer
from progport.tasks.world import World


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    w = World(table_visual=True)
    yield w
    w.close()


def _box(
    world: World, centre: tuple[float, float], half: tuple[float, float, float], rgba: list[float]
) -> int:
    c = world.client
    col = c.createCollisionShape(c.GEOM_BOX, halfExtents=list(half))
    vis = c.createVisualShape(c.GEOM_BOX, halfExtents=list(half), rgbaColor=rgba)
    return int(c.createMultiBody(0, col, vis, basePosition=[centre[0], centre[1], half[2]]))


def test_fast_renderer_matches_the_pixel_grid(world: World) -> None:
    world.reset()
    body = _box(world, (0.30, -0.40), (0.02, 0.05, 0.03), [1, 0, 0, 1])
    frame = FastRenderer().render(world.client)
    assert frame.rgb.shape == (ws.HEIGHT, ws.WIDTH, 3) and frame.rgb.dtype == np.uint8
    assert frame.height.dtype == np.float32 and frame.bodies.dtype == np.int32
    rows, cols = np.nonzero(frame.bodies == body)
    # x in [0.28, 0.32] -> columns 9.6..22.4; y in [-0.45, -0.35] -> rows 16..48
    u0, v0 = ws.xy_to_pix(0.28, -0.45)
    u1, v1 = ws.xy_to_pix(0.32, -0.35)
    assert abs(int(rows.min()) - int(u0)) <= 1 and abs(int(rows.max()) - int(u1)) <= 1
    assert abs(int(cols.min()) - int(v0)) <= 1 and abs(int(cols.max()) - int(v1)) <= 1
    assert np.allclose(frame.height[rows, cols], 0.06, atol=5e-4)
    assert frame.height[frame.bodies != body].max() < 1e-3  # the table top is z = 0
    assert frame.rgb[rows[0], cols[0], 0] > 200


def test_renderers_are_registered() -> None:
    assert isinstance(create_renderer("fast"), FastRenderer)
    assert isinstance(create_renderer("cliport"), CliportRenderer)


@pytest.mark.slow
def test_cliport_renderer_stays_close_to_fast(world: World) -> None:
    """Measured gap (docs/benchmark.md): heights agree except at object edges seen obliquely."""
    world.reset()
    rng = np.random.default_rng(3)
    for _ in range(8):
        x, y = rng.uniform(0.3, 0.7), rng.uniform(-0.4, 0.4)
        _box(world, (x, y), (0.03, 0.03, rng.uniform(0.01, 0.04)), [*rng.uniform(0.2, 1.0, 3), 1.0])
    fast = FastRenderer().render(world.client)
    slow = CliportRenderer().render(world.client)
    assert np.array_equal(fast.bodies, slow.bodies)  # both take ids from the top-down camera
    dh = np.abs(fast.height - slow.height)
    holes = slow.rgb.sum(axis=-1) == 0
    colour = np.abs(fast.rgb.astype(int) - slow.rgb.astype(int)).mean(axis=-1)[~holes]
    assert np.mean(dh > 0.005) < 0.05
    assert float(np.median(dh)) < 0.003  # back-projection puts the table ~1.6 mm high, as in CLIPort
    assert holes.mean() < 0.02
    assert colour.mean() < 8.0
