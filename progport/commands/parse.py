"""``progport parse``: instructions -> programs (plain text or one JSON object per sentence).

Each TEXT argument is one instruction; ``--file PATH`` (``-`` = stdin) adds one per non-blank line.
Sentences that fail to parse are reported (plain or JSON) and the command still exits 0; a bad
option or an unreadable file exits 2 with a one-line message.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from progport.errors import ConfigError, DataError


def read_sentences(texts: list[str] | None, file: str | None) -> list[str]:
    """Sentences from TEXT arguments, then from ``file`` (one per non-blank line; '-' reads stdin)."""
    sentences = list(texts or [])
    if file is not None:
        try:
            content = sys.stdin.read() if file == "-" else Path(file).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise DataError(f"--file {file}: no such file") from None
        except IsADirectoryError:
            raise DataError(f"--file {file}: is a directory, not a file") from None
        except (OSError, UnicodeDecodeError) as err:
            raise DataError(f"--file {file}: cannot read: {err}") from None
        sentences.extend(line.strip() for line in content.splitlines() if line.strip())
    if not sentences:
        raise ConfigError("nothing to parse: give instructions as TEXT arguments or with --file PATH")
    return sentences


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
    ) -> None:
        """Parse instructions into DSL programs with the CCG."""
        from progport.ccg import Parser, load_lexicon
        from progport.ccg.render import format_result

        if nbest < 1:
            raise ConfigError(f"--nbest must be at least 1, got {nbest}")
        sentences = read_sentences(text, file)
        parser = Parser(load_lexicon(lexicon))
        for sentence in sentences:
            result = parser.parse(sentence, nbest=nbest)
            if as_json:
                typer.echo(json.dumps(result.to_json(explain=explain), ensure_ascii=False))
            else:
                typer.echo(format_result(result, explain))
