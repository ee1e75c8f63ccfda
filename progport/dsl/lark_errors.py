"""Turn Lark parse errors into one readable message: ``where:line:column: what, expected ...`` plus a caret.

Shared by the program reader and the lexicon reader; terminal names map to friendly descriptions
so no ``__ANON`` name ever reaches a user.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken


def caret_context(text: str, line: int, column: int) -> str:
    """The offending line of ``text`` and a caret under ``column`` (both 1-based)."""
    lines = text.splitlines() or [""]
    row = lines[min(max(line, 1), len(lines)) - 1]
    return f"    {row}\n    {' ' * max(column - 1, 0)}^"


def location(source: str | None, line: int, column: int) -> str:
    """``source:line:column`` (or ``line:column`` without a source name)."""
    return f"{source}:{line}:{column}" if source else f"{line}:{column}"


def describe_expected(expected: Iterable[str], names: Mapping[str, str]) -> str:
    """A sorted, friendly list of what the parser expected."""
    table = {"$END": "end of input", **names}
    wanted = sorted({table.get(t, t.lower()) for t in expected})
    return ", ".join(wanted) if wanted else "nothing more"


def describe_lark_error(
    err: UnexpectedInput, text: str, source: str | None, names: Mapping[str, str]
) -> tuple[str, int, int]:
    """Message, line and column for a Lark error raised while parsing ``text``."""
    line = getattr(err, "line", 0) or 0
    column = getattr(err, "column", 0) or 0
    if isinstance(err, UnexpectedEOF) or (isinstance(err, UnexpectedToken) and err.token.type == "$END"):
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        expected = err.expected if isinstance(err, UnexpectedEOF) else err.accepts or err.expected
        what = f"unexpected end of input, expected {describe_expected(expected, names)}"
    elif isinstance(err, UnexpectedToken):
        expected = err.accepts or err.expected
        shown = names.get(err.token.type, err.token.type.lower())
        token = "" if shown.startswith("'") or not str(err.token).strip() else f" {str(err.token)!r}"
        what = f"unexpected {shown}{token}, expected {describe_expected(expected, names)}"
    elif isinstance(err, UnexpectedCharacters):
        pos = err.pos_in_stream if err.pos_in_stream is not None else -1
        char = text[pos] if 0 <= pos < len(text) else "?"
        what = f"unexpected character {char!r}"
        if err.allowed:
            what += f", expected {describe_expected(err.allowed, names)}"
    else:  # pragma: no cover - Lark has no other subclasses today
        what = str(err).splitlines()[0]
    return f"{location(source, line, column)}: {what}\n{caret_context(text, line, column)}", line, column
