"""``progport train``: imitation training of the Transporter action modules on grounded demonstrations."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from progport.errors import ConfigError


def split_tasks(text: str) -> list[str]:
    """``"a,b"`` -> ``["a", "b"]``, validated against the task registry."""
    from progport.tasks.registry import get_task

    tasks = [t.strip() for t in text.split(",") if t.strip()]
    if not tasks:
        raise ConfigError("--tasks is empty: give one or more task ids separated by commas")
    for task in tasks:
        get_task(task)
    return tasks


def register(app: typer.Typer) -> None:
    """Add ``progport train`` to the app."""

    @app.command("train")
    def train(
        tasks: str = typer.Option(..., "--tasks", help="Task id or comma-separated ids (multi-task)."),
        out: Path = typer.Option(..., "--out", help="Run folder (checkpoints, metrics.csv, loss curve)."),
        demos: int = typer.Option(100, "--demos", min=1, help="Train demonstrations per task."),
        grounding: str = typer.Option(
            "gt", "--grounding", help="Grounding of the training maps: gt, oracle, maskclip."
        ),
        iters: int | None = typer.Option(None, "--iters", min=1, help="Iterations (default: the profile's)."),
        batch: int | None = typer.Option(None, "--batch", min=1, help="Batch size (default: the profile's)."),
        profile: str = typer.Option(
            "cpu-small", "--profile", help="Model/training profile: cpu-small or paper."
        ),
        device: str = typer.Option("cpu", "--device", help="Torch device: cpu or cuda."),
        threads: int | None = typer.Option(
            None, "--threads", min=1, help="CPU threads for torch (1 is fastest on a busy machine)."
        ),
        data: Path | None = typer.Option(None, "--data", help="Demonstrations folder (default: RUN/demos)."),
        workers: int = typer.Option(1, "--workers", min=1, help="Processes for generating missing demos."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out."),
        clip_checkpoint: Path | None = typer.Option(
            None, "--clip-checkpoint", help="CLIP weights for maskclip."
        ),
        seed: int = typer.Option(0, "--seed", help="Training seed (model init, sampling, augmentation)."),
        lexicon: Path | None = typer.Option(
            None, "--lexicon", help="Lexicon file (default: the shipped one)."
        ),
    ) -> None:
        """Train Q_pick/Q_place with the cross-entropy of Eq. 5 on grounded demonstrations."""
        from progport.backends.action.heuristic import HeuristicAction
        from progport.backends.action.transporter.config import profile as get_profile
        from progport.backends.action.transporter.trainer import train as run_training
        from progport.backends.grounding.base import create_grounding
        from progport.ccg import Parser, load_lexicon
        from progport.dsl.executor import ProgramExecutor
        from progport.rollout.episode import InstructionCache
        from progport.training.demos_source import demo_steps, ensure_demos
        from progport.training.samples import build_bank

        set_threads(threads)
        task_list = split_tasks(tasks)
        chosen = get_profile(profile)
        changes: dict[str, int] = {"seed": seed}
        if iters is not None:
            changes["iterations"] = iters
        if batch is not None:
            changes["batch_size"] = batch
        train_config = chosen.train.replace(**changes)
        data_dir = data if data is not None else out / "demos"
        started = time.perf_counter()
        executor = ProgramExecutor(
            create_grounding(grounding, device=device, clip_checkpoint=clip_checkpoint), HeuristicAction()
        )
        parses = InstructionCache(Parser(load_lexicon(lexicon)))
        folders = []
        for task in task_list:
            typer.echo(f"demos: {task} x{demos} in {data_dir}", err=True)
            folder, _ = ensure_demos(task, demos, data_dir, workers)
            folders.append(folder)
        steps = (step for folder in folders for step in demo_steps(folder, demos))
        bank, skipped = build_bank(steps, chosen.model, executor, parses)
        typer.echo(
            f"samples: {bank.size} grounded steps from {len(task_list)} task(s) ({skipped} skipped: "
            f"instruction not parsed or not grounded) in {time.perf_counter() - started:.0f} s",
            err=True,
        )
        metadata = {
            "tasks": task_list,
            "demos": demos,
            "grounding": grounding,
            "profile": profile,
            "samples": bank.size,
            "skipped_steps": skipped,
        }
        result = run_training(
            chosen.model, train_config, bank, out, device=device, resume=resume, metadata=metadata
        )
        typer.echo(json.dumps({"run": str(out), **metadata, **_result_json(result)}))


def _result_json(result: object) -> dict[str, object]:
    from dataclasses import asdict, is_dataclass

    if is_dataclass(result) and not isinstance(result, type):
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(result).items()}
    return {}


def set_threads(threads: int | None) -> None:
    """Limit torch's CPU threads (oversubscribed threads are many times slower on a shared machine)."""
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
