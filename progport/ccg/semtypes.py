"""Semantic types of terms (DSL types and arrows) and type inference by unification.

Each category has a semantic type (``N/N`` -> ``Object -> Object``); the lexicon loader checks that
every entry's term has the type of its category. Constants take the type of the operation slot
they fill (``filter(x, red)`` makes ``red`` an ObjProp).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from progport.ccg.categories import AtomicCategory, Category, Functor
from progport.ccg.semantics import App, Const, Lam, Op, Term, Var, WordSlot
from progport.dsl.signatures import SIGNATURES
from progport.dsl.types import DslType
from progport.errors import ProgportError


class SemTypeError(ProgportError, TypeError):
    """A term is ill-typed or does not have the type its category requires."""


@dataclass(frozen=True)
class Arrow:
    """Function type ``arg -> result``."""

    arg: SemType
    result: SemType

    def __str__(self) -> str:
        left = f"({self.arg})" if isinstance(self.arg, Arrow) else str(self.arg)
        return f"{left} -> {self.result}"


@dataclass(frozen=True)
class TypeVar:
    """An unknown type during inference."""

    id: int

    def __str__(self) -> str:
        return f"t{self.id}"


SemType = DslType | Arrow | TypeVar


def final_result(t: SemType) -> SemType:
    """The type after all arguments: ``Object -> Object -> Goal`` gives ``Goal``."""
    while isinstance(t, Arrow):
        t = t.result
    return t


def arguments(t: SemType) -> list[SemType]:
    """Argument types of a curried function type."""
    out: list[SemType] = []
    while isinstance(t, Arrow):
        out.append(t.arg)
        t = t.result
    return out


def category_type(cat: Category, primitives: Mapping[str, SemType]) -> SemType:
    """The semantic type of a category: ``X/Y`` and ``X\\Y`` are ``type(Y) -> type(X)``."""
    if isinstance(cat, AtomicCategory):
        try:
            return primitives[cat.name]
        except KeyError:
            raise SemTypeError(f"primitive category {cat.name!r} has no declared semantic type") from None
    assert isinstance(cat, Functor)
    return Arrow(category_type(cat.arg, primitives), category_type(cat.result, primitives))


class _Inference:
    """One run of type inference: fresh variables and their bindings."""

    def __init__(self) -> None:
        self.bindings: dict[int, SemType] = {}
        self.counter = 0

    def fresh(self) -> TypeVar:
        self.counter += 1
        return TypeVar(self.counter)

    def resolve(self, t: SemType) -> SemType:
        while isinstance(t, TypeVar) and t.id in self.bindings:
            t = self.bindings[t.id]
        if isinstance(t, Arrow):
            return Arrow(self.resolve(t.arg), self.resolve(t.result))
        return t

    def occurs(self, var: TypeVar, t: SemType) -> bool:
        t = self.resolve(t)
        if isinstance(t, TypeVar):
            return t.id == var.id
        if isinstance(t, Arrow):
            return self.occurs(var, t.arg) or self.occurs(var, t.result)
        return False

    def unify(self, a: SemType, b: SemType) -> bool:
        a, b = self.resolve(a), self.resolve(b)
        if a == b:
            return True
        if isinstance(a, TypeVar):
            if self.occurs(a, b):
                return False
            self.bindings[a.id] = b
            return True
        if isinstance(b, TypeVar):
            return self.unify(b, a)
        if isinstance(a, Arrow) and isinstance(b, Arrow):
            return self.unify(a.arg, b.arg) and self.unify(a.result, b.result)
        return False

    def infer(self, term: Term, env: list[SemType]) -> SemType:
        if isinstance(term, Var):
            if term.index >= len(env):
                raise SemTypeError(f"free variable {term.name!r}")
            return env[-1 - term.index]
        if isinstance(term, Lam):
            var = self.fresh()
            return Arrow(var, self.infer(term.body, [*env, var]))
        if isinstance(term, App):
            fn = self.infer(term.fn, env)
            arg = self.infer(term.arg, env)
            result = self.fresh()
            if not self.unify(fn, Arrow(arg, result)):
                raise SemTypeError(
                    f"cannot apply {term.fn} of type {self.resolve(fn)} to {term.arg} of type {self.resolve(arg)}"
                )
            return result
        if isinstance(term, Op):
            return self.infer_op(term, env)
        what = "$WORD" if isinstance(term, WordSlot) else f"constant {term}"
        raise SemTypeError(f"{what} has no type outside an operation argument (e.g. filter(x, {term}))")

    def infer_op(self, term: Op, env: list[SemType]) -> SemType:
        sig = SIGNATURES.get(term.op)
        if sig is None:
            raise SemTypeError(f"unknown DSL operation {term.op!r} (valid: {', '.join(SIGNATURES)})")
        wanted = sig.param_types(len(term.args))
        if wanted is None:
            raise SemTypeError(
                f"{term.op} takes {sig.arity_text()} but got {len(term.args)} argument(s) in {term}"
            )
        for i, (arg, want) in enumerate(zip(term.args, wanted, strict=True)):
            if isinstance(arg, Const | WordSlot):
                if not want.is_constant:
                    raise SemTypeError(
                        f"argument {i + 1} of {term.op} must be an {want} expression, got {arg} in {term}"
                    )
                continue
            got = self.infer(arg, env)
            if not self.unify(got, want):
                raise SemTypeError(
                    f"argument {i + 1} of {term.op} must be {want}, got {self.resolve(got)} ({arg}) in {term}"
                )
        return sig.result


def infer_type(term: Term) -> SemType:
    """The (most general) type of a closed term; ill-typed terms raise ``SemTypeError``."""
    run = _Inference()
    return run.resolve(run.infer(term, []))


def check_type(term: Term, expected: SemType) -> None:
    """Raise ``SemTypeError`` unless ``term`` can have type ``expected``."""
    run = _Inference()
    found = run.infer(term, [])
    if not run.unify(found, expected):
        raise SemTypeError(f"{term} has type {run.resolve(found)} but the category needs {expected}")
