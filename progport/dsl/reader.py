"""Reader of the program text form (Lark grammar ``program.lark``) into ``Program`` nodes.

Constants get their DSL type from the position they fill in the operation's signature, so
``filter(scene(), red)`` reads ``red`` as an ObjProp. Errors carry line:column and a caret.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedInput

from progport.dsl.errors import DslSyntaxError
from progport.dsl.lark_errors import caret_context, describe_lark_error
from progport.dsl.program import Call, Constant
from progport.dsl.signatures import SIGNATURES, unknown_op_message

TERMINAL_NAMES = {
    "NAME": "name",
    "STRING": "quoted name",
    "_LPAR": "'('",
    "_RPAR": "')'",
    "_COMMA": "','",
}


@cache
def _parser() -> Lark:
    grammar = resources.files("progport.dsl").joinpath("program.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False)


def parse_program(text: str, source: str | None = None) -> Call:
    """Read one program from its text form; malformed text raises ``DslSyntaxError``."""
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as err:
        message, line, column = describe_lark_error(err, text, source, TERMINAL_NAMES)
        raise DslSyntaxError(f"cannot read program: {message}", line, column) from None
    root = tree.children[0]
    assert isinstance(root, Tree)
    return _Builder(text, source).call(root)


class _Builder:
    """Builds nodes from the parse tree, typing constants by the signature slot they fill."""

    def __init__(self, text: str, source: str | None) -> None:
        self.text = text
        self.source = source

    def fail(self, message: str, token: Token) -> DslSyntaxError:
        line, column = token.line or 0, token.column or 0
        where = f"{self.source}:{line}:{column}" if self.source else f"{line}:{column}"
        context = caret_context(self.text, line, column)
        return DslSyntaxError(f"cannot read program: {where}: {message}\n{context}", line, column)

    def call(self, tree: Tree) -> Call:
        name_tok = tree.children[0]
        assert isinstance(name_tok, Token)
        sig = SIGNATURES.get(str(name_tok))
        if sig is None:
            raise self.fail(unknown_op_message(str(name_tok)), name_tok)
        raw_args = tree.children[1:]
        wanted = sig.param_types(len(raw_args))
        if wanted is None:
            raise self.fail(
                f"{sig.name} takes {sig.arity_text()} but got {len(raw_args)} argument(s)", name_tok
            )
        args: list[Call | Constant] = []
        for i, (raw, want) in enumerate(zip(raw_args, wanted, strict=True)):
            assert isinstance(raw, Tree)
            if raw.data == "call":
                args.append(self.call(raw))
                continue
            tok = raw.children[0]
            assert isinstance(tok, Token)
            if not want.is_constant:
                raise self.fail(
                    f"argument {i + 1} of {sig.name} must be an {want} expression, got the word {str(tok)!r}",
                    tok,
                )
            args.append(Constant(want, _constant_name(tok)))
        return Call(sig.name, tuple(args))


def _constant_name(tok: Token) -> str:
    text = str(tok)
    return str(json.loads(text)) if tok.type == "STRING" else text
