"""``progport demos``: generate oracle demonstration datasets (resumable, parallel, checksummed), and
``demos import`` / ``demos export`` a user's own demonstrations (docs/real-robot.md).

``progport demos TASK --n N --out OUT`` is ``progport demos generate TASK ...`` (``DefaultGroup``): that
form, its output and its exit codes are kept exactly as they were before the subcommands existed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from progport.commands import _options as opt


def register(app: typer.Typer) -> None:
    """Add the ``progport demos`` group (``generate``, the default; ``import``; ``export``) to the app."""
    from progport.commands._default_group import DemosGroup

    demos_app = typer.Typer(
        cls=DemosGroup,
        help="Demonstrations: `progport demos TASK --n N --out OUT` (generate) writes oracle episodes; "
        "`demos import DIR --out DATA` stores your own recorded ones for `progport train --data DATA`; "
        "`demos export SRC --out DIR` writes episodes in the folder format import reads.",
        short_help="Generate oracle demonstrations; import or export your own.",
    )
    app.add_typer(demos_app, name="demos")

    @demos_app.command("generate")
    def demos(
        task: Annotated[str, typer.Argument(help="Task id (see `progport tasks`).")],
        n: Annotated[int, typer.Option("--n", help="Number of successful episodes to keep.")],
        out: Annotated[
            Path, typer.Option("--out", help="Output folder; episodes go to OUT/<task>-<split>/.")
        ],
        split: Annotated[str, typer.Option("--split", help="train, val or test.")] = "train",
        workers: Annotated[
            int | None,
            typer.Option("--workers", help="Parallel workers (default 1; with a Ray cluster, all its CPUs)."),
        ] = None,
        as_json: Annotated[
            bool, typer.Option("--json", help="Print the summary as one JSON line (last line).")
        ] = False,
        gif: Annotated[bool, typer.Option("--gif", help="Also write a GIF of each kept episode.")] = False,
        renderer: Annotated[str, typer.Option("--renderer", help="fast (default) or cliport.")] = "fast",
        executor: Annotated[str, typer.Option("--executor", help=opt.EXECUTOR_HELP)] = "local",
        ray_address: Annotated[str | None, typer.Option("--ray-address", help=opt.RAY_ADDRESS_HELP)] = None,
    ) -> None:
        """Write N successful oracle episodes of TASK; rerunning skips the episodes already written."""
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        from progport.commands._options import check_cache_dir, check_output_folder
        from progport.runners import open_pool
        from progport.tasks.demos import DemoConfig, check_not_imported, folder_lock, generate
        from progport.tasks.render import renderer_class

        check_output_folder(out, "--out")
        check_cache_dir()
        renderer_class(renderer)
        where = opt.executor_config(executor, workers, ray_address)
        config = DemoConfig(
            task=task, split=split, n=n, out=out, workers=workers or 1, gif=gif, renderer=renderer
        )
        check_not_imported(config)
        console = Console(stderr=True)
        columns = (
            TextColumn(f"{task} {split}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[attempts]} attempts"),
            TimeElapsedColumn(),
        )
        with (
            folder_lock(config.folder),
            open_pool(where) as pool,
            Progress(*columns, console=console, transient=as_json) as bar,
        ):
            job = bar.add_task("episodes", total=n, attempts=0)

            def update(done: int, attempts: int) -> None:
                bar.update(job, completed=done, attempts=attempts)

            summary = generate(config, update, pool)
        if as_json:
            typer.echo(summary.as_json())
        else:
            typer.echo(
                f"{summary.episodes} episodes in {config.folder} from {summary.attempts} attempts "
                f"(mean reward {summary.mean_reward:.3f}, {summary.seconds_per_episode:.2f} s per attempt)"
            )

    register_folder_commands(demos_app)


def register_folder_commands(demos_app: typer.Typer) -> None:
    """Add ``demos import`` and ``demos export`` (the demonstrations folder format) to the group."""

    @demos_app.command("import")
    def import_folder(
        folder: Annotated[Path, typer.Argument(help="Demonstrations folder (DIR/episodes.jsonl and its files).")],
        out: Annotated[
            Path, typer.Option("--out", help="Data folder; episodes go to OUT/<task>-<split>/ (train --data).")
        ],
        task: Annotated[
            str | None, typer.Option("--task", help="Task id of the episodes that have no 'task' of their own.")
        ] = None,
        split: Annotated[str, typer.Option("--split", help="train, val or test.")] = "train",
    ) -> None:
        """Check every step and file of FOLDER, then store its episodes in progport's episode format."""
        from progport.commands._options import check_output_folder
        from progport.io.jsonfile import dumps
        from progport.pipeline.demos_import import check_task, import_demos

        check_output_folder(out, "--out")
        check_task(task, split)
        typer.echo(dumps(import_demos(folder, out, task, split)))

    @demos_app.command("export")
    def export_folder(
        src: Annotated[Path, typer.Argument(help="A demos folder (OUT/<task>-<split>/) or a folder of them.")],
        out: Annotated[Path, typer.Option("--out", help="Folder to write episodes.jsonl and its images into.")],
    ) -> None:
        """Write progport episodes as a demonstrations folder (the format `demos import` reads)."""
        from progport.commands._options import check_output_folder
        from progport.io.jsonfile import dumps
        from progport.pipeline.demos_export import export_demos

        check_output_folder(out, "--out")
        typer.echo(dumps(export_demos(src, out)))
