"""Spatial words computed from geometry: descriptors that select instances, relations between sets.

Directions follow ``progport.core.workspace.DIRECTIONS`` (as seen from across the table). A
descriptor used as a filter ("the left box") keeps the extreme instance along its direction;
"middle" keeps the instance nearest the centre of all instances. ``relate(x, y, rel)`` keeps the
instances of x lying on side ``rel`` of y's centroid.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from progport.core.workspace import DIRECTIONS
from progport.dsl.objects import Instance, ObjectSet
from progport.registry import Registry

Selector = Callable[[tuple[Instance, ...]], list[Instance]]
DESCRIPTORS: Registry[Selector] = Registry("spatial descriptor")
RELATIONS: Registry[Callable[[Instance, tuple[float, float]], bool]] = Registry("spatial relation")


def _projection(inst: Instance, direction: tuple[float, float]) -> float:
    return inst.x * direction[0] + inst.y * direction[1]


def _extreme(direction: tuple[float, float]) -> Selector:
    def select(instances: tuple[Instance, ...]) -> list[Instance]:
        return [max(instances, key=lambda inst: _projection(inst, direction))]

    return select


def _side(direction: tuple[float, float]) -> Callable[[Instance, tuple[float, float]], bool]:
    def holds(inst: Instance, ref: tuple[float, float]) -> bool:
        return (inst.x - ref[0]) * direction[0] + (inst.y - ref[1]) * direction[1] > 0.0

    return holds


for _word, _direction in DIRECTIONS.items():
    DESCRIPTORS.add(_word, _extreme(_direction))
    RELATIONS.add(_word, _side(_direction))


@DESCRIPTORS.register("middle")
def _middle(instances: tuple[Instance, ...]) -> list[Instance]:
    """The instance nearest the mean position of all instances."""
    centre = np.mean([[inst.x, inst.y] for inst in instances], axis=0)
    return [min(instances, key=lambda inst: float(np.hypot(inst.x - centre[0], inst.y - centre[1])))]


def is_spatial(word: str) -> bool:
    """Whether ``word`` is a spatial descriptor the executor computes geometrically."""
    return word in DESCRIPTORS


def select(objects: ObjectSet, word: str) -> ObjectSet:
    """``filter(x, word)`` for a spatial word: keep the instance(s) of x it picks out."""
    instances = objects.instances
    if not instances:
        return objects
    return objects.keep(DESCRIPTORS.get(word)(instances))


def relate(objects: ObjectSet, reference: ObjectSet, relation: str) -> ObjectSet:
    """``relate(x, y, rel)``: the instances of x in relation ``rel`` to y (by y's centroid)."""
    holds = RELATIONS.get(relation)
    if reference.empty:
        return ObjectSet(np.zeros_like(objects.mask))
    ref = reference.centroid()
    return objects.keep([inst for inst in objects.instances if holds(inst, ref)])
