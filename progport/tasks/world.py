"""The physics world: one PyBullet DIRECT client per env (plus a kinematic twin for IK) and the table.

``reset`` clears everything and rebuilds the table, so body ids and contact state are identical for
identical episode seeds. Physics parameters are fixed (240 Hz, deterministic overlapping pairs).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from progport.core import workspace as ws
from progport.tasks.client import Client

TABLE_RGBA = (0.16, 0.16, 0.17, 1.0)


@dataclass(frozen=True)
class PhysicsConfig:
    """Simulation rate and solver settings."""

    hz: int = 240
    solver_iterations: int = 20  # PyBullet's default 50 costs 1.8x more per step in the 50-block piles
    gravity: float = -9.8
    settle_speed: float = 0.02  # m/s (and 10x that in rad/s) below which a body counts as at rest
    settle_steps: int = 120  # at most this many steps to wait for bodies to come to rest


def connect() -> Client:
    """A new PyBullet client in DIRECT mode (never the implicit default client).

    PyBullet's C code prints "argv[0]=" on stdout when connecting; it is silenced so that commands
    whose stdout is machine-readable (``progport demos --json``) stay clean.
    """
    with _silenced_stdout():
        return Client()


@contextlib.contextmanager
def _silenced_stdout() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null for the duration (C-level prints included)."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no usable stdout (e.g. closed): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        _flush_c_stdio()  # C stdio buffers a pipe: drop what PyBullet printed before fd 1 comes back
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdio() -> None:
    """``fflush(NULL)`` in the C library, so buffered C-level prints go where fd 1 points now."""
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


class World:
    """A DIRECT client holding the table; bodies are added by the scene and the robot."""

    def __init__(self, config: PhysicsConfig | None = None, table_visual: bool = True) -> None:
        """``table_visual=False`` leaves the table invisible (the fast renderer paints it instead)."""
        self.config = config or PhysicsConfig()
        self.table_visual = table_visual
        self.client = connect()
        self.twin = connect()  # kinematics only: never stepped
        self.table = -1
        self.steps = 0

    def reset(self) -> None:
        """Empty the physics client and add the table plane (body id 0); the IK twin keeps its arms."""
        c, cfg = self.client, self.config
        c.resetSimulation()
        c.setPhysicsEngineParameter(
            fixedTimeStep=1.0 / cfg.hz,
            numSolverIterations=cfg.solver_iterations,
            deterministicOverlappingPairs=1,
            enableConeFriction=0,  # the pyramid approximation lets pushed small blocks come to rest
        )
        c.setGravity(0, 0, cfg.gravity)
        # A thick box, not a plane: small blocks pressed into a plane by the spatula stay sunk and rock.
        slab = c.createCollisionShape(
            c.GEOM_BOX, halfExtents=[1.0, 1.0, 0.05], collisionFramePosition=[0.5, 0, -0.05]
        )
        # Without a visual shape PyBullet would draw the collision plane, so the invisible table
        # gets a tiny visual far below the cameras' depth range.
        visual = c.createVisualShape(c.GEOM_BOX, halfExtents=[1e-3] * 3, visualFramePosition=[0, 0, -5])
        if self.table_visual:
            half = [0.5 * (ws.X_MAX - ws.X_MIN) + 0.01, 0.5 * (ws.Y_MAX - ws.Y_MIN) + 0.01, 0.0005]
            centre = [0.5 * (ws.X_MIN + ws.X_MAX), 0.5 * (ws.Y_MIN + ws.Y_MAX), -0.0005]
            visual = c.createVisualShape(
                c.GEOM_BOX, halfExtents=half, visualFramePosition=centre, rgbaColor=TABLE_RGBA
            )
        self.table = c.createMultiBody(0, slab, visual, basePosition=[0, 0, 0])
        c.changeDynamics(self.table, -1, lateralFriction=0.5)
        self.steps = 0

    def step(self, n: int = 1) -> None:
        """Advance the simulation ``n`` fixed steps."""
        for _ in range(n):
            self.client.stepSimulation()
        self.steps += n

    def moving(self, bodies: list[int]) -> bool:
        """Whether any of ``bodies`` moves faster than the rest threshold."""
        limit = self.config.settle_speed
        for body in bodies:
            lin, ang = self.client.getBaseVelocity(body)
            if max(abs(v) for v in lin) > limit or max(abs(v) for v in ang) > 10 * limit:
                return True
        return False

    def settle(self, bodies: list[int], max_steps: int | None = None, check_every: int = 4) -> int:
        """Step until ``bodies`` are at rest or ``max_steps`` pass; returns the steps taken.

        Bodies at rest are then put to sleep (Bullet wakes them when something touches them), so a
        pile of 50 resting blocks costs nothing while the arm pushes a few of them.
        """
        limit = self.config.settle_steps if max_steps is None else max_steps
        used = 0
        while used < limit:
            self.step(check_every)
            used += check_every
            if not self.moving(bodies):
                break
        for body in bodies:
            if not self.moving([body]):
                self.client.changeDynamics(body, -1, activationState=self.client.ACTIVATION_STATE_SLEEP)
        return used

    def close(self) -> None:
        """Disconnect both clients."""
        self.client.close()
        self.twin.close()

    def body_pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Base position and orientation of a body."""
        pos, orn = self.client.getBasePositionAndOrientation(body)
        return np.asarray(pos), np.asarray(orn)
