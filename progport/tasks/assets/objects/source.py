"""Where the packing tasks get household objects from: the built-in set or a user's CLIPort mesh folder.

An ``ObjectSource`` lists the names of a split and sizes an object for a container slot, returning a
``Fitted`` object (URDF, load scale, extents, rest height, yaw offset). ``object_source`` picks the
user's folder when one is given (task option) or named by ``$PROGPORT_OBJECT_MESHES``, else the
built-in set, so the same task code runs on either.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from progport.core.vocabulary import objects_for
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.objects import object_spec
from progport.tasks.assets.objects.slots import Slot
from progport.tasks.assets.objects.spec import name_color, name_concepts
from progport.tasks.assets.objects.user_meshes import (
    MeshFolder,
    mesh_folder_from_env,
    open_mesh_folder,
    scale_for,
)
from progport.tasks.assets.objects.writer import object_urdf

FILL = 0.9  # fraction of a slot's sides a built-in object may cover
MIN_SCALE = 0.4


@dataclass(frozen=True)
class Fitted:
    """An object ready to load: ``urdf`` with ``globalScaling=scale``; ``size`` its extents (m) at that scale.

    ``rest_z`` is the height of the body origin when it rests on the table; ``yaw`` is added to a slot's
    yaw so the object's long side lies along the slot's long side.
    """

    name: str
    urdf: Path
    scale: float
    size: tuple[float, float, float]
    rest_z: float
    yaw: float = 0.0

    @property
    def concepts(self) -> frozenset[str]:
        return name_concepts(self.name)

    @property
    def color(self) -> str | None:
        return name_color(self.name)


class ObjectSource(Protocol):
    """A named object collection with a seen/unseen split."""

    def names(self, split: str) -> tuple[str, ...]:
        """Object names used by ``split``."""
        ...

    def fit(self, name: str, slot: Slot, cache: AssetCache) -> Fitted:
        """``name`` sized for ``slot``."""
        ...

    def footprint(self, name: str) -> float:
        """A size measure (m^2 or comparable) used to give bigger objects bigger slots."""
        ...


class BuiltinObjects:
    """progport's own household objects, shrunk (never grown) so the footprint fits the slot."""

    def names(self, split: str) -> tuple[str, ...]:
        return objects_for(split)

    def footprint(self, name: str) -> float:
        size = object_spec(name).size
        return size[0] * size[1]

    def fit(self, name: str, slot: Slot, cache: AssetCache) -> Fitted:
        spec = object_spec(name)
        long, short = max(spec.size[:2]), min(spec.size[:2])
        scale = min(1.0, FILL * slot.long_side / long, FILL * min(slot.size) / short)
        scale = max(MIN_SCALE, round(scale, 3))
        size = (spec.size[0] * scale, spec.size[1] * scale, spec.size[2] * scale)
        yaw = 0.0 if spec.size[0] >= spec.size[1] else math.pi / 2
        return Fitted(name, object_urdf(name, cache), scale, size, size[2] / 2, yaw)


@dataclass(frozen=True)
class UserObjects:
    """A user's CLIPort-layout mesh folder, scaled as CLIPort scales its Google objects (5 x slot side)."""

    folder: MeshFolder

    def names(self, split: str) -> tuple[str, ...]:
        return self.folder.names_for(split)

    def footprint(self, name: str) -> float:
        return 0.0  # CLIPort scales every mesh to its slot; any pairing works

    def fit(self, name: str, slot: Slot, cache: AssetCache) -> Fitted:
        scale = scale_for(slot.long_side)
        urdf = self.folder.urdf(name, cache)
        low, _ = self.folder.bounds(name, cache)
        return Fitted(name, urdf, scale, self.folder.size(name, scale, cache), -low[2] * scale + 0.002)


def object_source(meshes: str | os.PathLike[str] | None = None) -> ObjectSource:
    """The user's folder ``meshes`` if given, else ``$PROGPORT_OBJECT_MESHES`` if set, else the built-in set."""
    folder = open_mesh_folder(meshes) if meshes is not None else mesh_folder_from_env()
    return BuiltinObjects() if folder is None else UserObjects(folder)
