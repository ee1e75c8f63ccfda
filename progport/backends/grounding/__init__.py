"""Grounding backends: ``gt``, ``oracle`` and ``maskclip``, registered in ``GROUNDING``."""

from progport.backends.grounding.base import GROUNDING, Grounding, PrivilegedGrounding, create_grounding

__all__ = ["GROUNDING", "Grounding", "PrivilegedGrounding", "create_grounding"]
