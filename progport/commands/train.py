"""``progport train``: imitation training of the Transporter action modules on grounded demonstrations."""

from __future__ import annotations

from pathlib import Path

import typer

from progport.commands import _options as opt
from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add ``progport train`` to the app."""

    @app.command("train")
    def train(
        tasks: str = typer.Option(
            ..., "--tasks", help="Task id or comma-separated ids (multi-task); basic: the 10 basic tasks."
        ),
        out: Path = typer.Option(..., "--out", help="Run folder (checkpoints, metrics.csv, loss curve)."),
        demos: int = typer.Option(100, "--demos", min=1, help="Train demonstrations per task."),
        grounding: str | None = opt.grounding_option("gt"),
        action: str = typer.Option(
            "transporter",
            "--action",
            help="What to train: transporter (progport's action modules), cliport (the monolithic baseline) "
            "or cliport-clip (the baseline with CLIP towers; needs --clip-checkpoint).",
        ),
        iters: int | None = typer.Option(None, "--iters", min=1, help="Iterations (default: the profile's)."),
        cooldown: int | None = opt.cooldown_option(),
        batch: int | None = typer.Option(None, "--batch", min=1, help="Batch size (default: the profile's)."),
        profile: str = typer.Option(
            "cpu-small", "--profile", help="Model/training profile: cpu-small or paper."
        ),
        rotations: int | None = typer.Option(
            None, "--rotations", min=1, help="Place rotation bins over 360 degrees (default: the profile's)."
        ),
        device: str = opt.device_option(),
        threads: int | None = opt.threads_option(),
        data: Path | None = typer.Option(None, "--data", help="Demonstrations folder (default: RUN/demos)."),
        workers: int = typer.Option(1, "--workers", min=1, help="Processes for generating missing demos."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out."),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        seed: int = typer.Option(
            0, "--seed", min=0, help="Training seed (model init, sampling, augmentation)."
        ),
        lexicon: Path | None = opt.lexicon_option(),
        nproc: int = typer.Option(
            1,
            "--nproc",
            min=1,
            help="Training processes on this machine (DDP: gloo on CPU, nccl on CUDA with one GPU each); "
            "--batch stays the global batch. Under torchrun leave it out.",
        ),
        precision: str = typer.Option(
            "auto", "--precision", help="auto (bf16 on CUDA where supported, else fp32), fp32 or bf16."
        ),
        loader_workers: int | None = typer.Option(
            None,
            "--loader-workers",
            min=0,
            help="DataLoader workers gathering batches (default: 2 on CUDA, 0 on CPU).",
        ),
        executor: str = opt.executor_option(),
        ray_address: str | None = opt.ray_address_option(),
        sampling: str = opt.sampling_option(),
        model: list[str] | None = opt.model_settings_option(),
    ) -> None:
        """Train Q_pick/Q_place with the cross-entropy of Eq. 5 on grounded demonstrations.

        With --action cliport, train the monolithic baseline instead: the same networks conditioned on
        the whole instruction's sentence embedding, from the same demonstrations, without grounding;
        --action cliport-clip embeds it with CLIP's text tower and adds CLIP relevance maps.
        """
        from progport.pipeline.training.launch import train
        from progport.pipeline.training.run import TrainRunConfig, check_threads, split_tasks

        check_threads(threads)
        opt.check_output_folder(out, "--out")
        opt.check_output_folder(data, "--data")
        opt.check_cache_dir()
        if lexicon is not None:
            opt.check_input_file(lexicon, "--lexicon")
        where = opt.executor_config(executor, workers, ray_address)
        towers = opt.action_takes_clip(action)  # cliport-clip: --clip-checkpoint is its CLIP towers
        config = TrainRunConfig.build(
            tasks=tuple(split_tasks(tasks)),
            out=out,
            demos=demos,
            data=data,
            workers=workers,
            action=action,
            grounding=opt.grounding_section(
                opt.chosen_grounding(grounding, action, "gt"),
                action,
                device,
                None if towers else clip_checkpoint,
                grounding_checkpoint,
                grounding_option,
            ),
            clip=({"checkpoint": str(clip_checkpoint)} if clip_checkpoint else {}) if towers else None,
            parser={"lexicon": lexicon},
            profile=profile,
            rotations=rotations,
            iterations=iters,
            cooldown=cooldown,
            batch_size=batch,
            seed=seed,
            device=device,
            resume=resume,
            nproc=nproc,
            precision=precision,
            loader_workers=loader_workers,
            sampling=sampling,
            overrides=opt.model_settings(model),
        )
        opt.check_checkpoint_flags(clip_checkpoint, grounding_checkpoint)  # after "does not apply to"
        summary = train(config, lambda line: typer.echo(line, err=True), where, threads)
        if summary is not None:  # None: a torchrun rank other than 0
            typer.echo(jsonfile.dumps(summary))
