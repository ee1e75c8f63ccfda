"""Reading the text forms of the CCG: lexicon files, categories and terms (Lark grammar ``lexicon.lark``).

A Lark ``Transformer`` (methods named after grammar rules) turns the parse tree into statements;
names in terms are then resolved to de Bruijn variables, DSL operations or constants. Every error
is a ``CcgSyntaxError`` with line:column and a caret; a lexicon file's errors are all collected
(``CcgSyntaxErrors``). Terms, categories and types nested deeper than ``MAX_NESTING`` are refused
before they are built, since building and checking them recurses once per level.
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

from lark import Lark, Token, Transformer, Tree, v_args
from lark.exceptions import UnexpectedInput, VisitError
from lark.tree import Meta

from progport.ccg.categories import AtomicCategory, Category, Functor, Slash
from progport.ccg.semantics import WORD, App, Const, Lam, Op, Term, Var
from progport.ccg.semtypes import Arrow, SemType
from progport.dsl.lark_errors import caret_context, describe_lark_error, location
from progport.dsl.signatures import SIGNATURES
from progport.dsl.types import DslType
from progport.errors import ProgportError, UnknownNameError

TERMINAL_NAMES = {
    "NAME": "name",
    "STRING": "quoted word",
    "NUMBER": "number",
    "WORD_SLOT": "$WORD",
    "SLASH": "'/'",
    "BACKSLASH": "'\\'",
    "_KW_CATEGORY": "'category'",
    "_KW_FAMILY": "'family'",
    "_KW_EMPTY": "'empty'",
    "_KW_LAMBDA": "'lambda'",
    "_DEFINE": "':='",
    "_COLON": "':'",
    "_ARROW": "'->'",
    "_AT": "'@'",
    "_DOT": "'.'",
    "_COMMA": "','",
    "_LPAR": "'('",
    "_RPAR": "')'",
    "_LSQB": "'['",
    "_RSQB": "']'",
    "_NL": "end of line",
}


MAX_NESTING = 64
"""Deepest nesting allowed in a term, category or semantic type (the shipped lexicon needs 6).

Loading, type-checking and combining meanings recurse once or a few times per level, so a much
deeper one would exhaust Python's stack; it is reported as a syntax error instead. A lambda, a call
and a pair of parentheses each add a level; so does each argument of a lambda variable's call
(``g(a, b)`` is ``g(a)(b)``) and each slash of a category (``N/N/N`` is ``(N/N)/N``).
"""


class CcgSyntaxError(ProgportError, ValueError):
    """Malformed lexicon, category or term text; the message has (file:)line:column and a caret."""

    def __init__(self, message: str, line: int = 0, column: int = 0) -> None:
        super().__init__(message)
        self.line = line
        self.column = column


class CcgSyntaxErrors(CcgSyntaxError):
    """Every syntax error of one lexicon text, in line order; it reads as the first one."""

    def __init__(self, errors: Sequence[CcgSyntaxError]) -> None:
        first = errors[0]
        super().__init__(str(first), first.line, first.column)
        self.errors = list(errors)


@dataclass(frozen=True)
class Pos:
    """A 1-based line and column in the source text."""

    line: int
    column: int


# --- raw syntax produced by the transformer (names not yet resolved) ----------------------------


@dataclass(frozen=True)
class RawName:
    """A name in a term, not yet resolved to a variable, operation or constant."""

    name: str
    pos: Pos


@dataclass(frozen=True)
class RawString:
    """A quoted constant."""

    value: str


@dataclass(frozen=True)
class RawSlot:
    """``$WORD``."""

    pos: Pos


@dataclass(frozen=True)
class RawLam:
    """``lambda name. body``."""

    name: str
    body: RawTerm
    pos: Pos


@dataclass(frozen=True)
class RawApply:
    """``head(args)``: an operation call or an application."""

    head: RawTerm
    args: tuple[RawTerm, ...]
    pos: Pos


RawTerm = RawName | RawString | RawSlot | RawLam | RawApply


@dataclass(frozen=True)
class RawPrim:
    """A primitive category name with its position (and feature value, ``N[sg]``)."""

    name: str
    pos: Pos
    feature: str | None = None


@dataclass(frozen=True)
class RawFunctor:
    """``result/arg`` or ``result\\arg`` with the slash's position."""

    result: RawCategory
    slash: Slash
    arg: RawCategory
    pos: Pos


RawCategory = RawPrim | RawFunctor


# --- statements of a lexicon file ----------------------------------------------------------------


@dataclass(frozen=True)
class CategoryDecl:
    """``category NAME : Type`` (``category NAME[num] : Type``: it has a number feature)."""

    name: str
    semtype: SemType
    pos: Pos
    feature: str | None = None
    feature_pos: Pos | None = None


@dataclass(frozen=True)
class FamilyDecl:
    """``family NAME := category : term``."""

    name: str
    category: RawCategory
    term: RawTerm
    pos: Pos


@dataclass(frozen=True)
class Direct:
    """Right-hand side ``category : term``."""

    category: RawCategory
    term: RawTerm


@dataclass(frozen=True)
class FamilyUse:
    """Right-hand side ``family`` or ``family(constant)``."""

    family: str
    constant: str | None
    pos: Pos


@dataclass(frozen=True)
class EmptyRhs:
    """Right-hand side ``empty``."""


@dataclass(frozen=True)
class EntryDecl:
    """``word, "a phrase" := rhs @ weight``."""

    words: tuple[tuple[str, Pos], ...]
    rhs: Direct | FamilyUse | EmptyRhs
    weight: float
    weight_pos: Pos | None
    pos: Pos


Statement = CategoryDecl | FamilyDecl | EntryDecl


def _pos(meta: Meta | Token) -> Pos:
    return Pos(getattr(meta, "line", 0) or 0, getattr(meta, "column", 0) or 0)


class _Failure(Exception):
    """Raised inside the transformer; carries a message and a position."""

    def __init__(self, message: str, pos: Pos) -> None:
        super().__init__(message)
        self.pos = pos


@v_args(inline=True)
class _ToStatements(Transformer[Token, Any]):
    """Parse tree -> statements and raw categories/terms (one method per grammar rule)."""

    def lexicon(self, *statements: Statement) -> list[Statement]:
        return list(statements)

    @v_args(meta=True, inline=True)
    def category_decl(self, meta: Meta, name: Token, *rest: Any) -> CategoryDecl:
        feature: tuple[str, Pos] | None = rest[0] if len(rest) == 2 else None
        semtype: SemType = rest[-1]
        if feature is None:
            return CategoryDecl(str(name), semtype, _pos(meta))
        return CategoryDecl(str(name), semtype, _pos(meta), feature[0], feature[1])

    def semtype(self, first: SemType, rest: SemType | None = None) -> SemType:
        return first if rest is None else Arrow(first, rest)

    def type_name(self, name: Token) -> SemType:
        try:
            return DslType.from_name(str(name))
        except UnknownNameError as err:
            raise _Failure(str(err), _pos(name)) from None

    @v_args(meta=True, inline=True)
    def family_decl(self, meta: Meta, name: Token, category: RawCategory, term: RawTerm) -> FamilyDecl:
        return FamilyDecl(str(name), category, term, _pos(meta))

    @v_args(meta=True, inline=True)
    def entry(
        self, meta: Meta, words: list[tuple[str, Pos]], rhs: Direct | FamilyUse | EmptyRhs, weight: Any = None
    ) -> EntryDecl:
        value, wpos = weight if weight is not None else (1.0, None)
        return EntryDecl(tuple(words), rhs, value, wpos, _pos(meta))

    def words(self, *words: tuple[str, Pos]) -> list[tuple[str, Pos]]:
        return list(words)

    def word(self, tok: Token) -> tuple[str, Pos]:
        text = json.loads(str(tok)) if tok.type == "STRING" else str(tok)
        return str(text), _pos(tok)

    def direct(self, category: RawCategory, term: RawTerm) -> Direct:
        return Direct(category, term)

    @v_args(meta=True, inline=True)
    def family_use(self, meta: Meta, name: Token, constant: str | None = None) -> FamilyUse:
        return FamilyUse(str(name), constant, _pos(meta))

    def constant_arg(self, tok: Token) -> str:
        return str(json.loads(str(tok))) if tok.type == "STRING" else str(tok)

    def empty_rhs(self) -> EmptyRhs:
        return EmptyRhs()

    def weight(self, tok: Token) -> tuple[float, Pos]:
        return float(str(tok)), _pos(tok)

    def category(self, first: RawCategory, *rest: Any) -> RawCategory:
        cat = first
        for slash_tok, arg in zip(rest[::2], rest[1::2], strict=True):
            slash: Slash = "/" if str(slash_tok) == "/" else "\\"
            cat = RawFunctor(cat, slash, arg, _pos(slash_tok))
        return cat

    def prim(self, name: Token, feature: tuple[str, Pos] | None = None) -> RawPrim:
        return RawPrim(str(name), _pos(name), None if feature is None else feature[0])

    def feature(self, tok: Token) -> tuple[str, Pos]:
        return str(tok), _pos(tok)

    @v_args(meta=True, inline=True)
    def lam(self, meta: Meta, name: Token, body: RawTerm) -> RawLam:
        return RawLam(str(name), body, _pos(meta))

    @v_args(meta=True, inline=True)
    def apply(self, meta: Meta, head: RawTerm, *args: RawTerm) -> RawApply:
        return RawApply(head, tuple(args), _pos(meta))

    def name(self, tok: Token) -> RawName:
        return RawName(str(tok), _pos(tok))

    def string(self, tok: Token) -> RawString:
        return RawString(str(json.loads(str(tok))))

    def slot(self, tok: Token) -> RawSlot:
        return RawSlot(_pos(tok))


@cache
def _parser() -> Lark:
    grammar = resources.files("progport.ccg").joinpath("lexicon.lark").read_text(encoding="utf-8")
    return Lark(
        grammar,
        parser="lalr",
        start=["lexicon", "category", "term"],
        propagate_positions=True,
        maybe_placeholders=False,
    )


_NESTED_KINDS = {"lam": "term", "apply": "term", "category": "category", "semtype": "semantic type"}
_SLASHES = ("SLASH", "BACKSLASH")


def _nesting(root: Tree[Token]) -> dict[int, int]:
    """Nesting depth (see ``MAX_NESTING``) of every subtree of ``root``, by ``id``; iterative, as
    the tree may be far deeper than Python's stack."""
    depth: dict[int, int] = {}
    stack: list[tuple[Tree[Token], bool]] = [(root, False)]
    while stack:
        node, ready = stack.pop()
        subtrees = [c for c in node.children if isinstance(c, Tree)]
        if not ready:
            stack.append((node, True))
            stack.extend((c, False) for c in subtrees)
            continue
        levels = 1 + max((depth[id(c)] for c in subtrees), default=0)
        if node.data == "category":  # left-associative slashes nest: N/N/N is (N/N)/N
            levels += sum(1 for c in node.children if isinstance(c, Token) and c.type in _SLASHES)
        elif node.data == "apply":  # a lambda variable's call is curried: g(a, b) is g(a)(b)
            head = node.children[0]
            is_op = isinstance(head, Tree) and head.data == "name" and str(head.children[0]) in SIGNATURES
            levels += 0 if is_op else len(node.children) - 1
        depth[id(node)] = levels
    return depth


def _too_deep(root: Tree[Token], source: str | None, line: int | None = None) -> CcgSyntaxError | None:
    """An error for the first (outermost) term, category or type nested deeper than ``MAX_NESTING``.

    ``line``: the line number to report when ``root`` was parsed from that line alone.
    """
    depth = _nesting(root)
    if depth[id(root)] <= MAX_NESTING:
        return None
    stack = [root]
    while stack:
        node = stack.pop()
        levels = depth[id(node)]
        if levels <= MAX_NESTING:
            continue  # nothing inside is deeper
        kind = _NESTED_KINDS.get(str(node.data))
        if kind is not None:
            meta = node.meta
            row = line if line is not None else getattr(meta, "line", 1)
            column = getattr(meta, "column", 1)
            return CcgSyntaxError(
                f"{location(source, row, column)}: {kind} nested too deeply: {levels} levels "
                f"(at most {MAX_NESTING})",
                row,
                column,
            )
        stack.extend(reversed([c for c in node.children if isinstance(c, Tree)]))
    return None


def parse_text(text: str, start: str, source: str | None = None) -> Any:
    """Parse ``text`` from rule ``start`` and transform it; errors become ``CcgSyntaxError``."""
    try:
        tree = _parser().parse(text, start=start)
    except UnexpectedInput as err:
        message, line, column = describe_lark_error(err, text, source, TERMINAL_NAMES)
        raise CcgSyntaxError(message, line, column) from None
    deep = _too_deep(tree, source)
    if deep is not None:
        raise deep
    try:
        return _ToStatements().transform(tree)
    except VisitError as err:
        failure = err.orig_exc
        if isinstance(failure, _Failure):
            raise fail(failure.args[0], failure.pos, text, source) from None
        raise


def _line_error(text: str, row: str, number: int, source: str | None) -> CcgSyntaxError | None:
    """The syntax error of line ``number`` of a lexicon ``text`` (``row``, with its newline), if any.

    A statement never spans lines (the grammar separates statements by newlines and allows none
    inside one), so parsing a line alone finds the error the whole text would report there.
    """
    try:
        tree = _parser().parse(row, start="lexicon")
    except UnexpectedInput as err:
        message, _, column = describe_lark_error(err, row, None, TERMINAL_NAMES)
        prefix = f"{location(None, 1, column)}: "  # the line alone is line 1: say where it is
        what = message[len(prefix) :] if message.startswith(prefix) else message.split(": ", 1)[-1]
        return CcgSyntaxError(f"{location(source, number, column)}: {what}", number, column)
    deep = _too_deep(tree, source, number)
    if deep is not None:
        return deep
    try:
        _ToStatements().transform(tree)
    except VisitError as err:
        failure = err.orig_exc
        if isinstance(failure, _Failure):
            return fail(failure.args[0], Pos(number, failure.pos.column), text, source)
        raise
    return None


def fail(message: str, pos: Pos, text: str, source: str | None) -> CcgSyntaxError:
    """A ``CcgSyntaxError`` at ``pos`` with location prefix and caret context."""
    return CcgSyntaxError(
        f"{location(source, pos.line, pos.column)}: {message}\n{caret_context(text, pos.line, pos.column)}",
        pos.line,
        pos.column,
    )


# --- resolution ----------------------------------------------------------------------------------


def build_category(raw: RawCategory) -> Category:
    """Category from raw syntax (primitive names are checked by the lexicon loader)."""
    if isinstance(raw, RawPrim):
        return AtomicCategory(raw.name, raw.feature)
    return Functor(build_category(raw.result), raw.slash, build_category(raw.arg))


def category_primitives(raw: RawCategory) -> list[RawPrim]:
    """The primitive occurrences of a raw category, left to right (for position-aware checks)."""
    if isinstance(raw, RawPrim):
        return [raw]
    return category_primitives(raw.result) + category_primitives(raw.arg)


def build_term(raw: RawTerm, allow_slot: bool) -> Term:
    """Resolve names: bound names become variables, call heads DSL operations, other names constants."""
    return _resolve(raw, [], allow_slot)


def _resolve(raw: RawTerm, scope: list[str], allow_slot: bool) -> Term:
    if isinstance(raw, RawName):
        if raw.name in scope:
            depth = len(scope) - 1 - scope[::-1].index(raw.name)
            return Var(len(scope) - 1 - depth, raw.name)
        return Const(raw.name)
    if isinstance(raw, RawString):
        return Const(raw.value)
    if isinstance(raw, RawSlot):
        if not allow_slot:
            raise _Failure("$WORD is only allowed in family templates", raw.pos)
        return WORD
    if isinstance(raw, RawLam):
        if raw.name in SIGNATURES or raw.name == "empty":
            raise _Failure(f"{raw.name!r} is a reserved name and cannot be a lambda variable", raw.pos)
        return Lam(_resolve(raw.body, [*scope, raw.name], allow_slot), raw.name)
    head = raw.head
    args = [_resolve(a, scope, allow_slot) for a in raw.args]
    if isinstance(head, RawName) and head.name not in scope:
        if head.name in SIGNATURES:
            return Op(head.name, tuple(args))
        close = difflib.get_close_matches(head.name, list(SIGNATURES), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise _Failure(
            f"unknown DSL operation {head.name!r}{hint} (valid: {', '.join(SIGNATURES)}; "
            "only operations and lambda variables can be called)",
            head.pos,
        )
    if not args:
        raise _Failure("a function call needs at least one argument", raw.pos)
    term = _resolve(head, scope, allow_slot)
    for arg in args:
        term = App(term, arg)
    return term


def read_category(text: str) -> Category:
    """Read one category, e.g. ``(S/PP)/NP``."""
    return build_category(parse_text(text, "category"))


def read_term(text: str, allow_slot: bool = True) -> Term:
    """Read one term, e.g. ``lambda x. filter(x, red)``."""
    raw = parse_text(text, "term")
    try:
        return build_term(raw, allow_slot)
    except _Failure as failure:
        raise fail(failure.args[0], failure.pos, text, None) from None


def parse_category(text: str) -> Category:
    """Read a category such as ``(S/PP)/NP`` or ``S/PP/NP`` (slashes associate to the left).

    Reading lives here, not in ``categories``, which the reader imports (no circle).
    """
    return read_category(text)


def parse_term(text: str) -> Term:
    """Read a term such as ``lambda x. filter(x, red)`` (the names are resolved as in a lexicon)."""
    return read_term(text)


def read_statements(text: str, source: str | None = None) -> list[Statement]:
    """Parse a lexicon file into its statements (names inside terms are resolved by the loader).

    A text with syntax errors raises ``CcgSyntaxErrors`` with all of them, one per bad line.
    """
    try:
        result: list[Statement] = parse_text(text, "lexicon", source)
    except CcgSyntaxError as first:  # find every error: line by line
        rows = text.split("\n")
        errors = [
            found
            for number, row in enumerate(rows, 1)
            if (found := _line_error(text, row if number == len(rows) else row + "\n", number, source))
        ]
        raise CcgSyntaxErrors(errors or [first]) from None
    return result


def resolve_term(raw: RawTerm, allow_slot: bool, text: str, source: str | None) -> Term:
    """``build_term`` with errors located in ``source``."""
    try:
        return build_term(raw, allow_slot)
    except _Failure as failure:
        raise fail(failure.args[0], failure.pos, text, source) from None
