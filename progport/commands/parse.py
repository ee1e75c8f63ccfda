"""``progport parse``: instructions -> programs (plain text or one JSON object per sentence).

Each TEXT argument is one instruction; ``--file PATH`` (``-`` = stdin) adds one per non-blank line.
Sentences that fail to parse are reported (plain or JSON) and the command still exits 0. Bad input
exits 2 with a one-line message before anything is parsed: a bad option, an unreadable file, or a
TEXT argument that is not valid UTF-8 or is over the parser's length limits. A ``--file`` line with
such a problem is one failed sentence of the batch instead: its record (an ``error`` like any other
failure, its message naming the line) comes in its place and the other lines still parse. Output
is always UTF-8, whatever the locale. ``--learn FILE`` keeps the
words bootstrapping inferred (word, category, meaning, how often seen) in a user lexicon that later
``--learn FILE`` runs load (docs/lexicon.md).
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from progport.errors import ConfigError, DataError

if TYPE_CHECKING:
    from progport.ccg.parser import ParserConfig
    from progport.ccg.results import ParseResult

_NEWLINE_BYTES = re.compile(rb"\r\n?|\n")  # universal newlines, as Python's text files read them


@dataclass(frozen=True)
class Instruction:
    """One instruction to parse and where it came from (``argument 2``, ``--file in.txt line 7``)."""

    text: str
    origin: str
    problem: str | None = None  # why it cannot be parsed (a --file line's input error), None: parse it


def argument_text(text: str, where: str) -> str:
    """A command-line argument (``where``: ``argument 2``) checked to be valid Unicode from valid UTF-8.

    On POSIX, argv bytes that are not UTF-8 reach Python as lone surrogates (surrogateescape);
    printed back they would make the output invalid UTF-8, so they are an error naming the offset.
    """
    try:
        raw = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError as err:
        raise DataError(
            f"{where}: unpaired surrogate U+{ord(text[err.start]):04X} at character {err.start}"
        ) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise DataError(
            f"{where} is not valid UTF-8: byte 0x{raw[err.start]:02x} at byte offset {err.start}"
        ) from None


def decode_lines(data: bytes, name: str) -> list[Instruction]:
    """The non-blank lines of ``data`` (universal newlines), stripped, each decoded as UTF-8 on its own.

    A line that is not valid UTF-8 keeps its text with the bad bytes escaped (``\\xff``) and a
    ``problem`` naming the line and the first bad byte's offset (in the line and in the input), so
    the other lines still parse; a leading byte-order mark is dropped.
    """
    found: list[Instruction] = []
    start = 0
    for number, brk in enumerate([*_NEWLINE_BYTES.finditer(data), None], 1):
        end = brk.start() if brk is not None else len(data)
        raw, problem = data[start:end], None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as err:
            text = raw.decode("utf-8", "backslashreplace")
            problem = (
                f"--file {name} line {number}: not valid UTF-8: byte 0x{raw[err.start]:02x} at byte "
                f"offset {err.start} of the line ({start + err.start} of the input)"
            )
        text = (text.removeprefix("\ufeff") if number == 1 else text).strip()
        if text:
            found.append(Instruction(text, f"--file {name} line {number}", problem))
        start = brk.end() if brk is not None else end
    return found


def _read_bytes(file: str) -> bytes:
    """The bytes of ``file`` ('-' = stdin); a missing or unreadable file is a ``DataError``."""
    try:
        if file != "-":
            return Path(file).read_bytes()
        stdin = sys.stdin
        buffer = getattr(stdin, "buffer", None)
        if buffer is not None:
            data: bytes = buffer.read()
            return data
        return stdin.read().encode("utf-8", "surrogateescape")  # a text-only stdin (embedding)
    except FileNotFoundError:
        raise DataError(f"--file {file}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"--file {file}: is a directory, not a file") from None
    except (OSError, UnicodeError) as err:
        raise DataError(f"--file {file}: cannot read: {err}") from None


def read_instructions(texts: list[str] | None, file: str | None) -> list[Instruction]:
    """Instructions from TEXT arguments, then from ``file`` (one per non-blank line; '-' reads
    stdin), named by where they came from; TEXT arguments must be valid UTF-8, a line that is not
    carries its ``problem``."""
    where = [f"argument {i}" for i in range(1, len(texts or []) + 1)]
    found = [Instruction(argument_text(t, at), at) for t, at in zip(texts or [], where, strict=True)]
    if file is not None:
        found.extend(decode_lines(_read_bytes(file), file))
    if not found:
        raise ConfigError("nothing to parse: give instructions as TEXT arguments or with --file PATH")
    return found


def check_lengths(instructions: list[Instruction], config: ParserConfig) -> list[Instruction]:
    """``instructions`` with the parser's length limits checked: a TEXT argument over them is a
    ``ConfigError`` (the first one), a ``--file`` line over them gets it as its ``problem``."""
    checked = []
    for instruction in instructions:
        problem = None if instruction.problem else config.length_problem(instruction.text)
        if problem is not None and instruction.origin.startswith("argument "):
            raise ConfigError(f"{instruction.origin}: {problem}")
        if problem is not None:
            instruction = replace(instruction, problem=f"{instruction.origin}: {problem}")
        checked.append(instruction)
    return checked


def input_failure(instruction: Instruction) -> ParseResult:
    """The failed result of a line that cannot be parsed: the shape of any other parse failure."""
    from progport.ccg.results import ParseFailure, ParseResult

    assert instruction.problem is not None
    return ParseResult(instruction.text, (), failure=ParseFailure(instruction.problem))


def register(app: typer.Typer) -> None:
    """Add the ``parse`` command."""

    @app.command("parse")
    def parse_command(
        text: Annotated[
            list[str] | None, typer.Argument(help="Instructions to parse, one per argument (quote each).")
        ] = None,
        file: Annotated[
            str | None,
            typer.Option(
                "--file",
                "-f",
                metavar="PATH",
                help="Also read instructions from PATH, one per line ('-' = stdin).",
            ),
        ] = None,
        as_json: Annotated[
            bool, typer.Option("--json", help="Print one JSON object per instruction.")
        ] = False,
        lexicon: Annotated[
            Path | None,
            typer.Option(
                "--lexicon", metavar="PATH", help="Lexicon file (default: the shipped benchmark lexicon)."
            ),
        ] = None,
        nbest: Annotated[
            int, typer.Option("--nbest", metavar="K", help="Show up to K distinct programs per instruction.")
        ] = 1,
        explain: Annotated[bool, typer.Option("--explain", help="Show the best derivation.")] = False,
        learn: Annotated[
            Path | None,
            typer.Option(
                "--learn",
                metavar="FILE",
                help="Load the learned words of FILE (a user lexicon; created if missing) and add to it "
                "the words bootstrapped here, with how often each was seen.",
            ),
        ] = None,
    ) -> None:
        """Parse instructions into DSL programs with the CCG."""
        from progport.ccg import Parser, ParserConfig, load_lexicon
        from progport.ccg.display import format_result
        from progport.ccg.user_lexicon import load_with_learned, update_learned, writable_problem

        if nbest < 1:
            raise ConfigError(f"--nbest must be at least 1, got {nbest}")
        config = ParserConfig()
        instructions = read_instructions(text, file)
        instructions = check_lengths(instructions, config)  # all of them, before any work
        problem = writable_problem(learn) if learn is not None else None
        if problem is not None:
            raise ConfigError(f"--learn: {problem}")
        learned = load_with_learned(lexicon, learn) if learn is not None else None
        parser = Parser(learned.lexicon if learned is not None else load_lexicon(lexicon), config)
        base: list[Parser] = []  # without the learned words, for a sentence they make fail
        results = []
        for instruction in instructions:
            if instruction.problem is not None:
                result = input_failure(instruction)
            else:
                result = parser.parse(instruction.text, nbest=nbest)
            if learned is not None and not result.ok and learned.words and instruction.problem is None:
                if not base:
                    base.append(Parser(load_lexicon(lexicon), config))
                retry = base[0].parse(instruction.text, nbest=nbest)
                result = retry if retry.ok else result
            results.append(result)
            if as_json:
                line = json.dumps(result.to_json(explain=explain), ensure_ascii=False)
            else:
                line = format_result(result, explain)
            typer.echo(line.encode("utf-8"))  # bytes: UTF-8 whatever the locale's encoding
        if learn is not None and learned is not None:
            update_learned(learn, learned.words, learned.learn(results))
