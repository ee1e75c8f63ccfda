"""Deprecated: ``progport.pipeline.learned_grounding`` (``progport grounding train/eval`` of the learned
grounding). Importing this package or its modules warns.

"Grounding" alone is every grounding backend (``progport.backends.grounding``); this package only trains
and evaluates the learned one, hence its new name.
"""

from __future__ import annotations

import warnings

warnings.warn(
    "progport.pipeline.grounding is deprecated: import progport.pipeline.learned_grounding",
    DeprecationWarning,
    stacklevel=2,
)
