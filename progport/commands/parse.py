"""``progport parse``: instructions -> programs (plain text or one JSON object per sentence).

Each TEXT argument is one instruction; ``--file PATH`` (``-`` = stdin) adds one per non-blank line.
Sentences that fail to parse are reported (plain or JSON) and the command still exits 0. Bad input
exits 2 with a one-line message before anything is parsed: a bad option, an unreadable file, text
that is not valid UTF-8 (named by argument or line and byte offset), or an instruction over the
parser's length limits. Output is always UTF-8, whatever the locale. ``--learn FILE`` keeps the
words bootstrapping inferred (word, category, meaning, how often seen) in a user lexicon that later
``--learn FILE`` runs load (docs/lexicon.md).
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from progport.errors import ConfigError, DataError

if TYPE_CHECKING:
    from progport.ccg.parser import ParserConfig

_NEWLINE = re.compile(r"\r\n?|\n")  # universal newlines, as Python's text files read them
_NEWLINE_BYTES = re.compile(rb"\r\n?|\n")


@dataclass(frozen=True)
class Instruction:
    """One instruction to parse and where it came from (``argument 2``, ``--file in.txt line 7``)."""

    text: str
    origin: str


def _argument_text(text: str, number: int) -> str:
    """A TEXT argument checked to be valid Unicode from valid UTF-8.

    On POSIX, argv bytes that are not UTF-8 reach Python as lone surrogates (surrogateescape);
    printed back they would make the output invalid UTF-8, so they are an error naming the offset.
    """
    try:
        raw = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError as err:
        raise DataError(
            f"argument {number}: unpaired surrogate U+{ord(text[err.start]):04X} at character {err.start}"
        ) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise DataError(
            f"argument {number} is not valid UTF-8: byte 0x{raw[err.start]:02x} at byte offset {err.start}"
        ) from None


def decode_lines(data: bytes, name: str) -> list[tuple[int, str]]:
    """(line number, stripped text) of the non-blank lines of ``data``, which must be UTF-8.

    Invalid UTF-8 is a ``DataError`` naming the line and the byte offset (in the line and in the
    input); a leading byte-order mark is dropped.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        breaks = list(_NEWLINE_BYTES.finditer(data, 0, err.start))
        line_start = breaks[-1].end() if breaks else 0
        raise DataError(
            f"--file {name}: line {len(breaks) + 1} is not valid UTF-8: byte 0x{data[err.start]:02x} at "
            f"byte offset {err.start - line_start} of the line ({err.start} of the input)"
        ) from None
    lines = _NEWLINE.split(text.removeprefix("\ufeff"))
    return [(number, line.strip()) for number, line in enumerate(lines, 1) if line.strip()]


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
    stdin), each valid Unicode and named by where it came from."""
    found = [Instruction(_argument_text(t, i), f"argument {i}") for i, t in enumerate(texts or [], 1)]
    if file is not None:
        found.extend(
            Instruction(line, f"--file {file} line {number}")
            for number, line in decode_lines(_read_bytes(file), file)
        )
    if not found:
        raise ConfigError("nothing to parse: give instructions as TEXT arguments or with --file PATH")
    return found


def check_lengths(instructions: list[Instruction], config: ParserConfig) -> None:
    """Raise a ``ConfigError`` for the first instruction over the parser's length limits."""
    for instruction in instructions:
        problem = config.length_problem(instruction.text)
        if problem is not None:
            raise ConfigError(f"{instruction.origin}: {problem}")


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
        from progport.ccg.learned import load_with_learned, writable_problem, write_learned

        if nbest < 1:
            raise ConfigError(f"--nbest must be at least 1, got {nbest}")
        config = ParserConfig()
        instructions = read_instructions(text, file)
        check_lengths(instructions, config)  # all of them, before any work
        problem = writable_problem(learn) if learn is not None else None
        if problem is not None:
            raise ConfigError(f"--learn: {problem}")
        learned = load_with_learned(lexicon, learn) if learn is not None else None
        parser = Parser(learned.lexicon if learned is not None else load_lexicon(lexicon), config)
        base: list[Parser] = []  # without the learned words, for a sentence they make fail
        results = []
        for instruction in instructions:
            result = parser.parse(instruction.text, nbest=nbest)
            if learned is not None and not result.ok and learned.words:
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
            write_learned(learn, learned.learn(results))
