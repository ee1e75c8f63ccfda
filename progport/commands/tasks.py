"""``progport tasks``: list the registered benchmark tasks with their splits, step limits and primitives."""

from __future__ import annotations

from typing import Any

import typer

from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add ``progport tasks`` to the app."""

    @app.command("tasks")
    def tasks(as_json: bool = typer.Option(False, "--json", help="Print one JSON object per task.")) -> None:
        """List every task id with its splits, step limit, primitive and one-line description."""
        from progport.tasks.registry import TASKS

        rows: list[dict[str, Any]] = []
        for name in TASKS.names():
            cls = TASKS.get(name)
            rows.append(
                {
                    "task": name,
                    "splits": list(cls.splits),
                    "max_steps": cls.max_steps,
                    "primitive": cls.primitive,
                    "description": cls.describe(),
                }
            )
        if as_json:
            for row in rows:
                typer.echo(jsonfile.dumps(row))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table()
        for column in ("task", "splits", "max steps", "primitive"):
            table.add_column(column, no_wrap=True)
        table.add_column("description")
        for row in rows:
            table.add_row(
                str(row["task"]),
                ",".join(row["splits"]),
                str(row["max_steps"]),
                str(row["primitive"]),
                str(row["description"]),
            )
        Console().print(table)
