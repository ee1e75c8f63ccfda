"""Deprecated: ``progport.tasks.demonstrator`` (the generic scripted demonstrator). Importing this warns.

"Oracle" alone names the privileged grounding backend (``--grounding oracle``); the scripted expert
that makes demonstrations is the *demonstrator*.
"""

from __future__ import annotations

import warnings

from progport.tasks.demonstrator import (
    BLADE_HALF,
    assign,
    free_targets,
    interior_pixel,
    pick_place_action,
    place_action,
    push_action,
)

warnings.warn(
    "progport.tasks.oracle is deprecated: import progport.tasks.demonstrator (the same functions)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "BLADE_HALF", "assign", "free_targets", "interior_pixel", "pick_place_action", "place_action", "push_action",
]  # fmt: skip
