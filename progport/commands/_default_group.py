"""A command group with a default command: ``progport demos TASK ...`` keeps meaning ``demos generate``.

``progport demos`` was one command before it gained subcommands (``import``, ``export``); scripts call
``progport demos TASK --n N --out OUT``. ``DefaultGroup`` hands every argument list whose first word is
not one of its subcommands (nor ``--help``) to its default command, so that form, its output, its
errors and its exit codes stay exactly as they were, while ``progport demos --help`` lists every
subcommand. No task is named like a subcommand, so no call is ambiguous.
"""

from __future__ import annotations

from typing import Any, ClassVar

from typer.core import TyperGroup  # Typer's own (vendored) click: its Context is not click's


class DefaultGroup(TyperGroup):
    """A Typer group that runs ``default_command`` when the first argument names no subcommand."""

    default_command: ClassVar[str] = ""
    usage_arguments: ClassVar[str] = "[ARGS]... | COMMAND [ARGS]..."

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        """Put the default command's name in front of arguments that do not start with a subcommand."""
        first = args[0] if args else None
        if first is None or (first not in self.commands and first not in ctx.help_option_names):
            args = [self.default_command, *args]
        return super().parse_args(ctx, args)

    def format_usage(self, ctx: Any, formatter: Any) -> None:
        """Both forms: the default command's arguments directly, or a subcommand."""
        formatter.write_usage(ctx.command_path, self.usage_arguments)


class DemosGroup(DefaultGroup):
    """``progport demos``: ``generate`` (the default: ``progport demos TASK ...``), ``import``, ``export``."""

    default_command: ClassVar[str] = "generate"
    usage_arguments: ClassVar[str] = "TASK --n N --out OUT [OPTIONS] | COMMAND [ARGS]..."
