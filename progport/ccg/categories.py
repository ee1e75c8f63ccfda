"""Syntactic categories of the CCG: primitives (``N``, ``NP``, ``S``) and functors (``(S/PP)/NP``).

Categories are immutable and hashable (hash cached). ``conj`` (coordinating words) and ``empty``
(function words that vanish) are built-in primitives without a semantic type of their own. The
printer parenthesises every complex sub-category, so ``S/(S/NP)`` and ``(S/PP)/NP`` print as written
and ``parse_category(format_category(c)) == c``. A primitive may carry a feature value (``N[sg]``, ``N[pl]``:
the number the parser reads off a noun's surface form); rules match categories by ``unifies``.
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
    """A primitive category such as ``N``, optionally with a feature value: ``N[sg]``, ``N[pl]``.

    A category without a feature is underspecified: it unifies with any value (``unifies``).
    """

    __slots__ = ("feature", "name")

    name: str
    feature: str | None

    def __init__(self, name: str, feature: str | None = None) -> None:
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "feature", feature)
        object.__setattr__(self, "_text", name if feature is None else f"{name}[{feature}]")
        object.__setattr__(
            self, "_hash", hash(("prim", name)) if feature is None else hash(("prim", name, feature))
        )

    __hash__ = Category.__hash__

    def __eq__(self, other: object) -> bool:
        return self is other or (
            isinstance(other, AtomicCategory) and other.name == self.name and other.feature == self.feature
        )

    def __reduce__(self) -> tuple[type[AtomicCategory], tuple[str, str | None]]:
        return (AtomicCategory, (self.name, self.feature))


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


SINGULAR = "sg"
PLURAL = "pl"
NUMBERS = (SINGULAR, PLURAL)
"""Values of the number feature of a category the lexicon declares ``[num]`` (``category N[num] : Object``)."""


def unifies(pattern: Category, actual: Category) -> bool:
    """True when the two categories are equal up to features, and every feature both name agrees
    (a category without a feature is underspecified: ``N/N`` unifies with ``N[sg]/N[sg]``)."""
    if pattern is actual:
        return True
    if isinstance(pattern, AtomicCategory):
        return (
            isinstance(actual, AtomicCategory)
            and pattern.name == actual.name
            and (pattern.feature is None or actual.feature is None or pattern.feature == actual.feature)
        )
    return (
        isinstance(pattern, Functor)
        and isinstance(actual, Functor)
        and pattern.slash == actual.slash
        and unifies(pattern.result, actual.result)
        and unifies(pattern.arg, actual.arg)
    )


def bare(cat: Category) -> Category:
    """``cat`` without its features (``N[pl]/N[pl]`` -> ``N/N``)."""
    if isinstance(cat, AtomicCategory):
        return cat if cat.feature is None else AtomicCategory(cat.name)
    assert isinstance(cat, Functor)
    result, arg = bare(cat.result), bare(cat.arg)
    return cat if result is cat.result and arg is cat.arg else Functor(result, cat.slash, arg)


def with_feature(cat: Category, feature: str) -> Category:
    """``cat`` with every primitive given ``feature`` (``N/N`` -> ``N[sg]/N[sg]``)."""
    if isinstance(cat, AtomicCategory):
        return AtomicCategory(cat.name, feature)
    assert isinstance(cat, Functor)
    return Functor(with_feature(cat.result, feature), cat.slash, with_feature(cat.arg, feature))


def format_category(cat: Category) -> str:
    """The text form of a category (complex sub-categories in parentheses)."""
    return str(cat)
