"""``progport check-task TASK``: determinism by seed, oracle success and instruction coverage of a task.

Prints one line per check (``ok``/``FAIL``, name, detail), or with ``--json`` one JSON object per check
then a summary object ``{"task", "ok"}``. Exits 0 when every check passed, 1 when one failed, and 2
(one ``error:`` line) for an unknown task or a bad ``--seeds``, before any episode runs.
"""

from __future__ import annotations

from typing import Annotated

import typer

from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add ``progport check-task`` to the app."""

    @app.command("check-task")
    def check_task(
        task: Annotated[str, typer.Argument(help="Task id (see `progport tasks`).")],
        seeds: Annotated[
            int, typer.Option("--seeds", help="Oracle episodes to run (the split's first seeds).")
        ] = 3,
        as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object per check.")] = False,
    ) -> None:
        """Check that TASK is deterministic by seed, its oracle succeeds and its instructions parse."""
        from progport.pipeline.check_task import check_task as run_checks

        report = run_checks(task, seeds)
        for check in report.checks:
            if as_json:
                typer.echo(jsonfile.dumps({"task": task, "check": check.name, "ok": check.ok, "detail": check.detail}))
            else:
                typer.echo(f"{'ok  ' if check.ok else 'FAIL'} {check.name}: {check.detail}")
        if as_json:
            typer.echo(jsonfile.dumps({"task": task, "ok": report.ok}))
        if not report.ok:
            raise typer.Exit(1)
