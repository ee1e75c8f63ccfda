"""Pixel <-> world mapping of the 320x160 heightmap."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from progport.core import workspace as ws


def test_grid_matches_bounds() -> None:
    assert round((ws.Y_MAX - ws.Y_MIN) / ws.PIXEL_SIZE) == ws.HEIGHT == 320
    assert round((ws.X_MAX - ws.X_MIN) / ws.PIXEL_SIZE) == ws.WIDTH == 160


@given(st.integers(0, ws.HEIGHT - 1), st.integers(0, ws.WIDTH - 1))
def test_pixel_round_trip(u: int, v: int) -> None:
    x, y = ws.pix_to_xy(u, v)
    assert ws.in_workspace(float(x), float(y))
    back_u, back_v = ws.xy_to_pix(x, y)
    assert (int(back_u), int(back_v)) == (u, v)


def test_corners() -> None:
    x, y = ws.pix_to_xy(np.array([0, 319]), np.array([0, 159]))
    assert np.allclose(x, [ws.X_MIN + ws.PIXEL_SIZE / 2, ws.X_MAX - ws.PIXEL_SIZE / 2])
    assert np.allclose(y, [ws.Y_MIN + ws.PIXEL_SIZE / 2, ws.Y_MAX - ws.PIXEL_SIZE / 2])
