"""``progport experiment TABLE``: the paper's Tables 1-3 and 6 as one command each, resumable."""

from __future__ import annotations

import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

import typer

from progport.commands import _options as opt
from progport.io import jsonfile


def _names(text: str, flag: str) -> tuple[str, ...]:
    from progport.errors import ConfigError

    names = tuple(part.strip() for part in text.split(",") if part.strip())
    if not names:
        raise ConfigError(f"{flag} is empty")
    return names


def _counts(text: str) -> tuple[int, ...]:
    from progport.errors import ConfigError

    try:
        return tuple(int(part) for part in _names(text, "--demos"))
    except ValueError:
        raise ConfigError(f"--demos {text!r}: give counts separated by commas, e.g. 100,1000") from None


def register(app: typer.Typer) -> None:
    """Add ``progport experiment`` to the app."""

    @app.command("experiment")
    def experiment(
        table: str = typer.Argument(
            ..., help="zero-shot (Table 1), compositional (2), gt-ablation (3) or prepositions (6)."
        ),
        out: Path = typer.Option(
            ..., "--out", help="Experiment folder (demos, models, evaluations, results)."
        ),
        tasks: str | None = typer.Option(
            None, "--tasks", help="Evaluated tasks (default: all of the table's)."
        ),
        methods: str | None = typer.Option(
            None,
            "--methods",
            help="progport and/or cliport (default: those the table compares); with --clip-checkpoint, "
            "cliport gives cliport-minilm and cliport-clip rows.",
        ),
        settings: str = typer.Option("single,multi", "--settings", help="single and/or multi."),
        demos: str = typer.Option("100", "--demos", help="Demonstrations per training task, e.g. 100,1000."),
        grounding: str | None = typer.Option(
            None,
            "--grounding",
            help="progport's grounding(s), comma-separated (default oracle; maskclip with --clip-checkpoint).",
        ),
        profile: str = typer.Option(
            "cpu-small", "--profile", help="Model/training profile: cpu-small or paper."
        ),
        iters: int | None = typer.Option(
            None, "--iters", min=1, help="Training iterations (default: the profile's)."
        ),
        cooldown: int | None = opt.cooldown_option(),
        batch: int | None = typer.Option(None, "--batch", min=1, help="Batch size (default: the profile's)."),
        sampling: str = opt.sampling_option(),
        model: list[str] | None = opt.model_settings_option(),
        episodes: int = typer.Option(100, "--episodes", min=1, help="Evaluation episodes per task and row."),
        split: str = typer.Option(
            "test", "--split", help="Evaluation split: val to select on, test to report (docs/benchmark.md)."
        ),
        eval_seed: int | None = typer.Option(
            None,
            "--eval-seed",
            min=0,
            help="First evaluation episode seed, a seed of --split (default: the split's first); "
            "--seed is the models' training seed.",
        ),
        seed: int = typer.Option(0, "--seed", min=0, help="Training seed of every model."),
        device: str = opt.device_option(),
        threads: int | None = opt.threads_option(),
        workers: int | None = opt.workers_option("demos, trainings and evaluation episodes"),
        executor: str = opt.executor_option(),
        ray_address: str | None = opt.ray_address_option(),
        data: Path | None = typer.Option(
            None, "--data", help="Demonstrations folder (default: DIR/demos); several tables can share one."
        ),
        models: Path | None = typer.Option(
            None,
            "--models",
            help="Trained models folder (default: DIR/models); several tables can share one.",
        ),
        evals: Path | None = typer.Option(
            None,
            "--evals",
            help="Evaluation episode logs (default: DIR/evals); tables sharing one play each episode once.",
        ),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        lexicon: Path | None = opt.lexicon_option(),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON summary line last on stdout."),
    ) -> None:
        """Generate demos, train every configuration, evaluate on the test split and tabulate beside the paper.

        Rerunning the same command reuses every trained model and finished episode; a changed option
        redoes only what it changes (models are keyed by their training configuration). With
        --workers or --executor ray, models train side by side, one per worker (docs/scaling.md).
        """
        from rich.console import Console
        from rich.progress import Progress

        from progport.backends.action.transporter.config import profile as get_profile
        from progport.backends.grounding.maskclip.builtin import BUILTIN
        from progport.backends.grounding.maskclip.config import uses_standin
        from progport.errors import ConfigError
        from progport.pipeline.experiments.config import ExperimentConfig
        from progport.pipeline.experiments.plan import environment_clip
        from progport.pipeline.experiments.runner import check_folder, run_experiment
        from progport.pipeline.experiments.tables import TABLES
        from progport.pipeline.training.run import set_threads
        from progport.runners import open_pool
        from progport.tasks.seeds import episode_seeds

        spec = TABLES.get(table)
        opt.check_output_folder(out, "--out")
        opt.check_output_folder(data, "--data")
        opt.check_output_folder(models, "--models")
        opt.check_output_folder(evals, "--evals")
        opt.check_cache_dir()
        if lexicon is not None:
            opt.check_input_file(lexicon, "--lexicon")
        get_profile(profile)
        chosen = (
            _names(grounding, "--grounding") if grounding else ("maskclip" if clip_checkpoint else "oracle",)
        )
        if grounding_checkpoint is not None and "learned" not in chosen:
            raise ConfigError(
                "--grounding-checkpoint applies to --grounding learned, which this experiment does not use"
            )
        standin = uses_standin(clip_checkpoint, chosen, os.environ)  # named, so its rows say stand-in
        if standin:
            clip_checkpoint = Path(BUILTIN)
        method_names = _names(methods, "--methods") if methods else spec.methods
        if not standin and clip_checkpoint is None and ("maskclip" in chosen or "cliport" in method_names):
            clip_checkpoint = environment_clip(os.environ)  # counts as the flag's weights: keyed, rows filled
        sections = [
            opt.grounding_section(
                name,
                "transporter",
                device,
                clip_checkpoint if name == "maskclip" else None,
                grounding_checkpoint if name == "learned" else None,
                grounding_option,
            )
            for name in chosen
        ]
        opt.check_checkpoint_flags(clip_checkpoint, grounding_checkpoint)  # after "does not apply to"
        config = ExperimentConfig.build(
            table=table,
            out=out,
            tasks=_names(tasks, "--tasks") if tasks else spec.eval_tasks,
            methods=method_names,
            settings=_names(settings, "--settings"),
            demos=_counts(demos),
            groundings=sections,
            gt=opt.grounding_section("gt", "transporter", device, None, None) if spec.ablation else None,
            clip_weights=clip_checkpoint is not None and not standin,
            clip_standin=standin,
            clip_checkpoint=clip_checkpoint,
            parser={"lexicon": lexicon},
            profile=profile,
            iterations=iters,
            cooldown=cooldown,
            batch_size=batch,
            sampling=sampling,
            overrides=opt.model_settings(model),
            episodes=episodes,
            split=split,
            first_seed=eval_seed,
            seed=seed,
            device=device,
            workers=workers or 1,
            data=data,
            models=models,
            evals=evals,
        )
        config.check()
        episode_seeds(split, episodes, eval_seed, flag="--eval-seed")  # refused before any work
        check_folder(config)
        where = opt.executor_config(executor, workers, ray_address)
        set_threads(threads)
        console = Console(stderr=True)
        command = shlex.join(["progport", *sys.argv[1:]]) if sys.argv[1:2] == ["experiment"] else ""
        with open_pool(where) as pool, Progress(console=console, transient=as_json) as progress:

            def bar(label: str, total: int) -> Callable[[], None]:
                job = progress.add_task(label, total=total)
                return lambda: progress.advance(job)

            result = run_experiment(
                config,
                spec,
                lambda line: console.print(line, highlight=False),
                bar,
                command,
                pool=pool,
                threads=threads,
            )
        if as_json:
            typer.echo(jsonfile.dumps(result.summary()))
        else:
            typer.echo((out / "results.md").read_text())
            typer.echo(f"written: {out}/results.md, results.json and results.png")
