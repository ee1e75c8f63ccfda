"""The fixed brown container that packing-boxes-pairs and the packing-objects tasks pack into."""

from __future__ import annotations

from progport.tasks.assets.containers import container_size, container_urdf
from progport.tasks.geometry import Pose
from progport.tasks.scene import Scene


def add_brown_box(scene: Scene, interior: tuple[float, float, float], pose: Pose) -> int:
    """Add an open brown box with ``interior`` extents (x, y, wall height) at ``pose``; returns its body."""
    return scene.add(
        container_urdf(scene.assets, interior),
        pose,
        name="brown box",
        category="box",
        concepts={"box", "brown"},
        color="brown",
        size=container_size(interior),
        fixed=True,
    )
