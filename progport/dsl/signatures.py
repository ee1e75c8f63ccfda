"""Signatures of the DSL operations: the paper's seven (Table 4) and ``obj_span``.

``obj_span`` is progport's addition: align's "from A to B" denotes A, B and the region between them
(where the rope's middle beads go), which a union of the two ends does not cover.

``do`` is the only variadic operation: ``do(Goal+, Action) -> Plan`` takes one or more goals
followed by one action constant.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from progport.dsl.types import DslType
from progport.errors import UnknownNameError


@dataclass(frozen=True)
class OpSignature:
    """Parameter and result types of one operation; ``repeated`` marks the one parameter that may repeat."""

    name: str
    params: tuple[DslType, ...]
    result: DslType
    repeated: int | None = None  # index of a parameter taking one or more arguments

    def param_types(self, n_args: int) -> tuple[DslType, ...] | None:
        """The expected type of each of ``n_args`` arguments, or None when the count is wrong."""
        if self.repeated is None:
            return self.params if n_args == len(self.params) else None
        fixed = len(self.params) - 1
        copies = n_args - fixed
        if copies < 1:
            return None
        i = self.repeated
        return self.params[:i] + (self.params[i],) * copies + self.params[i + 1 :]

    def arity_text(self) -> str:
        """Human-readable parameter list: ``(Goal+, Action)``."""
        parts = [f"{t}+" if i == self.repeated else str(t) for i, t in enumerate(self.params)]
        return f"({', '.join(parts)})"

    def __str__(self) -> str:
        return f"{self.name}{self.arity_text()} -> {self.result}"


_O, _P, _R, _A, _G, _PL = (
    DslType.OBJECT,
    DslType.OBJ_PROP,
    DslType.OBJ_REL,
    DslType.ACTION,
    DslType.GOAL,
    DslType.PLAN,
)

SIGNATURES: Mapping[str, OpSignature] = MappingProxyType(
    {
        sig.name: sig
        for sig in (
            OpSignature("scene", (), _O),
            OpSignature("filter", (_O, _P), _O),
            OpSignature("relate", (_O, _O, _R), _O),
            OpSignature("goal", (_O, _O, _R), _G),
            OpSignature("do", (_G, _A), _PL, repeated=0),
            OpSignature("obj_union", (_O, _O), _O),
            OpSignature("obj_span", (_O, _O), _O),
            OpSignature("action_concat", (_PL, _PL), _PL),
        )
    }
)
"""Every DSL operation by name."""


def signature(name: str) -> OpSignature:
    """The signature of operation ``name``; an unknown name raises with a did-you-mean."""
    try:
        return SIGNATURES[name]
    except KeyError:
        raise UnknownNameError(unknown_op_message(name)) from None


def unknown_op_message(name: str) -> str:
    """Message for an unknown operation name, with a did-you-mean and the valid names."""
    close = difflib.get_close_matches(name, list(SIGNATURES), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"unknown DSL operation {name!r}{hint} (valid: {', '.join(SIGNATURES)})"
