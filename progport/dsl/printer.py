"""The text form of programs: ``do(goal(filter(scene(), red), filter(scene(), box), in), pack)``.

Constants print as bare words; a name that is not a plain word (spaces, punctuation) prints as a
JSON string literal so that ``parse_program(format_program(p)) == p`` always holds.
"""

from __future__ import annotations

import json
import re

from progport.dsl.program import Call, Constant

_PLAIN = re.compile(r"\w+")


def format_constant(name: str) -> str:
    """A constant's name as written in program text (quoted only when needed)."""
    return name if _PLAIN.fullmatch(name) else json.dumps(name, ensure_ascii=False)


def format_program(node: Call | Constant) -> str:
    """The one-line text form of a program or sub-program."""
    if isinstance(node, Constant):
        return format_constant(node.name)
    return f"{node.op}({', '.join(format_program(a) for a in node.args)})"
