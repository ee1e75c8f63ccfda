"""Combination rules of the CCG: forward/backward application, coordination, and vanishing words.

Rules are registered by name in ``RULES`` (no if/elif over rule names). ``match`` works on the two
categories only and returns the result category plus a function that builds the meaning from the
two meanings (or returns None when the meanings cannot combine, e.g. a type-mismatched ``and``).

Categories match by unification of features (``categories.unifies``): ``N/N`` applies to ``N[sg]``
and, being a modifier, passes the number on. Coordinated modifiers of a nominal with number read
two ways, told apart by the number of the noun they modify: distributively before a plural
("the black and white sneakers": black ones and white ones, ``coordination``) and intersectively
before a singular ("the black and white sneaker": one object that is both, ``intersection``).
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from progport.ccg.categories import (
    CONJ,
    EMPTY,
    PLURAL,
    SINGULAR,
    AtomicCategory,
    Category,
    Functor,
    bare,
    unifies,
    with_feature,
)
from progport.ccg.semantics import App, Const, Lam, Op, Term, Var, apply, normalize
from progport.ccg.semtypes import SemType, arguments, final_result
from progport.dsl.signatures import SIGNATURES
from progport.registry import Registry

SemFn = Callable[[Term, Term], Term | None]


class GrammarTypes(ABC):
    """What rules need to know about a grammar: the semantic type of a category.

    It was ``TypeOracle`` (a deprecated alias now): "oracle" names the privileged grounding backend.
    """

    @abstractmethod
    def semtype(self, cat: Category) -> SemType:
        """The semantic type of ``cat``."""

    def numbered(self, name: str) -> bool:
        """True when the primitive category ``name`` has a number feature (``category N[num]``)."""
        return False


@dataclass(frozen=True)
class Match:
    """A rule applies to a pair of categories: the result category and how to build the meaning."""

    rule: str
    result: Category
    meaning: SemFn


class Rule(ABC):
    """A binary combination rule over adjacent constituents."""

    name: ClassVar[str]
    symbol: ClassVar[str]  # shown in derivations: '>' '<' '<&>' 'ε'

    @abstractmethod
    def match(self, left: Category, right: Category, grammar: GrammarTypes, at_end: bool) -> Match | None:
        """The result of combining ``left`` and ``right`` (``at_end``: the right one ends the sentence)."""


RULES: Registry[type[Rule]] = Registry("combination rule", "progport.ccg_rules")
DEFAULT_RULES = ("forward_application", "backward_application", "coordination", "intersection", "empty")


def applied(fn: Functor, actual: Category) -> Category:
    """The result of ``fn`` applied to ``actual`` (which unifies with ``fn.arg``): a modifier ``X/X``
    or ``X\\X`` of a primitive passes on the feature ``actual`` has (``N/N`` on ``N[pl]`` is ``N[pl]``)."""
    result = fn.result
    if (
        result == fn.arg
        and isinstance(actual, AtomicCategory)
        and actual.feature is not None
        and isinstance(result, AtomicCategory)
    ):
        return actual
    return result


def numbered_modifier(cat: Category, grammar: GrammarTypes) -> Category | None:
    """``cat`` without features when it is a modifier ``X/X`` of a primitive with number, else None."""
    if not isinstance(cat, Functor) or cat.slash != "/":
        return None
    plain = bare(cat)
    assert isinstance(plain, Functor)
    arg = plain.arg
    if plain.result == arg and isinstance(arg, AtomicCategory) and grammar.numbered(arg.name):
        return plain
    return None


def is_half(cat: Category) -> bool:
    """A conjunction half ``Y\\Y`` (up to features: ``N[pl]\\N`` is one)."""
    return isinstance(cat, Functor) and cat.slash == "\\" and bare(cat.result) == bare(cat.arg)


@RULES.register("forward_application")
class ForwardApplication(Rule):
    """``X/Y  Y  =>  X`` with meaning ``f(a)``."""

    name = "forward_application"
    symbol = ">"

    def match(self, left: Category, right: Category, grammar: GrammarTypes, at_end: bool) -> Match | None:
        if isinstance(left, Functor) and left.slash == "/":
            if left.arg == right:
                return Match(self.name, left.result, apply)
            if unifies(left.arg, right):
                return Match(self.name, applied(left, right), apply)
        return None


@RULES.register("backward_application")
class BackwardApplication(Rule):
    """``Y  X\\Y  =>  X`` with meaning ``f(a)``."""

    name = "backward_application"
    symbol = "<"

    def match(self, left: Category, right: Category, grammar: GrammarTypes, at_end: bool) -> Match | None:
        if isinstance(right, Functor) and right.slash == "\\":
            if right.arg == left:
                return Match(self.name, right.result, _backward)
            if unifies(right.arg, left):
                return Match(self.name, applied(right, left), _backward)
        return None


def _backward(lm: Term, rm: Term) -> Term | None:
    """The meaning of backward application: the right meaning applied to the left one."""
    return apply(rm, lm)


def coordinate(op: str, conjunct: Term, conjunct_type: SemType) -> Term | None:
    """Meaning of ``conj X`` as ``X\\X``: ``lambda x. lambda a1..an. op(x(a1..an), X(a1..an))``.

    Function-typed conjuncts coordinate pointwise ("blue and red" as modifiers); the operation's
    argument type must equal the conjuncts' final result type, else None.
    """
    sig = SIGNATURES[op]
    if final_result(conjunct_type) != sig.result:
        return None
    n = len(arguments(conjunct_type))
    left: Term = Var(n, "x")
    right: Term = conjunct
    for k in range(n):
        var = Var(n - 1 - k, f"a{k + 1}")
        left, right = App(left, var), App(right, var)
    body: Term = Op(op, (left, right))
    for k in reversed(range(n)):
        body = Lam(body, f"a{k + 1}")
    return normalize(Lam(body, "x"))


@RULES.register("coordination")
class Coordination(Rule):
    """``conj X  =>  X\\X``: the conjunction's DSL operation joins X with the constituent on its left.

    A conjunct is never itself a conjunction half ``Y\\Y`` (CCG's ``Y[conj]``): coordinated
    pointwise it would repeat the argument the halves share ("the star, and the flower" as
    star-and-flower with the star again; "A then B and then C" as A-then-B then A-then-C), and
    nested halves would double categories ("and and and red"). The shipped lexicon has no lexical
    ``Y\\Y`` category (one that had, an ``S\\S`` adverb say, could not coordinate it).

    With number: coordinated nominals are plural whatever their own numbers (``conj N[sg]`` is
    ``N[pl]\\N``), and coordinated modifiers of a nominal are distributive, so they modify a plural
    one (``conj N/N`` is ``(N[pl]/N[pl])\\(N[pl]/N[pl])``; before a singular, ``intersection``).
    """

    name = "coordination"
    symbol = "<&>"

    def match(self, left: Category, right: Category, grammar: GrammarTypes, at_end: bool) -> Match | None:
        if left != CONJ or right in (CONJ, EMPTY) or is_half(right):
            return None
        right_type = grammar.semtype(right)

        def meaning(lm: Term, rm: Term) -> Term | None:
            assert isinstance(lm, Const)
            return coordinate(lm.name, rm, right_type)

        if isinstance(right, AtomicCategory) and grammar.numbered(right.name):
            return Match(self.name, Functor(AtomicCategory(right.name, PLURAL), "\\", bare(right)), meaning)
        modifier = numbered_modifier(right, grammar)
        if modifier is not None:
            plural = with_feature(modifier, PLURAL)
            if not unifies(plural, right):  # an intersective conjunct ("black and white"): singular only
                return None
            return Match(self.name, Functor(plural, "\\", plural), meaning)
        return Match(self.name, Functor(right, "\\", right), meaning)


def intersect(conjunct: Term) -> Term:
    """Meaning of ``conj X/X`` as ``(X/X)\\(X/X)`` when the modifiers hold of one object:
    ``lambda x. lambda a. x(X(a))``, the left modifier over the right one, as if stacked ("the black
    and white sneaker" means "the black white sneaker")."""
    body: Term = App(Var(1, "x"), App(conjunct, Var(0, "a")))
    return normalize(Lam(Lam(body, "a"), "x"))


@RULES.register("intersection")
class Intersection(Rule):
    """``conj X/X  =>  (X[sg]/X[sg])\\(X[sg]/X[sg])`` for modifiers of a nominal with number: before
    a singular noun, coordinated modifiers hold of the one object it names, so they apply in a chain
    (filters intersect). Only for a conjunction whose operation joins what the modifiers build
    (``obj_union``, not ``action_concat``).
    """

    name = "intersection"
    symbol = "<&∩>"

    def match(self, left: Category, right: Category, grammar: GrammarTypes, at_end: bool) -> Match | None:
        if left != CONJ:
            return None
        modifier = numbered_modifier(right, grammar)
        if modifier is None:
            return None
        singular = with_feature(modifier, SINGULAR)
        if not unifies(singular, right):  # a distributive conjunct ("black and white", plural only)
            return None
        result_type = final_result(grammar.semtype(right))

        def meaning(lm: Term, rm: Term) -> Term | None:
            assert isinstance(lm, Const)
            return intersect(rm) if SIGNATURES[lm.name].result == result_type else None

        return Match(self.name, Functor(singular, "\\", singular), meaning)


@RULES.register("empty")
class Empty(Rule):
    """``empty X => X``; ``X empty => X`` only at the end of the sentence (one way to drop each word)."""

    name = "empty"
    symbol = "ε"

    def match(self, left: Category, right: Category, grammar: GrammarTypes, at_end: bool) -> Match | None:
        if left == EMPTY:
            return Match(self.name, right, lambda lm, rm: rm)
        if right == EMPTY and at_end:
            return Match(self.name, left, lambda lm, rm: lm)
        return None


def build_rules(names: tuple[str, ...] = DEFAULT_RULES) -> tuple[Rule, ...]:
    """Instantiate rules by name (unknown names list the valid ones)."""
    return tuple(RULES.get(name)() for name in names)


def __getattr__(name: str) -> Any:
    """``TypeOracle``, the deprecated name of ``GrammarTypes``, with a warning."""
    if name == "TypeOracle":
        warnings.warn(
            "progport.ccg.rules.TypeOracle is deprecated: use GrammarTypes", DeprecationWarning, stacklevel=2
        )
        return GrammarTypes
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
