"""``progport grounding train|eval``: the learned vision-only grounding, trained from simulator masks."""

from __future__ import annotations

from pathlib import Path

import typer

from progport.commands import _options as opt
from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add the ``progport grounding`` command group to the app."""
    grounding_app = typer.Typer(
        help="Train and evaluate the learned grounding backend.", no_args_is_help=True
    )
    app.add_typer(grounding_app, name="grounding")

    @grounding_app.command("train")
    def train(
        tasks: str = typer.Option(
            ..., "--tasks", help="Task id or comma-separated ids (train split); basic: the 10 basic tasks."
        ),
        out: Path = typer.Option(..., "--out", help="Run folder (model.safetensors, loss.png, state)."),
        demos: int = typer.Option(20, "--demos", min=1, help="Train demonstrations per task."),
        iters: int = typer.Option(3000, "--iters", min=1, help="Training iterations."),
        batch: int = typer.Option(8, "--batch", min=1, help="Observations per iteration."),
        seed: int = typer.Option(0, "--seed", min=0, help="Training seed (init, sampling, flips)."),
        device: str = opt.device_option(),
        threads: int | None = opt.threads_option(),
        data: Path | None = typer.Option(None, "--data", help="Demonstrations folder (default: RUN/demos)."),
        workers: int = typer.Option(1, "--workers", min=1, help="Processes for generating missing demos."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out."),
        net: list[str] | None = opt.net_settings_option(),
        training: list[str] | None = typer.Option(
            None,
            "--training",
            help="A training setting FIELD=VALUE (repeatable), e.g. --training negative_temperature=0.1 "
            "--training learning_rate=0.001. docs/learned-grounding.md lists them.",
        ),
        init: Path | None = typer.Option(
            None,
            "--init",
            help="Start from this learned-grounding checkpoint's weights (run folder or file; same --net), "
            "with a fresh optimiser and schedule: fine-tuning.",
        ),
    ) -> None:
        """Learn (RGB-D heightmap, concept word) -> mask from train-split demos; prints one JSON line."""
        from progport.pipeline.learned_grounding.train import (
            GroundingTrainRunConfig,
            check_grounding_run_folder,
        )
        from progport.pipeline.training.run import check_threads, set_threads, split_tasks

        check_threads(threads)
        opt.check_output_folder(out, "--out")
        opt.check_output_folder(data, "--data")
        opt.check_cache_dir()
        config = GroundingTrainRunConfig.build(
            tasks=tuple(split_tasks(tasks)), out=out, demos=demos, data=data, workers=workers,
            iterations=iters, batch_size=batch, seed=seed, device=device, resume=resume,
            net=opt.net_settings(net), training=opt.training_settings(training), init=init,
        )  # fmt: skip
        check_grounding_run_folder(config)
        from progport.backends.device import resolve_device
        from progport.backends.text.minilm import model_folder

        resolve_device(device)
        model_folder()  # the text encoder is installed (one line if not), before any demo is generated
        set_threads(threads)
        from progport.pipeline.learned_grounding.train import grounding_train_run

        summary = grounding_train_run(config, lambda line: typer.echo(line, err=True))
        typer.echo(jsonfile.dumps(summary))

    @grounding_app.command("eval")
    def evaluate(
        run: Path | None = typer.Argument(
            None, help="Run folder or checkpoint (default: the shipped model)."
        ),
        split: str = typer.Option("test", "--split", help="Split to score: train, val, test or heldout."),
        tasks: str | None = typer.Option(
            None, "--tasks", help="Tasks (default: the run's, where they have the split)."
        ),
        episodes: int = typer.Option(5, "--episodes", min=1, help="Demonstrations per task to score."),
        seed: int | None = typer.Option(
            None,
            "--seed",
            min=0,
            help="First episode seed, a seed of --split (episodes are 2 apart, the oracle's, played here); "
            "default: the split's demos folder.",
        ),
        out: Path | None = typer.Option(
            None, "--out", help="Where the mask grid goes (default: RUN/eval-SPLIT)."
        ),
        data: Path | None = typer.Option(None, "--data", help="Demonstrations folder (default: OUT/demos)."),
        device: str = opt.device_option(),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON line (every concept's IoU)."),
    ) -> None:
        """Per-concept IoU, seen vs unseen words, and a PNG grid of predicted masks."""
        from progport.core.vocabulary import SPLITS
        from progport.errors import ConfigError
        from progport.pipeline.training.run import split_tasks

        if split not in SPLITS:
            raise ConfigError(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
        from progport.tasks.seeds import episode_seeds

        episode_seeds(split, episodes, seed)  # another split's seed, or too many episodes: refused now
        if run is not None:
            from progport.backends.grounding.learned.checkpoint import resolve

            resolve(run)
        elif out is None:
            raise ConfigError("give a RUN folder or --out (where the shipped model's evaluation goes)")
        folder = (
            out
            if out is not None
            else (run if run is not None and run.is_dir() else Path(".")) / f"eval-{split}"
        )
        opt.check_output_folder(folder, "--out")
        opt.check_output_folder(data, "--data")
        opt.check_cache_dir()
        chosen = split_tasks(tasks) if tasks is not None else None
        from progport.pipeline.learned_grounding.evaluate import grounding_eval

        result = grounding_eval(
            run, split, chosen, episodes, data if data is not None else folder / "demos", folder, device,
            lambda line: typer.echo(line, err=True), first_seed=seed,
        )  # fmt: skip
        if as_json:
            typer.echo(jsonfile.dumps(result))
            return
        typer.echo(
            f"{result['checkpoint']} on {split}: {result['observations']} observations; "
            "IoU pooled over them, then the mean of per-observation IoUs with its 95% interval"
        )
        for row in result["concepts"]:
            tag = "seen  " if row["seen"] else "UNSEEN"
            extra = (
                f"  nearest {row['nearest_seen']}  grounds as {row['grounded_as']}" if not row["seen"] else ""
            )
            typer.echo(
                f"  {tag} {row['concept']:<24} IoU {row['iou']:.3f}  ({row['observations']} obs)  "
                f"mean {row['iou_mean']:.3f} [{row['iou_ci95'][0]:.3f}, {row['iou_ci95'][1]:.3f}]{extra}"
            )
        typer.echo(
            f"mean IoU: seen {result['seen_miou']}{_bracket(result['seen_miou_ci95'])}, "
            f"unseen {result['unseen_miou']}{_bracket(result['unseen_miou_ci95'])} "
            f"(95% intervals over concepts); masks: {result['picture']}"
        )


def _bracket(interval: list[float] | None) -> str:
    """`` [0.412, 0.587]``, or nothing without an interval."""
    return "" if interval is None else f" [{interval[0]:.3f}, {interval[1]:.3f}]"
