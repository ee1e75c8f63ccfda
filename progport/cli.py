"""The ``progport`` command line: a Typer app whose subcommands live in ``progport.commands``.

Each module in ``progport/commands/`` defines ``register(app)``; modules import their heavy
dependencies (torch, pybullet) inside the command functions so ``progport --help`` stays fast.
A ``ProgportError`` raised by a command becomes a one-line message on stderr and exit status 2.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import typer

from progport import __version__, commands
from progport.errors import ProgportError


def build_app() -> typer.Typer:
    """Create the Typer app and let every command module register its commands on it."""
    app = typer.Typer(
        name="progport",
        help="Parse manipulation instructions into programs and run them on a simulated robot.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )

    @app.callback(invoke_without_command=True)
    def _root(
        version: bool = typer.Option(False, "--version", help="Print the version and exit."),
    ) -> None:
        if version:
            typer.echo(__version__)
            raise typer.Exit(0)

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(app)
    return app


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: every failure ends as one line on stderr and a non-zero status."""
    app = build_app()
    try:
        code = app(args=argv, standalone_mode=False, prog_name="progport")
    except ProgportError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("aborted", err=True)
        sys.exit(130)
    except typer.TyperException as exc:  # usage errors: unknown option, bad value, missing argument
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {' '.join(message.split())}", err=True)
        sys.exit(getattr(exc, "exit_code", 2))
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
