"""JSON (de)serialisation of programs in the NODE format of ``progport parse --json``.

NODE is ``{"op": name, "args": [NODE | {"concept": s} | {"relation": s} | {"action": s}]}``;
constant keys map to ObjProp, ObjRel and Action. Reading validates the shape and names the JSON path.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from progport.dsl.errors import ProgramFormatError
from progport.dsl.program import Call, Constant
from progport.dsl.signatures import SIGNATURES, unknown_op_message
from progport.dsl.types import DslType

CONSTANT_KEYS: Mapping[DslType, str] = {
    DslType.OBJ_PROP: "concept",
    DslType.OBJ_REL: "relation",
    DslType.ACTION: "action",
}
_TYPE_OF_KEY = {key: t for t, key in CONSTANT_KEYS.items()}


def program_to_json(node: Call | Constant) -> dict[str, Any]:
    """The JSON-ready dict of a program (or constant) in NODE format."""
    if isinstance(node, Constant):
        return {CONSTANT_KEYS[node.type]: node.name}
    return {"op": node.op, "args": [program_to_json(a) for a in node.args]}


def program_from_json(data: Any) -> Call:
    """Read a program from its NODE dict; a malformed dict raises ``ProgramFormatError`` with its path."""
    node = _node(data, "$")
    if not isinstance(node, Call):
        raise ProgramFormatError("$: a program must be an operation node {'op': ..., 'args': [...]}")
    return node


def _node(data: Any, path: str) -> Call | Constant:
    if not isinstance(data, dict):
        raise ProgramFormatError(f"{path}: expected an object, got {type(data).__name__}")
    if "op" in data:
        extra = set(data) - {"op", "args"}
        if extra:
            raise ProgramFormatError(f"{path}: unexpected key(s) {sorted(extra)} in an operation node")
        op = data["op"]
        if not isinstance(op, str) or op not in SIGNATURES:
            raise ProgramFormatError(f"{path}.op: {unknown_op_message(str(op))}")
        args = data.get("args", [])
        if not isinstance(args, list):
            raise ProgramFormatError(f"{path}.args: expected a list, got {type(args).__name__}")
        return Call(op, tuple(_node(a, f"{path}.args[{i}]") for i, a in enumerate(args)))
    if len(data) != 1:
        raise ProgramFormatError(
            f"{path}: expected {{'op': ...}} or exactly one of 'concept', 'relation', 'action'; got keys {sorted(data)}"
        )
    ((key, value),) = data.items()
    if key not in _TYPE_OF_KEY:
        raise ProgramFormatError(f"{path}: unknown key {key!r} (valid: op, concept, relation, action)")
    if not isinstance(value, str) or not value:
        raise ProgramFormatError(f"{path}.{key}: expected a non-empty string, got {value!r}")
    return Constant(_TYPE_OF_KEY[key], value)
