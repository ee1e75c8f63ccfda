"""Deprecated: ``progport.ccg.user_lexicon`` (user lexicons of the words bootstrapping inferred). Importing
this warns.

"Learned" alone names the learned grounding (``--grounding learned``, ``progport.backends.grounding.learned``);
the words the parser kept are a *user lexicon*. The file format (``progport-learned-lexicon``), the
functions' names and the CLI flags are unchanged.
"""

from __future__ import annotations

import warnings

from progport.ccg.user_lexicon import (
    FORMAT,
    VERSION,
    LearnedLexicon,
    LearnedWord,
    check_learned,
    load_with_learned,
    merged,
    read_learned,
    update_learned,
    writable_problem,
    write_learned,
)

warnings.warn(
    "progport.ccg.learned is deprecated: import progport.ccg.user_lexicon (the same names)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "FORMAT", "VERSION", "LearnedLexicon", "LearnedWord", "check_learned", "load_with_learned", "merged",
    "read_learned", "update_learned", "writable_problem", "write_learned",
]  # fmt: skip
