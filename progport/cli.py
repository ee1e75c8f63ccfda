"""The ``progport`` command line: a Typer app whose subcommands live in ``progport.commands``.

Each module in ``progport/commands/`` defines ``register(app)``; modules import their heavy
dependencies (torch, pybullet) inside the command functions so ``progport --help`` stays fast.
A ``ProgportError`` raised by a command becomes a one-line message on stderr and exit status 2, and
so does an ``OSError`` (a full disk, a read-only or unwritable folder: ``cannot write FILE: REASON``).
SIGINT and SIGTERM are handled alike (``progport.signals``): each interrupts the command as Ctrl-C
does (the trainer checkpoints first, atomic writes clean up), then the process exits with the
shell's status for the signal: 130 for SIGINT, 143 for SIGTERM.
"""

from __future__ import annotations

import errno
import importlib
import os
import pkgutil
import sys

import typer

from progport import __version__, commands, signals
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
        if info.name.startswith("_"):  # shared helpers of the commands, not commands
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(app)
    return app


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: every failure ends as one line on stderr and a non-zero status."""
    app = build_app()
    try:
        with signals.interrupts_alike():
            code = app(args=argv, standalone_mode=False, prog_name="progport")
    except ProgportError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)
    except KeyboardInterrupt as err:
        _interrupted(signals.exit_status(err))
    except OSError as err:  # the machine refused: a full disk, a read-only or unwritable folder
        typer.echo(f"error: {_os_error(err)}", err=True)
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort as exc:
        if isinstance(exc.__cause__, KeyboardInterrupt):  # click versions that wrap the interrupt
            _interrupted(signals.exit_status(exc.__cause__))
        typer.echo("aborted", err=True)
        sys.exit(130)
    except typer.TyperException as exc:  # usage errors: unknown option, bad value, missing argument
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {' '.join(message.split())}", err=True)
        sys.exit(getattr(exc, "exit_code", 2))
    if code == 130:  # typer turns KeyboardInterrupt (and so Terminated) into Exit(130) and returns it
        _interrupted(signals.exit_status())
    sys.exit(code if isinstance(code, int) else 0)


WRITE_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG})


def _os_error(err: OSError) -> str:
    """One line for an ``OSError``: ``cannot write FILE: No space left on device``, ``FILE: Permission denied``."""
    reason = err.strerror or str(err)
    if err.filename is None:
        return f"cannot write: {reason}" if err.errno in WRITE_ERRORS else reason
    name = os.fsdecode(err.filename)
    return f"cannot write {name}: {reason}" if err.errno in WRITE_ERRORS else f"{name}: {reason}"


def _interrupted(status: int) -> None:
    typer.echo("interrupted" if status == 130 else f"terminated ({signals.signal_name(status)})", err=True)
    sys.exit(status)


if __name__ == "__main__":
    main()
