"""``progport eval``: evaluate a trained run on test episodes and write the paper-style results table."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add ``progport eval`` to the app."""

    @app.command("eval")
    def evaluate(
        run: Path = typer.Argument(..., help="Training run folder (or a checkpoint file)."),
        tasks: str | None = typer.Option(None, "--tasks", help="Tasks (default: the run's training tasks)."),
        split: str = typer.Option("test", "--split", help="Split to evaluate on."),
        episodes: int = typer.Option(100, "--episodes", min=1, help="Episodes per task."),
        grounding: str = typer.Option(
            "gt", "--grounding", help="Grounding at evaluation time: gt, oracle, maskclip."
        ),
        device: str = typer.Option("cpu", "--device", help="Torch device: cpu or cuda."),
        threads: int | None = typer.Option(
            None, "--threads", min=1, help="CPU threads for torch (1 is fastest on a busy machine)."
        ),
        clip_checkpoint: Path | None = typer.Option(
            None, "--clip-checkpoint", help="CLIP weights for maskclip."
        ),
        out: Path | None = typer.Option(None, "--out", help="Where the tables go (default: RUN/eval)."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON summary line last on stdout."),
        lexicon: Path | None = typer.Option(
            None, "--lexicon", help="Lexicon file (default: the shipped one)."
        ),
    ) -> None:
        """Run the trained action modules inside the program executor and tabulate the scores."""
        from rich.console import Console
        from rich.progress import Progress

        from progport.backends.action.transporter.backend import TransporterAction
        from progport.backends.grounding.base import create_grounding
        from progport.ccg import Parser, load_lexicon
        from progport.commands.train import set_threads, split_tasks
        from progport.dsl.executor import ProgramExecutor
        from progport.evaluation.table import ResultRow, markdown, record
        from progport.rollout.episode import InstructionCache, run_episode
        from progport.tasks.env import TabletopEnv
        from progport.tasks.seeds import split_seed

        set_threads(threads)
        action = TransporterAction(checkpoint=run, device=device)
        trained = [str(t) for t in action.metadata.get("tasks", [])]
        task_list = split_tasks(tasks) if tasks else trained
        if not task_list:
            from progport.errors import ConfigError

            raise ConfigError(f"{run} records no training tasks: pass --tasks")
        executor = ProgramExecutor(
            create_grounding(grounding, device=device, clip_checkpoint=clip_checkpoint), action
        )
        parses = InstructionCache(Parser(load_lexicon(lexicon)))
        scores: dict[str, float] = {}
        console = Console(stderr=True)
        with Progress(console=console, transient=as_json) as bar:
            for task in task_list:
                env = TabletopEnv(task, split=split)
                job = bar.add_task(task, total=episodes)
                total = 0.0
                try:
                    for i in range(episodes):
                        total += run_episode(env, parses, executor, split_seed(split, i)).reward
                        bar.advance(job)
                finally:
                    env.close()
                scores[task] = round(100 * total / episodes, 2)
                console.print(f"{task}: {scores[task]:.1f}", highlight=False)
        mode = "multi" if len(trained) > 1 else "single"
        row = ResultRow(
            method=f"progport transporter ({mode})",
            grounding=grounding,
            split=split,
            demos=int(action.metadata.get("demos", 0)),
            episodes=episodes,
            scores=scores,
        )
        folder = out if out is not None else (run if run.is_dir() else run.parent) / "eval"
        rows = record(folder, row)
        if as_json:
            typer.echo(
                json.dumps(
                    {
                        "run": str(run),
                        "grounding": grounding,
                        "split": split,
                        "episodes": episodes,
                        "scores": scores,
                    }
                )
            )
        else:
            typer.echo(markdown(rows))
            typer.echo(f"written: {folder}/results.md and results.json")
