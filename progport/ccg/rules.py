"""Combination rules of the CCG: forward/backward application, coordination, and vanishing words.

Rules are registered by name in ``RULES`` (no if/elif over rule names). ``match`` works on the two
categories only and returns the result category plus a function that builds the meaning from the
two meanings (or returns None when the meanings cannot combine, e.g. a type-mismatched ``and``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

from progport.ccg.categories import CONJ, EMPTY, Category, Functor
from progport.ccg.semantics import App, Const, Lam, Op, Term, Var, apply, normalize
from progport.ccg.semtypes import SemType, arguments, final_result
from progport.dsl.signatures import SIGNATURES
from progport.registry import Registry

SemFn = Callable[[Term, Term], Term | None]


class TypeOracle(ABC):
    """What rules need to know about a grammar: the semantic type of a category."""

    @abstractmethod
    def semtype(self, cat: Category) -> SemType:
        """The semantic type of ``cat``."""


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
    def match(self, left: Category, right: Category, grammar: TypeOracle, at_end: bool) -> Match | None:
        """The result of combining ``left`` and ``right`` (``at_end``: the right one ends the sentence)."""


RULES: Registry[type[Rule]] = Registry("combination rule", "progport.ccg_rules")
DEFAULT_RULES = ("forward_application", "backward_application", "coordination", "empty")


@RULES.register("forward_application")
class ForwardApplication(Rule):
    """``X/Y  Y  =>  X`` with meaning ``f(a)``."""

    name = "forward_application"
    symbol = ">"

    def match(self, left: Category, right: Category, grammar: TypeOracle, at_end: bool) -> Match | None:
        if isinstance(left, Functor) and left.slash == "/" and left.arg == right:
            return Match(self.name, left.result, apply)
        return None


@RULES.register("backward_application")
class BackwardApplication(Rule):
    """``Y  X\\Y  =>  X`` with meaning ``f(a)``."""

    name = "backward_application"
    symbol = "<"

    def match(self, left: Category, right: Category, grammar: TypeOracle, at_end: bool) -> Match | None:
        if isinstance(right, Functor) and right.slash == "\\" and right.arg == left:
            return Match(self.name, right.result, lambda lm, rm: apply(rm, lm))
        return None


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
    """

    name = "coordination"
    symbol = "<&>"

    def match(self, left: Category, right: Category, grammar: TypeOracle, at_end: bool) -> Match | None:
        if left != CONJ or right in (CONJ, EMPTY):
            return None
        if isinstance(right, Functor) and right.slash == "\\" and right.result == right.arg:
            return None
        right_type = grammar.semtype(right)

        def meaning(lm: Term, rm: Term) -> Term | None:
            assert isinstance(lm, Const)
            return coordinate(lm.name, rm, right_type)

        return Match(self.name, Functor(right, "\\", right), meaning)


@RULES.register("empty")
class Empty(Rule):
    """``empty X => X``; ``X empty => X`` only at the end of the sentence (one way to drop each word)."""

    name = "empty"
    symbol = "ε"

    def match(self, left: Category, right: Category, grammar: TypeOracle, at_end: bool) -> Match | None:
        if left == EMPTY:
            return Match(self.name, right, lambda lm, rm: rm)
        if right == EMPTY and at_end:
            return Match(self.name, left, lambda lm, rm: lm)
        return None


def build_rules(names: tuple[str, ...] = DEFAULT_RULES) -> tuple[Rule, ...]:
    """Instantiate rules by name (unknown names list the valid ones)."""
    return tuple(RULES.get(name)() for name in names)
