"""JSON in and out: the one reader of text from a user or a file (nesting bounded, refusals name the
source) and a writer that never emits NaN or Infinity.

``json.loads`` recurses once per nesting level, so 50,000 nested brackets in an option value or a file
read back raise ``RecursionError`` (a traceback, not a message). ``loads`` counts the nesting first with
a cheap scan (strings skipped) and refuses text nested deeper than ``MAX_DEPTH``; no file progport
writes comes near it. Invalid JSON still raises ``json.JSONDecodeError`` (a ``ValueError``) as before,
so callers keep their own message for it.
"""

from __future__ import annotations

import json
import math
import re
from itertools import accumulate
from typing import Any, Final

from progport.errors import DataError, ProgportError

MAX_DEPTH: Final = 64  # nesting levels of arrays and objects
_STRINGS: Final = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS: Final = re.compile(r"[\[\]{}]")
_STEP: Final = {"[": 1, "{": 1, "]": -1, "}": -1}


def nesting_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in JSON ``text`` (brackets inside strings not counted)."""
    brackets = _BRACKETS.findall(_STRINGS.sub("", text))
    return max(accumulate(_STEP[b] for b in brackets), default=0)


def loads(text: str | bytes, where: str, error: type[ProgportError] = DataError) -> Any:
    """``json.loads(text)``, refusing nesting deeper than ``MAX_DEPTH`` with one ``error`` naming ``where``
    (a file or an option); invalid JSON raises ``json.JSONDecodeError``."""
    scanned = text.decode("utf-8", errors="replace") if isinstance(text, bytes) else text
    few = scanned.count("[") + scanned.count("{") <= MAX_DEPTH  # cannot be too deep: no scan
    if not few and nesting_depth(scanned) > MAX_DEPTH:
        raise error(f"{where}: JSON nested more than {MAX_DEPTH} levels deep")
    try:
        return json.loads(text)
    except RecursionError:  # a last resort: the scan above should have refused it
        raise error(f"{where}: JSON nested too deeply to read") from None


def dumps(value: Any, **options: Any) -> str:
    """``json.dumps`` that never writes ``NaN`` or ``Infinity`` (not JSON; a strict reader refuses the
    line): a non-finite float is written as ``null``. ``options`` go to ``json.dumps``."""
    try:
        return json.dumps(value, allow_nan=False, **options)
    except ValueError:  # a non-finite float somewhere (or a circular reference: raised again below)
        return json.dumps(_finite(value), allow_nan=False, **options)


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (lists, tuples and dicts walked)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(item) for item in value]
    return value
