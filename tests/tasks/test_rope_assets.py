"""The align-rope assets: bead and outline URDFs load, the tied rope holds still, geometry helpers agree."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.rope import (
    RopeSpec,
    SquareSpec,
    bead_targets,
    bead_urdf,
    rope_curve,
    square_point,
    square_urdf,
    tie_beads,
)
from progport.tasks.geometry import make_pose
from progport.tasks.world import World

ROPE = RopeSpec()
SQUARE = SquareSpec()


def test_bead_urdf_is_a_sphere_drawn_and_colliding(cache: AssetCache, world: World) -> None:
    c = world.client
    body = c.loadURDF(str(bead_urdf(cache, ROPE)), [0.5, 0.0, 0.1])
    assert c.getDynamicsInfo(body, -1)[0] == pytest.approx(ROPE.mass)
    (collision,) = c.getCollisionShapeData(body, -1)
    assert collision[2] == c.GEOM_SPHERE and collision[3][0] == pytest.approx(ROPE.bead_size / 2)
    (visual,) = c.getVisualShapeData(body)
    assert visual[2] == c.GEOM_SPHERE
    assert bead_urdf(cache, ROPE) == bead_urdf(cache, ROPE)  # built once, then reused


def test_square_outline_is_three_flat_bars_without_collision(cache: AssetCache, world: World) -> None:
    c = world.client
    body = c.loadURDF(str(square_urdf(cache, SQUARE)), [0.5, 0.0, 0.0], useFixedBase=True)
    visuals = c.getVisualShapeData(body)
    assert len(visuals) == 3 and all(v[2] == c.GEOM_BOX for v in visuals)
    assert all(v[3][2] == pytest.approx(SQUARE.bar_height) for v in visuals)
    assert c.getCollisionShapeData(body, -1) == ()
    # The open side is +x: the back bar sits at x = -side/2, the side bars are centred on x = 0.
    centres = [v[5] for v in visuals]
    assert max(x for x, _, _ in centres) == pytest.approx(0.0, abs=1e-9)


def test_tied_rope_lies_still_and_keeps_its_length(cache: AssetCache, world: World) -> None:
    c = world.client
    shape = rope_curve(np.random.default_rng(3), ROPE) + np.array([0.5, 0.0])
    urdf = str(bead_urdf(cache, ROPE))
    beads = [c.loadURDF(urdf, [x, y, ROPE.bead_size / 2]) for x, y in shape]
    constraints = tie_beads(c, beads, ROPE)
    assert len(constraints) == ROPE.n_beads - 1
    start = np.array([c.getBasePositionAndOrientation(b)[0] for b in beads])
    world.step(240)
    end = np.array([c.getBasePositionAndOrientation(b)[0] for b in beads])
    assert np.abs(end - start).max() < 1e-3
    spacing = np.linalg.norm(np.diff(end[:, :2], axis=0), axis=1)
    assert np.allclose(spacing, ROPE.spacing, atol=5e-4)


def test_dragging_an_end_pulls_the_whole_rope(cache: AssetCache, world: World) -> None:
    """The constraints transmit a pull: moving bead 0 by 10 cm drags the far end along."""
    c = world.client
    urdf = str(bead_urdf(cache, ROPE))
    beads = [c.loadURDF(urdf, [0.4 + i * ROPE.spacing, 0.0, ROPE.bead_size / 2]) for i in range(ROPE.n_beads)]
    tie_beads(c, beads, ROPE)
    far_start = np.asarray(c.getBasePositionAndOrientation(beads[-1])[0])
    grip = c.createConstraint(beads[0], -1, -1, -1, c.JOINT_FIXED, (0, 0, 0), (0, 0, 0), [0.4, 0.0, 0.005])
    for k in range(1, 201):
        c.changeConstraint(grip, [0.4 - 0.1 * k / 200, 0.0, 0.005], maxForce=50)
        world.step()
    world.step(60)
    far_end = np.asarray(c.getBasePositionAndOrientation(beads[-1])[0])
    assert far_start[0] - far_end[0] > 0.08
    spacing = np.linalg.norm(np.diff([c.getBasePositionAndOrientation(b)[0] for b in beads], axis=0), axis=1)
    assert spacing.max() < ROPE.spacing + 1e-3


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rope_curve_is_evenly_spaced_centred_and_never_touches_itself(seed: int) -> None:
    points = rope_curve(np.random.default_rng(seed), ROPE)
    assert points.shape == (ROPE.n_beads, 2)
    assert np.allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), ROPE.spacing)
    assert np.allclose(points.mean(axis=0), 0.0, atol=1e-12)
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)
    far = np.abs(np.subtract.outer(np.arange(ROPE.n_beads), np.arange(ROPE.n_beads))) >= 2
    assert gaps[far].min() >= 1.5 * ROPE.bead_size


def test_bead_targets_are_spaced_like_the_rope() -> None:
    start, end = np.array([0.4, -0.1]), np.array([0.4, SQUARE.side - 0.1])
    targets = bead_targets(start, end, ROPE.n_beads)
    assert targets.shape == (ROPE.n_beads, 2)
    assert np.allclose(np.linalg.norm(np.diff(targets, axis=0), axis=1), ROPE.spacing, atol=1e-9)
    # A straight rope spans them exactly: its length equals the first-to-last target distance.
    assert np.linalg.norm(targets[-1] - targets[0]) == pytest.approx(ROPE.length)


@settings(max_examples=50, deadline=None)
@given(st.floats(-math.radians(30), math.radians(30)), st.floats(0.35, 0.65), st.floats(-0.3, 0.3))
def test_point_names_agree_with_world_directions(yaw: float, x: float, y: float) -> None:
    """Within the task's yaw range, "front" points have larger x and "left" points smaller y (workspace.DIRECTIONS)."""
    pose = make_pose(x, y, 0.0, yaw)
    p = {
        name: square_point(SQUARE, pose, name)
        for name in ("front left tip", "front right tip", "back left corner", "back right corner")
    }
    assert min(p["front left tip"][0], p["front right tip"][0]) > max(
        p["back left corner"][0], p["back right corner"][0]
    )
    assert p["front left tip"][1] < p["front right tip"][1]
    assert p["back left corner"][1] < p["back right corner"][1]
    assert np.linalg.norm(p["front left tip"] - p["back left corner"]) == pytest.approx(SQUARE.side)
