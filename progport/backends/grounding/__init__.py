"""Grounding backends: ``gt``, ``oracle`` and ``maskclip``, registered in ``GROUNDING``."""

from progport.backends.grounding.base import GROUNDING, GroundingBackend, create_grounding

__all__ = ["GROUNDING", "GroundingBackend", "create_grounding"]
