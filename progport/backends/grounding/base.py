"""The grounding-backend registry: one concept word -> a soft mask over the heightmap.

Backends implement ``progport.dsl.grounding.Grounding`` (vision only) or ``PrivilegedGrounding``
(reads the simulator) and register in ``GROUNDING`` (entry-point group ``progport.grounding``) exactly
as third-party plugins do. Each declares its options as a pydantic model (``Options``): unknown or
bad options are a ``ConfigError`` naming the backend, checked before anything is built.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from progport.backends.options import validated_options
from progport.dsl.grounding import AnyGrounding, Grounding, PrivilegedGrounding
from progport.registry import Registry

GroundingClass = type[Grounding] | type[PrivilegedGrounding]
GROUNDING: Registry[GroundingClass] = Registry("grounding backend", "progport.grounding")

__all__ = ["GROUNDING", "Grounding", "PrivilegedGrounding", "create_grounding"]


def create_grounding(name: str, options: Mapping[str, Any] | None = None) -> AnyGrounding:
    """Instantiate the grounding backend registered as ``name`` with its validated options."""
    cls = GROUNDING.get(name)
    return cls(validated_options(cls, f"grounding backend {name!r}", options))  # type: ignore[call-arg]
