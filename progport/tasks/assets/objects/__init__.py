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
from progport.tasks.assets.objects.spec import HOUSEHOLD_OBJECTS, ObjectSpec, household_object, object_spec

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
