"""``progport show``: picture of a task's scene (as seen from across the table) with its instruction."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from progport.errors import ConfigError


def register(app: typer.Typer) -> None:
    """Add ``progport show`` to the app."""

    @app.command("show")
    def show(
        task: Annotated[
            str, typer.Argument(help="Task id, e.g. put-blocks-in-bowls (see `progport tasks`).")
        ],
        seed: Annotated[int, typer.Option("--seed", min=0, help="Episode seed (0 or more).")],
        out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
        split: Annotated[
            str | None, typer.Option("--split", help="train, val or test (default: the seed's split).")
        ] = None,
        gif: Annotated[
            bool, typer.Option("--gif", help="Also record the oracle's rollout as <out>.gif.")
        ] = False,
        renderer: Annotated[str, typer.Option("--renderer", help="fast (default) or cliport.")] = "fast",
        scale: Annotated[int, typer.Option("--scale", min=1, max=8, help="Pixels per heightmap cell.")] = 3,
    ) -> None:
        """Write the top-down scene of TASK at SEED with the instruction under it."""
        from progport.commands._options import check_cache_dir, check_output_file
        from progport.tasks.env import TabletopEnv
        from progport.tasks.registry import get_task
        from progport.tasks.render import renderer_class
        from progport.tasks.scene_picture import scene_picture
        from progport.tasks.seeds import seed_split

        cls = get_task(task)
        chosen = split or (
            seed_split(seed) if seed >= 0 and seed_split(seed) in cls.splits else cls.splits[0]
        )
        if out.suffix.lower() != ".png":
            raise ConfigError(f"--out {str(out)!r} must end in .png")
        check_output_file(out, "--out")
        check_cache_dir()
        renderer_class(renderer)
        env = TabletopEnv(task, split=chosen, renderer=renderer)
        try:
            if gif:
                from progport.tasks.demonstrator_run import run_demonstrator
                from progport.tasks.demos import write_gif

                result = run_demonstrator(env, seed, record=True)
                assert result.episode is not None
                write_gif(out.with_suffix(".gif"), result.episode, scale=scale)
                typer.echo(
                    f"wrote {out.with_suffix('.gif')} ({result.steps} steps, total reward {result.total_reward:.3f})"
                )
            obs = env.begin(seed).observation
            instruction = obs.instruction
            scene_picture(obs.rgb, instruction, scale).save(out)
        finally:
            env.close()
        typer.echo(f"wrote {out}: {task} ({chosen}, seed {seed}): {instruction}")
