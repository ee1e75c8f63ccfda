"""``progport lexicon check PATH``: validate a CCG lexicon file and print its size or its errors.

An invalid file gets one line per problem (``file:line:column: message``, every syntax error of
the file, or once it parses every other problem), a summary line, and exit status 2. A ``.json``
file is a learned lexicon (``progport parse --learn``), checked on top of the lexicon it extends.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    """Add the ``lexicon`` command group."""
    group = typer.Typer(help="Inspect and validate CCG lexicon files.", no_args_is_help=True)

    @group.command("check")
    def check(
        path: Annotated[
            Path,
            typer.Argument(
                metavar="PATH", help="The lexicon (.lex) file, or a learned lexicon (.json), to validate."
            ),
        ],
        base: Annotated[
            Path | None,
            typer.Option(
                "--lexicon",
                metavar="PATH",
                help="For a learned lexicon: the lexicon it extends (default: the shipped one).",
            ),
        ] = None,
    ) -> None:
        """Validate a lexicon: syntax, declared categories, families, semantic types (exit 2 if invalid)."""
        from progport.ccg.lexicon import LexiconError, load_lexicon

        if path.suffix == ".json":
            _check_learned(path, base)
            return
        try:
            lexicon = load_lexicon(path)
        except LexiconError as err:
            for problem in err.errors:  # the located message, without the caret context under it
                typer.echo(problem.splitlines()[0])
            typer.echo(f"{path}: invalid ({len(err.errors)} problem(s))")
            raise typer.Exit(2) from None
        typer.echo(
            f"{path}: ok: {len(lexicon)} entries, {len(lexicon.phrases)} words and phrases, "
            f"{len(lexicon.families)} families, {len(lexicon.primitives)} categories"
        )

    app.add_typer(group, name="lexicon")


def _check_learned(path: Path, base: Path | None) -> None:
    """Validate a learned lexicon (``progport parse --learn``) against the lexicon it extends."""
    from progport.ccg.user_lexicon import check_learned, read_learned
    from progport.errors import DataError

    try:
        words = read_learned(path)
        if not path.exists():
            raise DataError(f"{path}: no such file")
        problems = check_learned(words, base, str(path))
    except DataError as err:
        problems = [str(err)]
        words = ()
    if problems:
        for problem in problems:
            typer.echo(problem)
        typer.echo(f"{path}: invalid ({len(problems)} problem(s))")
        raise typer.Exit(2)
    seen = sum(w.count for w in words)
    typer.echo(f"{path}: ok: {len(words)} learned words ({seen} sightings)")
