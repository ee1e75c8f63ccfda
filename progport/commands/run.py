"""``progport run``: whole episodes through parser, program executor and robot; reports the score."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import typer

from progport.errors import ConfigError


def register(app: typer.Typer) -> None:
    """Add ``progport run`` to the app."""

    @app.command("run")
    def run(
        task: str = typer.Argument(..., help="Task id (see `progport tasks`)."),
        grounding: str = typer.Option(
            "oracle", "--grounding", help="Grounding backend: gt, oracle, maskclip."
        ),
        action: str = typer.Option("heuristic", "--action", help="Action backend: heuristic, transporter."),
        split: str = typer.Option("test", "--split", help="Dataset split whose seeds and vocabulary to use."),
        episodes: int = typer.Option(10, "--episodes", min=1, help="Number of episodes."),
        seed: int | None = typer.Option(
            None, "--seed", help="First episode seed (default: the split's first)."
        ),
        viz: Path | None = typer.Option(
            None, "--viz", help="Write a PNG per step (masks, pick, place) here."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON summary line last on stdout."),
        checkpoint: Path | None = typer.Option(
            None, "--checkpoint", help="Transporter run folder or checkpoint."
        ),
        clip_checkpoint: Path | None = typer.Option(
            None, "--clip-checkpoint", help="CLIP weights for maskclip (or set PROGPORT_CLIP_CHECKPOINT)."
        ),
        device: str = typer.Option("cpu", "--device", help="Torch device for neural backends: cpu, cuda."),
        renderer: str = typer.Option("fast", "--renderer", help="Observation renderer: fast or faithful."),
        lexicon: Path | None = typer.Option(
            None, "--lexicon", help="Lexicon file (default: the shipped one)."
        ),
    ) -> None:
        """Run episodes: each step parses the instruction, executes the program and acts."""
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        from progport.backends.action.base import create_action
        from progport.backends.grounding.base import create_grounding
        from progport.ccg import Parser, load_lexicon
        from progport.dsl.executor import ProgramExecutor
        from progport.rollout.episode import InstructionCache, run_episode
        from progport.tasks.env import TabletopEnv
        from progport.tasks.seeds import split_seed

        options: dict[str, Any] = {"device": device}
        executor = ProgramExecutor(
            create_grounding(grounding, **options, clip_checkpoint=clip_checkpoint),
            create_action(action, **options, checkpoint=checkpoint),
        )
        parses = InstructionCache(Parser(load_lexicon(lexicon)))
        env = TabletopEnv(task, split=split, renderer=renderer)
        seeds = [split_seed(split, i) if seed is None else seed + 2 * i for i in range(episodes)]
        if viz is not None:
            viz.mkdir(parents=True, exist_ok=True)
        results = []
        started = time.perf_counter()
        console_err = _stderr_console()
        try:
            with Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[score]}"),
                console=console_err,
                transient=as_json,
            ) as bar:
                job = bar.add_task(f"{task} {grounding}+{action}", total=len(seeds), score="")
                for s in seeds:
                    result = run_episode(env, parses, executor, s, viz)
                    results.append(result)
                    line = f"episode seed {s}: {100 * result.reward:.1f}"
                    if result.errors:
                        line += f"  ({result.errors[0]})"
                    (console_err if as_json else bar.console).print(line, highlight=False, markup=False)
                    mean = 100 * sum(r.reward for r in results) / len(results)
                    bar.update(job, advance=1, score=f"mean {mean:.1f}")
        finally:
            env.close()
        score = 100 * sum(r.reward for r in results) / len(results)
        summary = {
            "task": task,
            "grounding": grounding,
            "action": action,
            "episodes": len(results),
            "score": round(score, 2),
            "parse_failures": sum(r.parse_failures for r in results),
        }
        elapsed = time.perf_counter() - started
        if as_json:
            typer.echo(json.dumps(summary))
        else:
            typer.echo(
                f"{task} [{split}] grounding={grounding} action={action}: score {score:.1f} over "
                f"{len(results)} episodes ({elapsed / len(results):.2f} s/episode, "
                f"{summary['parse_failures']} parse failures)"
            )
        if not results:
            raise ConfigError("no episode ran")


def _stderr_console() -> Any:
    from rich.console import Console

    return Console(stderr=True)
