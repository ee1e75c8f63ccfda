"""Program nodes: immutable, hashable trees of operation calls over named constants.

A ``Program`` is a ``Call`` (normally rooted at ``do`` or ``action_concat``); its arguments are
calls or ``Constant`` leaves (a concept, relation or action word with its DSL type).

The text form (``str(call)``, ``format_program``) lives here with the nodes it prints, so that nodes
and printer import no circle: ``do(goal(filter(scene(), red), filter(scene(), box), in), pack)``.
Constants print as bare words; a name that is not a plain word (spaces, punctuation) prints as a
JSON string literal so that ``parse_program(format_program(p)) == p`` always holds.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field

from progport.dsl.types import DslType
from progport.errors import ConfigError


@dataclass(frozen=True)
class Constant:
    """A named constant leaf: ``red`` (ObjProp), ``in`` (ObjRel) or ``pack`` (Action)."""

    type: DslType
    name: str

    def __post_init__(self) -> None:
        if not self.type.is_constant:
            raise ConfigError(
                f"constant {self.name!r} cannot have type {self.type} (only ObjProp, ObjRel, Action)"
            )
        if not self.name:
            raise ConfigError(f"a {self.type} constant needs a non-empty name")


@dataclass(frozen=True)
class Call:
    """An operation applied to arguments: ``filter(scene(), red)``."""

    op: str
    args: tuple[Call | Constant, ...] = ()
    _hash: int = field(default=0, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", tuple(self.args))
        object.__setattr__(self, "_hash", hash((self.op, self.args)))

    def __hash__(self) -> int:
        return self._hash

    def __str__(self) -> str:
        return format_program(self)

    def walk(self) -> Iterator[Call]:
        """Every call node of the tree in post-order (arguments before the call itself)."""
        for arg in self.args:
            if isinstance(arg, Call):
                yield from arg.walk()
        yield self

    def constants(self) -> Iterator[Constant]:
        """Every constant leaf, left to right."""
        for arg in self.args:
            if isinstance(arg, Call):
                yield from arg.constants()
            else:
                yield arg


Program = Call
"""A whole program is its root call."""

_PLAIN = re.compile(r"\w+")


def format_constant(name: str) -> str:
    """A constant's name as written in program text (quoted only when needed)."""
    return name if _PLAIN.fullmatch(name) else json.dumps(name, ensure_ascii=False)


def format_program(node: Call | Constant) -> str:
    """The one-line text form of a program or sub-program."""
    if isinstance(node, Constant):
        return format_constant(node.name)
    return f"{node.op}({', '.join(format_program(a) for a in node.args)})"
Node = Call | Constant


def concept(name: str) -> Constant:
    """An ObjProp constant (``red``, ``box``, ``left``)."""
    return Constant(DslType.OBJ_PROP, name)


def relation(name: str) -> Constant:
    """An ObjRel constant (``in``, ``to``, ``left``)."""
    return Constant(DslType.OBJ_REL, name)


def action(name: str) -> Constant:
    """An Action constant (``pack``, ``push``, ``put``, ``move``, ``align``)."""
    return Constant(DslType.ACTION, name)


def scene() -> Call:
    """``scene()``: every object in the scene."""
    return Call("scene")


def filters(*words: str, base: Call | None = None) -> Call:
    """``filter(...filter(base, words[0])..., words[-1])``: one filter per word, first word innermost."""
    node = base if base is not None else scene()
    for word in words:
        node = Call("filter", (node, concept(word)))
    return node
