"""Conversion between closed first-order meanings and DSL programs.

A sentence meaning of category S is a tree of operations over constants; constants take the DSL
type of the slot they fill, and each argument's operation must return its slot's type, so a
converted program is type-correct by construction. Lambdas or variables left over are an error.
"""

from __future__ import annotations

from progport.ccg.semantics import Const, Op, Term
from progport.ccg.semtypes import SemTypeError
from progport.dsl.program import Call, Constant
from progport.dsl.signatures import SIGNATURES
from progport.dsl.types import DslType


def term_to_program(
    term: Term, memo: dict[Term, Call] | None = None, expected: DslType | None = None
) -> Call:
    """The DSL program a closed first-order meaning denotes (``SemTypeError`` otherwise).

    ``expected`` is required of the root's type; ``memo`` (term -> program) lets a parser reuse
    sub-programs across sentences.
    """
    program, found = _convert(term, memo if memo is not None else {})
    if expected is not None and found is not expected:
        raise SemTypeError(f"meaning {term} has type {found}, expected {expected}")
    return program


def _convert(term: Term, memo: dict[Term, Call]) -> tuple[Call, DslType]:
    if not isinstance(term, Op):
        raise SemTypeError(f"meaning {term} is not an operation call, so not a program")
    sig = SIGNATURES[term.op]
    found = memo.get(term)
    if found is not None:
        return found, sig.result
    wanted = sig.param_types(len(term.args))
    if wanted is None:
        raise SemTypeError(
            f"{term.op} takes {sig.arity_text()} but got {len(term.args)} argument(s) in {term}"
        )
    args: list[Call | Constant] = []
    for arg, want in zip(term.args, wanted, strict=True):
        if want.is_constant:
            if not isinstance(arg, Const):
                raise SemTypeError(f"argument of {term.op} must be a {want} constant, got {arg}")
            args.append(Constant(want, arg.name))
        else:
            sub, got = _convert(arg, memo)
            if got is not want:
                raise SemTypeError(f"argument of {term.op} must be {want}, got {got} ({arg})")
            args.append(sub)
    program = Call(term.op, tuple(args))
    if len(memo) < 100_000:
        memo[term] = program
    return program, sig.result


def program_to_term(program: Call | Constant) -> Term:
    """The meaning term of a DSL program (the inverse of ``term_to_program``)."""
    if isinstance(program, Constant):
        return Const(program.name)
    return Op(program.op, tuple(program_to_term(a) for a in program.args))
