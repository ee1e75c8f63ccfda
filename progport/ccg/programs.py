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

MAX_MEMO = 100_000
# each argument's type and, for a constant slot, the memo of that type's constant leaves by name
Slots = tuple[tuple[DslType, dict[str, Constant] | None], ...]


class ProgramBuilder:
    """Converts meanings to programs, memoising sub-programs, constant leaves and argument slots.

    A parser keeps one for all its sentences, which share most sub-programs ("the brown box").
    """

    def __init__(self, memo: dict[Term, Call] | None = None, right_nest: bool = False) -> None:
        self.memo: dict[Term, Call] = memo if memo is not None else {}
        self.right_nest = right_nest  # build chains of associative operations nested to the right
        self._constants: dict[DslType, dict[str, Constant]] = {}
        self._slots: dict[tuple[str, int], Slots | None] = {}

    def convert(self, term: Term, expected: DslType | None = None) -> Call:
        """The DSL program ``term`` denotes (``SemTypeError`` otherwise); ``expected``: the root's type."""
        program, found = self._convert(term)
        if expected is not None and found is not expected:
            raise SemTypeError(f"meaning {term} has type {found}, expected {expected}")
        return program

    def _slots_of(self, op: str, n_args: int) -> Slots | None:
        key = (op, n_args)
        if key in self._slots:
            return self._slots[key]
        wanted = SIGNATURES[op].param_types(n_args)
        slots = None
        if wanted is not None:
            slots = tuple(
                (want, self._constants.setdefault(want, {}) if want.is_constant else None) for want in wanted
            )
        self._slots[key] = slots
        return slots

    def _convert(self, term: Term) -> tuple[Call, DslType]:
        if not isinstance(term, Op):
            raise SemTypeError(f"meaning {term} is not an operation call, so not a program")
        sig = SIGNATURES[term.op]
        memo = self.memo
        found = memo.get(term)
        if found is not None:
            return found, sig.result
        slots = self._slots_of(term.op, len(term.args))
        if slots is None:
            raise SemTypeError(
                f"{term.op} takes {sig.arity_text()} but got {len(term.args)} argument(s) in {term}"
            )
        args: list[Call | Constant] = []
        for arg, (want, constants) in zip(term.args, slots, strict=True):
            if constants is not None:
                if not isinstance(arg, Const):
                    raise SemTypeError(f"argument of {term.op} must be a {want} constant, got {arg}")
                leaf = constants.get(arg.name)
                if leaf is None:
                    leaf = Constant(want, arg.name)
                    if len(constants) < MAX_MEMO:
                        constants[arg.name] = leaf
                args.append(leaf)
            else:
                sub, got = self._convert(arg)
                if got is not want:
                    raise SemTypeError(f"argument of {term.op} must be {want}, got {got} ({arg})")
                args.append(sub)
        if self.right_nest and term.op in ASSOCIATIVE:
            left, right = args  # both Object or both Plan: calls, not constants
            assert isinstance(left, Call) and isinstance(right, Call)
            program = _append(term.op, left, right)
        else:
            program = Call(term.op, tuple(args))
        if len(memo) < MAX_MEMO:
            memo[term] = program
        return program, sig.result


ASSOCIATIVE = frozenset({"action_concat", "obj_union"})
"""Operations whose bracketing does not matter: a sequence of plans, a union of objects."""


def _append(op: str, left: Call, right: Call) -> Call:
    """``op(left, right)`` for right-nested chains ``left`` and ``right``, nested to the right."""
    if left.op != op:
        return Call(op, (left, right))
    first, rest = left.args
    assert isinstance(first, Call) and isinstance(rest, Call)
    return Call(op, (first, _append(op, rest, right)))


def right_nested(program: Call) -> Call:
    """``program`` with every chain of an associative operation nested to the right, so the
    bracketings of "A then B then C" or "the heart, the star and the flower" are one program
    (``program`` itself when it already is)."""
    args = tuple(right_nested(a) if isinstance(a, Call) else a for a in program.args)
    if program.op in ASSOCIATIVE:
        operands: list[Call | Constant] = []
        for arg in args:
            if isinstance(arg, Call) and arg.op == program.op:
                operands.extend(arg.args)  # already right-nested: its second argument is the rest
                while isinstance(operands[-1], Call) and operands[-1].op == program.op:
                    operands[-1:] = operands[-1].args
            else:
                operands.append(arg)
        nested = operands[-1]
        for operand in reversed(operands[:-1]):
            nested = Call(program.op, (operand, nested))
        assert isinstance(nested, Call)
        return program if nested == program else nested
    if all(a is b for a, b in zip(args, program.args, strict=True)):
        return program
    return Call(program.op, args)


def term_to_program(
    term: Term, memo: dict[Term, Call] | None = None, expected: DslType | None = None
) -> Call:
    """The DSL program a closed first-order meaning denotes (``SemTypeError`` otherwise).

    ``expected`` is required of the root's type; ``memo`` (term -> program) lets a caller reuse
    sub-programs across calls (a ``ProgramBuilder`` also reuses constants and signature look-ups).
    """
    return ProgramBuilder(memo).convert(term, expected)


def program_to_term(program: Call | Constant) -> Term:
    """The meaning term of a DSL program (the inverse of ``term_to_program``)."""
    if isinstance(program, Constant):
        return Const(program.name)
    return Op(program.op, tuple(program_to_term(a) for a in program.args))
