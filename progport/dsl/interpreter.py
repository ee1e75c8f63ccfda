"""Interpreter skeleton: evaluates a program bottom-up, dispatching each op through an ``OpTable``.

The table maps operation names to implementations ``impl(context, *args)``; constants are passed as
their names. Issue-specific executors (grounding masks, action backends) build an ``Interpreter``
from their own table without touching this module. Every intermediate value lands in a ``Trace``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from progport.dsl.program import Call, Constant
from progport.dsl.signatures import SIGNATURES
from progport.dsl.typecheck import typecheck
from progport.dsl.types import DslType
from progport.errors import ConfigError, UnknownNameError

OpImpl = Callable[..., Any]
"""``impl(context, *evaluated_args) -> value``; constants arrive as their names (str)."""


class OpTable:
    """Operation name -> implementation; ``register`` is a decorator, ``extended`` makes a modified copy."""

    def __init__(self, implementations: Mapping[str, OpImpl] | None = None) -> None:
        self._impls: dict[str, OpImpl] = {}
        for name, impl in (implementations or {}).items():
            self.add(name, impl)

    def add(self, op: str, impl: OpImpl) -> None:
        """Set the implementation of ``op`` (a DSL operation name)."""
        if op not in SIGNATURES:
            valid = ", ".join(SIGNATURES)
            raise UnknownNameError(f"cannot implement unknown DSL operation {op!r} (valid: {valid})")
        self._impls[op] = impl

    def register(self, op: str) -> Callable[[OpImpl], OpImpl]:
        """Decorator form of ``add``."""

        def decorate(impl: OpImpl) -> OpImpl:
            self.add(op, impl)
            return impl

        return decorate

    def extended(self, implementations: Mapping[str, OpImpl]) -> OpTable:
        """A copy of this table with some implementations added or replaced."""
        table = OpTable(self._impls)
        for name, impl in implementations.items():
            table.add(name, impl)
        return table

    def get(self, op: str) -> OpImpl:
        """The implementation of ``op``; a missing one raises with the implemented names."""
        try:
            return self._impls[op]
        except KeyError:
            have = ", ".join(sorted(self._impls)) or "none"
            raise ConfigError(f"no implementation for DSL operation {op!r} (implemented: {have})") from None

    def names(self) -> list[str]:
        """Implemented operation names."""
        return sorted(self._impls)

    def __contains__(self, op: object) -> bool:
        return op in self._impls


@dataclass(frozen=True)
class TraceEntry:
    """One evaluated call: its node, its path from the root (``do.0 > goal.1``) and its value."""

    node: Call
    path: str
    value: Any


class Trace:
    """Every intermediate value of one run, in evaluation order (post-order), looked up by node or path."""

    def __init__(self) -> None:
        self.entries: list[TraceEntry] = []
        self._by_node: dict[Call, Any] = {}
        self._by_path: dict[str, Any] = {}

    def record(self, node: Call, path: str, value: Any) -> None:
        """Append one evaluated node (the first value of a repeated subtree is kept for ``value``)."""
        self.entries.append(TraceEntry(node, path, value))
        self._by_node.setdefault(node, value)
        self._by_path[path] = value

    def value(self, node: Call) -> Any:
        """The value of ``node`` (first occurrence); KeyError when it was not evaluated."""
        return self._by_node[node]

    def at(self, path: str) -> Any:
        """The value at ``path`` (e.g. ``do.0 > goal.1 > filter``)."""
        return self._by_path[path]

    def by_op(self, op: str) -> list[TraceEntry]:
        """Entries of one operation (e.g. every ``filter`` mask, for pictures)."""
        return [e for e in self.entries if e.node.op == op]

    def __iter__(self) -> Iterator[TraceEntry]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)


@dataclass(frozen=True)
class Execution:
    """Result of ``Interpreter.run``: the root value and the trace of every call."""

    value: Any
    trace: Trace


class Interpreter:
    """Evaluates type-checked programs with the implementations of an ``OpTable``."""

    def __init__(self, ops: OpTable | Mapping[str, OpImpl]) -> None:
        self.ops = ops if isinstance(ops, OpTable) else OpTable(ops)

    def run(self, program: Call, context: Any, expected: DslType | None = DslType.PLAN) -> Execution:
        """Type-check ``program`` (root type ``expected``), then evaluate it against ``context``."""
        typecheck(program, expected)
        missing = sorted({n.op for n in program.walk()} - set(self.ops.names()))
        if missing:
            raise ConfigError(
                f"program uses DSL operation(s) {', '.join(missing)} with no implementation "
                f"(implemented: {', '.join(self.ops.names()) or 'none'})"
            )
        trace = Trace()
        value = self._eval(program, context, program.op, trace)
        return Execution(value, trace)

    def _eval(self, node: Call, context: Any, path: str, trace: Trace) -> Any:
        args: list[Any] = []
        for i, arg in enumerate(node.args):
            if isinstance(arg, Constant):
                args.append(arg.name)
            else:
                args.append(self._eval(arg, context, f"{path}.{i} > {arg.op}", trace))
        value = self.ops.get(node.op)(context, *args)
        trace.record(node, path, value)
        return value
