"""``progport clip pretrain`` and ``progport clip eval``: the stand-in CLIP, trained and measured here."""

from __future__ import annotations

from pathlib import Path

import typer

from progport.commands import _options as opt
from progport.io import jsonfile


def parse_size(text: str) -> tuple[int, int]:
    """'ROWSxCOLS' -> (rows, cols); anything else is a ConfigError naming the option."""
    from progport.errors import ConfigError

    rows, sep, cols = text.lower().partition("x")
    if not sep or not rows.isdigit() or not cols.isdigit() or int(rows) <= 0 or int(cols) <= 0:
        raise ConfigError(f"--image-size must be ROWSxCOLS of positive integers (e.g. 160x320), got {text!r}")
    return int(rows), int(cols)


def add_pretrain_commands(clip_app: typer.Typer) -> None:
    """Add ``pretrain`` and ``eval`` to the ``progport clip`` group."""

    @clip_app.command("pretrain")
    def pretrain(
        corpus: Path = typer.Option(..., "--corpus", help="Corpus folder (progport clip corpus)."),
        out: Path = typer.Option(..., "--out", help="Run folder (model.safetensors, loss.png, state)."),
        model: str = typer.Option("vit-t8", "--model", help="Architecture preset: vit-t8 (CPU), vit-s8, vit-tiny."),
        iters: int = typer.Option(3000, "--iters", min=1, help="Training iterations."),
        batch: int = typer.Option(48, "--batch", min=2, help="Images per iteration."),
        lr: float = typer.Option(1e-3, "--lr", help="Peak learning rate (warm-up, then cosine)."),
        region_weight: float = typer.Option(
            0.0, "--region-weight", help="Weight of the pooled region-caption term beside CLIP's contrast."
        ),
        patch_weight: float = typer.Option(
            1.0, "--patch-weight", help="Weight of the per-cell term (each grid cell against the captions)."
        ),
        seed: int = typer.Option(0, "--seed", min=0, help="Training seed (init, batches, augmentation)."),
        holdout: int = typer.Option(1, "--holdout", min=1, help="Last corpus shards kept out for clip eval."),
        half: bool = typer.Option(False, "--half", help="Export model.safetensors in float16 (half the size)."),
        device: str = opt.device_option(),
        threads: int | None = opt.threads_option(),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out."),
    ) -> None:
        """Pretrain a small open_clip CLIP on the corpus (contrast + region captions); prints one JSON line."""
        from progport.pipeline.clip.pretrain import ClipPretrainRunConfig, pretrain_run
        from progport.pipeline.training.run import check_threads, set_threads

        check_threads(threads)
        opt.check_output_folder(out, "--out")
        settings = {"preset": model, "iterations": iters, "batch_size": batch, "learning_rate": lr,
                    "region_weight": region_weight, "patch_weight": patch_weight, "seed": seed}  # fmt: skip
        config = ClipPretrainRunConfig(
            corpus=corpus, out=out, settings=settings, holdout=holdout, device=device, resume=resume, half=half
        )
        set_threads(threads)
        result = pretrain_run(config, lambda line: typer.echo(line, err=True))
        typer.echo(jsonfile.dumps(result))

    @clip_app.command("eval")
    def evaluate(
        checkpoint: Path = typer.Argument(
            ..., help="A CLIP file (any weights --clip-checkpoint reads), or a clip pretrain run folder."
        ),
        corpus: Path | None = typer.Option(None, "--corpus", help="Score pointing/classification on its held-out shards."),
        holdout: int = typer.Option(1, "--holdout", min=1, help="Held-out shards of --corpus (as in pretrain)."),
        split: str | None = typer.Option(None, "--split", help="Also score MaskCLIP IoU on benchmark scenes of this split."),
        tasks: str = typer.Option("packing-shapes", "--tasks", help="Tasks for the scene scores (comma-separated)."),
        episodes: int = typer.Option(5, "--episodes", min=1, help="Oracle episodes per task for the scene scores."),
        seed: int | None = typer.Option(None, "--seed", min=0, help="First episode seed (a seed of --split)."),
        image_size: str = typer.Option("160x320", "--image-size", help="What MaskCLIP sees of a heightmap, ROWSxCOLS."),
        out: Path = typer.Option(Path("clip-eval"), "--out", help="Where the mask picture goes."),
        device: str = opt.device_option(),
        threads: int | None = opt.threads_option(),
    ) -> None:
        """Held-out corpus pointing and classification, and benchmark IoU of MaskCLIP; prints one JSON line."""
        from progport.core.vocabulary import SPLITS
        from progport.errors import ConfigError
        from progport.pipeline.clip.evaluate import corpus_eval, scene_eval
        from progport.pipeline.training.run import check_threads, set_threads, split_tasks
        from progport.tasks.seeds import episode_seeds

        check_threads(threads)
        if corpus is None and split is None:
            raise ConfigError("give --corpus (held-out corpus images) and/or --split (benchmark scenes)")
        if split is not None and split not in SPLITS:
            raise ConfigError(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
        size = parse_size(image_size)
        file = checkpoint / "model.safetensors" if checkpoint.is_dir() else checkpoint
        chosen = split_tasks(tasks) if split is not None else []
        seeds = episode_seeds(split, episodes, seed) if split is not None else []
        opt.check_output_folder(out, "--out")
        set_threads(threads)
        result: dict[str, object] = {"checkpoint": str(file)}
        if corpus is not None:
            result["corpus"] = corpus_eval(file, corpus, holdout, device)
        if split is not None:
            result["scenes"] = scene_eval(file, split, chosen, seeds, out, lambda s: typer.echo(s, err=True),
                                          device, size)  # fmt: skip
        typer.echo(jsonfile.dumps(result))
