"""``progport eval``: evaluate a trained run on test episodes and write the paper-style results table."""

from __future__ import annotations

from pathlib import Path

import typer

from progport.commands import _options as opt
from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add ``progport eval`` to the app."""

    @app.command("eval")
    def evaluate(
        run: Path = typer.Argument(..., help="Training run folder (or a checkpoint file)."),
        tasks: str | None = typer.Option(None, "--tasks", help="Tasks (default: the run's training tasks)."),
        split: str = typer.Option("test", "--split", help="Split to evaluate on."),
        episodes: int = typer.Option(100, "--episodes", min=1, help="Episodes per task."),
        seed: int | None = typer.Option(
            None,
            "--seed",
            min=0,
            help="First episode seed, a seed of --split (default: the split's first); episodes are 2 apart.",
        ),
        grounding: str | None = opt.grounding_option("gt"),
        device: str = opt.device_option(),
        threads: int | None = opt.threads_option(),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        out: Path | None = typer.Option(None, "--out", help="Where the tables go (default: RUN/eval)."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON summary line last on stdout."),
        lexicon: Path | None = opt.lexicon_option(),
        workers: int | None = opt.workers_option("episodes"),
        executor: str = opt.executor_option(),
        ray_address: str | None = opt.ray_address_option(),
    ) -> None:
        """Run the trained action modules inside the program executor and tabulate the scores.

        Each finished episode is recorded in OUT/episodes-<grounding>-<split>.jsonl; a rerun of the
        same evaluation (same checkpoint weights and settings; re-stamped provenance does not count)
        continues from there.
        """
        from rich.console import Console
        from rich.progress import Progress

        from progport.backends.action.base import create_action
        from progport.backends.action.transporter.backend import checkpoint_action
        from progport.backends.action.transporter.model_io import resolve_checkpoint
        from progport.errors import ConfigError
        from progport.pipeline.evaluation.episode_log import EpisodeLog, fingerprints, log_name
        from progport.pipeline.evaluation.evaluate import evaluate_episodes
        from progport.pipeline.evaluation.stats import summarize
        from progport.pipeline.evaluation.table import ResultRow, load_rows, markdown, record
        from progport.pipeline.rollout.build import build_policy
        from progport.pipeline.rollout.episode import EpisodeResult, score
        from progport.pipeline.training.run import set_threads, split_tasks
        from progport.runners import open_pool
        from progport.tasks.seeds import episode_seeds, seed_span

        folder = out if out is not None else (run if run.is_dir() else run.parent) / "eval"
        opt.check_output_folder(folder, "--out")
        load_rows(folder)  # a damaged results.json: refused before any episode, not after them all
        opt.check_cache_dir()
        if not run.exists():
            raise ConfigError(f"run {run}: no such run folder or checkpoint")
        requested = split_tasks(tasks) if tasks else None
        seeds = episode_seeds(split, episodes, seed)  # a seed of another split is refused up front
        where = opt.executor_config(executor, workers, ray_address)
        set_threads(threads)
        action_name = checkpoint_action(run)
        grounding = opt.chosen_grounding(grounding, action_name, "gt")
        config = opt.run_config(
            grounding=grounding,
            action=action_name,
            device=device,
            checkpoint=run,
            clip_checkpoint=clip_checkpoint,
            grounding_checkpoint=grounding_checkpoint,
            grounding_options=grounding_option,
            lexicon=lexicon,
            episodes={"count": episodes},
        )
        action = create_action(config.action.name, config.action.options)
        trained = [str(t) for t in getattr(action, "metadata", {}).get("tasks", [])]
        task_list = requested or trained
        if not task_list:
            raise ConfigError(f"{run} records no training tasks: pass --tasks")
        policy = build_policy(config, action)
        folder.mkdir(parents=True, exist_ok=True)
        column = grounding or "none"  # the results key of a run that reads the instruction itself
        log = EpisodeLog(folder / log_name(column, split), *fingerprints(config, resolve_checkpoint(run), split))
        console = Console(stderr=True)
        with open_pool(where) as pool, Progress(console=console, transient=as_json) as bar:
            jobs = {task: bar.add_task(task, total=episodes) for task in task_list}

            def advance(task: str, _result: EpisodeResult) -> None:
                bar.advance(jobs[task])

            played = evaluate_episodes(
                policy,
                config,
                task_list,
                split,
                episodes,
                advance,
                pool=pool,
                log=log,
                threads=threads,
                first_seed=seed,
            )
            scores = {task: round(score(results), 2) for task, results in played.items()}
            summaries = {task: summarize(results) for task, results in played.items()}
            for task, value in scores.items():
                console.print(f"{task}: {value:.1f} ({summaries[task].interval.text()})", highlight=False)
        intervals = {task: summary.as_json() for task, summary in summaries.items()}
        mode = "multi" if len(trained) > 1 else "single"
        row = ResultRow(
            method=f"{action.label} ({mode})",
            grounding=column,
            split=split,
            demos=int(getattr(action, "metadata", {}).get("demos", 0)),
            episodes=episodes,
            scores=scores,
            intervals=intervals,
            seeds=seed_span(seeds),
        )
        rows = record(folder, row)
        config.save(folder, f"run-config-{column}-{split}.json")
        if as_json:
            typer.echo(
                jsonfile.dumps(
                    {
                        "run": str(run),
                        "grounding": column,
                        "split": split,
                        "episodes": episodes,
                        "scores": scores,
                        "seeds": seed_span(seeds),
                        "intervals": intervals,
                    }
                )
            )
        else:
            typer.echo(markdown(rows))
            typer.echo(f"written: {folder}/results.md and results.json")
