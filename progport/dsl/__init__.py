"""The typed manipulation DSL of ProgramPort: types, op signatures, programs, text/JSON forms, interpreter."""

from progport.dsl.errors import DslSyntaxError, DslTypeError, ProgramFormatError
from progport.dsl.interpreter import Execution, Interpreter, OpImpl, OpTable, Trace, TraceEntry
from progport.dsl.jsonform import program_from_json, program_to_json
from progport.dsl.printer import format_program
from progport.dsl.program import Call, Constant, Node, Program, action, concept, filters, relation, scene
from progport.dsl.reader import parse_program
from progport.dsl.signatures import SIGNATURES, OpSignature, signature
from progport.dsl.typecheck import typecheck
from progport.dsl.types import DslType

__all__ = [
    "SIGNATURES",
    "Call",
    "Constant",
    "DslSyntaxError",
    "DslType",
    "DslTypeError",
    "Execution",
    "Interpreter",
    "Node",
    "OpImpl",
    "OpSignature",
    "OpTable",
    "Program",
    "ProgramFormatError",
    "Trace",
    "TraceEntry",
    "action",
    "concept",
    "filters",
    "format_program",
    "parse_program",
    "program_from_json",
    "program_to_json",
    "relation",
    "scene",
    "signature",
    "typecheck",
]
