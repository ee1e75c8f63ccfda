"""progport's household object set: 40 recognisable objects built from coloured primitives.

Each builder module registers its objects in ``HOUSEHOLD_OBJECTS`` (see ``spec``); ``object_urdf``
writes one into the asset cache. ``user_meshes`` loads a user's mesh folder in CLIPort's layout instead.
"""

from progport.tasks.assets.objects import (
    apparel,
    electronics,
    figures,
    kitchenware,
    packaged,
    supplies,
    tools,
    toys,
)
from progport.tasks.assets.objects.spec import HOUSEHOLD_OBJECTS, ObjectSpec, household_object

__all__ = [
    "HOUSEHOLD_OBJECTS",
    "ObjectSpec",
    "apparel",
    "electronics",
    "figures",
    "household_object",
    "kitchenware",
    "object_spec",
    "packaged",
    "supplies",
    "tools",
    "toys",
]


def object_spec(name: str) -> ObjectSpec:
    """The spec of household object ``name`` (unknown names raise ``UnknownNameError`` with the choices).

    Here, where every builder module is imported (so registered), not in ``spec``, which would have
    to import this package back.
    """
    return HOUSEHOLD_OBJECTS.get(name)
