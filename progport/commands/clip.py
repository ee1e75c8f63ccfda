"""``progport clip corpus``: progport's own small CLIP, starting with its captioned-image pretraining corpus.

Each subcommand is one function registered on the ``clip`` group in ``register``; a new one (``clip
pretrain``) is another function and one more line there.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add the ``progport clip`` command group to the app."""
    clip_app = typer.Typer(help="Progport's own small CLIP: its pretraining corpus, pretraining and evaluation.", no_args_is_help=True)
    app.add_typer(clip_app, name="clip")
    clip_app.command("corpus")(corpus)
    from progport.commands._clip_pretrain import add_pretrain_commands

    add_pretrain_commands(clip_app)  # pretrain, eval


def corpus(
    out: Annotated[Path, typer.Option("--out", help="Corpus folder (manifest.json, shards/, preview.png).")],
    n: Annotated[int, typer.Option("--n", help="Images in the corpus.")] = 1000,
    seed: Annotated[int, typer.Option("--seed", help="Seed of every image and caption (shard i: [seed, i]).")] = 0,
    size: Annotated[int, typer.Option("--size", help="Image width and height in pixels (64..224).")] = 96,
    exclude_split: Annotated[
        str | None,
        typer.Option("--exclude-split", help="test: leave out every concept unseen in the benchmark (the control)."),
    ] = None,
    workers: Annotated[int, typer.Option("--workers", help="Processes drawing shards (same bytes as 1).")] = 1,
    shard_size: Annotated[int, typer.Option("--shard-size", help="Images per shard file.")] = 500,
    as_json: Annotated[bool, typer.Option("--json", help="Print only the summary's JSON line.")] = False,
) -> None:
    """Captioned images of colours, shapes, letters, digits and household objects for CLIP pretraining;
    rerunning the same command resumes it. Prints one JSON line (images, images/s, bytes)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from progport.commands._options import check_cache_dir, check_output_folder
    from progport.pipeline.clip.corpus import CorpusConfig, check_folder, generate_corpus

    check_output_folder(out, "--out")
    check_cache_dir()
    config = CorpusConfig.build(
        out=out, n=n, seed=seed, size=size, exclude_split=exclude_split, workers=workers, shard_size=shard_size
    )
    check_folder(config)
    columns = (TextColumn("clip corpus"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())

    @contextmanager
    def bar(total: int) -> Iterator[Callable[[int], None]]:
        with Progress(*columns, console=Console(stderr=True), transient=as_json) as shown:
            job = shown.add_task("images", total=total)
            yield lambda done: shown.update(job, completed=done)

    summary = generate_corpus(config, bar)
    typer.echo(jsonfile.dumps(summary.as_json()))
