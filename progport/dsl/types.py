"""The value types of the manipulation DSL (paper Table 5): what each operation takes and returns.

``ObjProp``, ``ObjRel`` and ``Action`` are the types of named constants (concept, relation and
action words); ``Object``, ``Goal`` and ``Plan`` are the types of computed values.
"""

from __future__ import annotations

from enum import Enum

from progport.errors import UnknownNameError


class DslType(str, Enum):
    """One DSL type; the value is the name used in signatures, lexicon headers and messages."""

    OBJECT = "Object"
    OBJ_PROP = "ObjProp"
    OBJ_REL = "ObjRel"
    ACTION = "Action"
    GOAL = "Goal"
    PLAN = "Plan"

    def __str__(self) -> str:
        return self.value

    @property
    def is_constant(self) -> bool:
        """True for the types of named constants (written as bare words in programs)."""
        return self in CONSTANT_TYPES

    @classmethod
    def from_name(cls, name: str) -> DslType:
        """Look a type up by its name (``"Object"``); unknown names list the valid ones."""
        for member in cls:
            if member.value == name:
                return member
        valid = ", ".join(m.value for m in cls)
        raise UnknownNameError(f"unknown DSL type {name!r} (valid: {valid})")


CONSTANT_TYPES = frozenset({DslType.OBJ_PROP, DslType.OBJ_REL, DslType.ACTION})
