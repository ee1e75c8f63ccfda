"""``progport run``: whole episodes through parser, program executor and robot; reports the score."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import typer

from progport.commands import _options as opt
from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add ``progport run`` to the app."""

    @app.command("run")
    def run(
        task: str = typer.Argument(..., help="Task id (see `progport tasks`)."),
        grounding: str | None = opt.grounding_option("oracle"),
        action: str = opt.action_option("heuristic"),
        split: str = typer.Option("test", "--split", help="Dataset split whose seeds and vocabulary to use."),
        episodes: int = typer.Option(10, "--episodes", min=1, help="Number of episodes."),
        seed: int | None = typer.Option(
            None,
            "--seed",
            min=0,
            help="First episode seed, a seed of --split (default: the split's first); episodes are 2 apart.",
        ),
        viz: Path | None = typer.Option(
            None, "--viz", help="Write a PNG per step (masks, pick, place) and run-config.json here."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON summary line last on stdout."),
        checkpoint: Path | None = opt.checkpoint_option(),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        device: str = opt.device_option(),
        renderer: str = typer.Option("fast", "--renderer", help=opt.RENDERER_HELP),
        lexicon: Path | None = opt.lexicon_option(),
        workers: int | None = opt.workers_option("episodes"),
        threads: int | None = opt.threads_option(),
        executor: str = opt.executor_option(),
        ray_address: str | None = opt.ray_address_option(),
    ) -> None:
        """Run episodes: each step parses the instruction, executes the program and acts."""
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        from progport.pipeline.evaluation.stats import summarize
        from progport.pipeline.rollout.build import build_policy
        from progport.pipeline.rollout.episode import EpisodeResult, score
        from progport.pipeline.rollout.units import EpisodeJob, adopt, play_episodes, release
        from progport.pipeline.training.run import set_threads
        from progport.runners import open_pool
        from progport.tasks.seeds import episode_seeds, seed_span

        opt.check_output_folder(viz, "--viz")
        opt.check_cache_dir()
        seeds = episode_seeds(split, episodes, seed)  # a seed of another split is refused up front
        where = opt.executor_config(executor, workers, ray_address)
        set_threads(threads)
        grounding, config = opt.policy_config(
            "oracle",
            grounding=grounding,
            action=action,
            device=device,
            checkpoint=checkpoint,
            clip_checkpoint=clip_checkpoint,
            grounding_checkpoint=grounding_checkpoint,
            grounding_options=grounding_option,
            lexicon=lexicon,
            env={"task": task, "split": split, "renderer": renderer},
            episodes={"count": episodes, "first_seed": seed},
        )
        policy = build_policy(config)  # here too: a bad checkpoint or lexicon fails before any work
        acting_with = policy.action.checkpoint
        console = Console(stderr=True)
        if acting_with is not None:
            console.print(
                f"{action}: acting with checkpoint {acting_with}",
                highlight=False,
                markup=False,
                soft_wrap=True,
            )
        if viz is not None:
            config.save(viz)
        results: list[EpisodeResult] = []
        started = time.perf_counter()
        pool = open_pool(where)
        if pool.kind == "serial":
            adopt(config, policy)  # episodes run in this process, on the policy just built
        parallel = pool.kind != "serial"
        jobs = [
            EpisodeJob(config, s, viz=viz is not None, threads=(threads or 1) if parallel else None)
            for s in seeds
        ]
        try:
            with Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[score]}"),
                console=console,
                transient=as_json,
            ) as bar:
                job = bar.add_task(f"{task} {grounding}+{action}", total=len(seeds), score="")

                def report(_job: EpisodeJob, result: EpisodeResult) -> None:
                    results.append(result)
                    line = f"episode seed {result.seed}: {100 * result.reward:.1f}"
                    if result.errors:
                        line += f"  ({result.errors[0]})"
                    (console if as_json else bar.console).print(line, highlight=False, markup=False)
                    bar.update(job, advance=1, score=f"mean {score(results):.1f}")

                results = play_episodes(jobs, pool, viz, on_result=report)  # in seed order
        finally:
            pool.close()
            release()
        mean = score(results)
        summary: dict[str, Any] = {
            "task": task,
            "grounding": grounding,
            "action": action,
            "episodes": len(results),
            "score": round(mean, 2),
            "parse_failures": sum(r.parse_failures for r in results),
            "checkpoint": None if acting_with is None else str(acting_with),
        }
        summarized = summarize(results)
        summary.update(split=split, seeds=seed_span(seeds), **summarized.as_json(per_episode=True))
        elapsed = time.perf_counter() - started
        if as_json:
            typer.echo(jsonfile.dumps(summary))
        else:
            typer.echo(
                f"{task} [{split}] grounding={grounding} action={action}: score {mean:.1f} over "
                f"{len(results)} episodes ({elapsed / len(results):.2f} s/episode, "
                f"{summary['parse_failures']} parse failures); 95% interval "
                f"{summarized.interval.low:.1f}-{summarized.interval.high:.1f}"
            )
