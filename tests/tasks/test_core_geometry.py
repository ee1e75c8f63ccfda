"""Pose algebra and footprint regions used by rewards and oracles."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from progport.tasks.geometry import (
    Region,
    apply,
    invert,
    make_pose,
    multiply,
    quat_yaw,
    wrap_angle,
    yaw_difference,
    yaw_quat,
)

coord = st.floats(-1.0, 1.0, allow_nan=False)
angle = st.floats(-10.0, 10.0, allow_nan=False)


@given(angle)
def test_yaw_round_trip(yaw: float) -> None:
    assert math.isclose(math.cos(quat_yaw(yaw_quat(yaw))), math.cos(yaw), abs_tol=1e-9)
    assert math.isclose(math.sin(quat_yaw(yaw_quat(yaw))), math.sin(yaw), abs_tol=1e-9)


@given(coord, coord, coord, angle, coord, coord, angle)
def test_invert_undoes_multiply(
    x: float, y: float, z: float, yaw: float, px: float, py: float, pyaw: float
) -> None:
    a = make_pose(x, y, z, yaw)
    b = make_pose(px, py, 0.0, pyaw)
    back = multiply(invert(a), multiply(a, b))
    assert np.allclose(back[0], b[0], atol=1e-9)
    assert math.isclose(yaw_difference(quat_yaw(back[1]), pyaw), 0.0, abs_tol=1e-9)


@given(angle, angle, st.sampled_from([0.0, math.pi / 2, math.pi, 2 * math.pi / 3, 2 * math.pi]))
def test_yaw_difference_is_symmetric_and_bounded(a: float, b: float, symmetry: float) -> None:
    d = yaw_difference(a, b, symmetry)
    assert math.isclose(d, yaw_difference(b, a, symmetry), abs_tol=1e-9)
    assert 0.0 <= d <= max(symmetry / 2, 0.0) + 1e-9


def test_yaw_difference_modulo_symmetry() -> None:
    assert yaw_difference(0.1, 0.1 + math.pi, math.pi) < 1e-9
    assert math.isclose(yaw_difference(0.0, math.pi, 2 * math.pi), math.pi)
    assert yaw_difference(0.0, 2.0, 0.0) == 0.0  # symmetry 0: any yaw matches


@given(angle)
def test_wrap_angle_range(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)


def test_region_contains_respects_yaw() -> None:
    region = Region(make_pose(0.5, 0.0, 0.0, math.pi / 4), (0.2, 0.02, 0.0))
    along = apply(make_pose(0.5, 0.0, 0.0, math.pi / 4), [[0.09, 0.0, 0.0]])
    across = apply(make_pose(0.5, 0.0, 0.0, math.pi / 4), [[0.0, 0.05, 0.0]])
    assert region.contains(along).all()
    assert not region.contains(across).any()
    assert not region.contains(np.add(along, [0.0, 0.0, 0.5]), z_max=0.28).any()
    corners = region.corners()
    assert corners.shape == (4, 2)
    assert np.allclose(corners.mean(axis=0), (0.5, 0.0))
