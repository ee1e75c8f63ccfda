"""Type checker of programs against the operation signatures (arity, argument types, root type).

Errors name the offending node by its path from the root (``do.0 > goal.1 > filter``) and its text.
"""

from __future__ import annotations

from progport.dsl.errors import DslTypeError
from progport.dsl.printer import format_program
from progport.dsl.program import Call, Constant
from progport.dsl.signatures import SIGNATURES, unknown_op_message
from progport.dsl.types import DslType


def typecheck(program: Call | Constant, expected: DslType | None = DslType.PLAN) -> DslType:
    """Check ``program`` and return its type; ``expected`` (default Plan) is required of the root."""
    found = _check(program, "")
    if expected is not None and found is not expected:
        raise DslTypeError(
            f"program {_short(program)} has type {found}, expected {expected}", path=_name(program, "")
        )
    return found


def _check(node: Call | Constant, parent: str) -> DslType:
    if isinstance(node, Constant):
        return node.type
    path = _name(node, parent)
    sig = SIGNATURES.get(node.op)
    if sig is None:
        raise DslTypeError(f"at {path}: {unknown_op_message(node.op)}", path=path)
    wanted = sig.param_types(len(node.args))
    if wanted is None:
        raise DslTypeError(
            f"at {path}: {node.op} takes {sig.arity_text()} but got {len(node.args)} argument(s) "
            f"in {_short(node)}",
            path=path,
        )
    for i, (arg, want) in enumerate(zip(node.args, wanted, strict=True)):
        got = _check(arg, f"{path}.{i}")
        if got is not want:
            what = f"constant {arg.name!r}" if isinstance(arg, Constant) else _short(arg)
            slot = f"{path}.{i}"
            raise DslTypeError(
                f"at {slot}: argument {i + 1} of {node.op} must be {want}, got {got} ({what}) in {_short(node)}",
                path=slot,
            )
    return sig.result


def _name(node: Call | Constant, parent: str) -> str:
    label = node.op if isinstance(node, Call) else node.name
    return f"{parent} > {label}" if parent else label


def _short(node: Call | Constant, limit: int = 80) -> str:
    text = format_program(node)
    return text if len(text) <= limit else text[: limit - 3] + "..."
