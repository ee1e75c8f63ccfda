"""Syntactic categories of the CCG: primitives (``N``, ``NP``, ``S``) and functors (``(S/PP)/NP``).

Categories are immutable and hashable (hash cached). ``conj`` (coordinating words) and ``empty``
(function words that vanish) are built-in primitives without a semantic type of their own. The
printer parenthesises every complex sub-category, so ``S/(S/NP)`` and ``(S/PP)/NP`` print as written
and ``parse_category(format_category(c)) == c``.
"""

from __future__ import annotations

from typing import Literal

Slash = Literal["/", "\\"]


class Category:
    """Base of primitive and functor categories."""

    __slots__ = ("_hash", "_text")

    _hash: int
    _text: str

    def __hash__(self) -> int:
        return self._hash

    def __str__(self) -> str:
        return self._text

    def __repr__(self) -> str:
        return f"Category({self._text!r})"

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"categories are immutable (cannot set {name!r})")

    def depth(self) -> int:
        """Number of slashes (0 for a primitive)."""
        return 0


class AtomicCategory(Category):
    """A primitive category such as ``N``."""

    __slots__ = ("name",)

    name: str

    def __init__(self, name: str) -> None:
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "_text", name)
        object.__setattr__(self, "_hash", hash(("prim", name)))

    __hash__ = Category.__hash__

    def __eq__(self, other: object) -> bool:
        return self is other or (isinstance(other, AtomicCategory) and other.name == self.name)

    def __reduce__(self) -> tuple[type[AtomicCategory], tuple[str]]:
        return (AtomicCategory, (self.name,))


class Functor(Category):
    """``result/arg`` (argument to the right) or ``result\\arg`` (argument to the left)."""

    __slots__ = ("arg", "result", "slash")

    result: Category
    slash: Slash
    arg: Category

    def __init__(self, result: Category, slash: Slash, arg: Category) -> None:
        if slash not in ("/", "\\"):
            raise ValueError(f"a slash is '/' or '\\\\', not {slash!r}")
        object.__setattr__(self, "result", result)
        object.__setattr__(self, "slash", slash)
        object.__setattr__(self, "arg", arg)
        object.__setattr__(self, "_text", f"{_wrap(result)}{slash}{_wrap(arg)}")
        object.__setattr__(self, "_hash", hash((result, slash, arg)))

    __hash__ = Category.__hash__

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        return (
            isinstance(other, Functor)
            and self._hash == other._hash
            and self.slash == other.slash
            and self.arg == other.arg
            and self.result == other.result
        )

    def __reduce__(self) -> tuple[type[Functor], tuple[Category, Slash, Category]]:
        return (Functor, (self.result, self.slash, self.arg))

    def depth(self) -> int:
        return 1 + self.result.depth() + self.arg.depth()


def _wrap(cat: Category) -> str:
    return f"({cat})" if isinstance(cat, Functor) else str(cat)


CONJ = AtomicCategory("conj")
"""Category of coordinating words (``and``, ``and then``); their semantics name a DSL operation."""
EMPTY = AtomicCategory("empty")
"""Category of function words that vanish (``all``, ``pile of``); they carry no meaning."""
BUILTIN_PRIMITIVES = frozenset({CONJ.name, EMPTY.name})


def format_category(cat: Category) -> str:
    """The text form of a category (complex sub-categories in parentheses)."""
    return str(cat)
