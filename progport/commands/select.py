"""``progport select``: score candidate checkpoints or grounding options on val and write the choice."""

from __future__ import annotations

import itertools
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import typer

from progport.commands import _options as opt
from progport.io import jsonfile

GROUNDING_FILE = "grounding.safetensors"  # where --stamp writes the chosen learned grounding
STAMPED = ("stamped", "stamped_grounding")  # the --json keys of the files --stamp wrote


def _option_sets(values: list[str] | None) -> list[list[str]]:
    """``--grounding-options "a=1;b=2"`` (repeated): one FIELD=VALUE list per candidate ("" = defaults)."""
    if not values:
        return [[]]
    return [[part.strip() for part in value.split(";") if part.strip()] for value in values]


def register(app: typer.Typer) -> None:
    """Add ``progport select`` to the app."""

    @app.command("select")
    def select_command(
        tasks: str = typer.Option(..., "--tasks", help="Tasks to score every candidate on, comma-separated."),
        out: Path = typer.Option(..., "--out", help="Where selection.json and selection.md go."),
        checkpoint: list[Path] | None = typer.Option(
            None,
            "--checkpoint",
            help="A candidate action checkpoint (repeat for more; default: the shipped one).",
        ),
        grounding_checkpoint: list[Path] | None = typer.Option(
            None,
            "--grounding-checkpoint",
            help="A candidate learned-grounding checkpoint (repeat for more).",
        ),
        clip_checkpoint: list[Path] | None = typer.Option(
            None,
            "--clip-checkpoint",
            help="Candidate CLIP weights for maskclip or cliport-clip ('builtin' = the shipped stand-in, a "
            "clip pretrain run's model.safetensors, or a user's CLIP file; repeat for more).",
        ),
        grounding_options: list[str] | None = typer.Option(
            None,
            "--grounding-options",
            help='A candidate set of grounding options, "FIELD=VALUE;FIELD=VALUE" ("" = the defaults; repeat).',
        ),
        action_options: list[str] | None = typer.Option(
            None,
            "--action-options",
            help='A candidate set of action options, "FIELD=VALUE;FIELD=VALUE" (e.g. fit_slack=0.5; repeat).',
        ),
        grounding: str | None = opt.grounding_option("gt"),
        action: str = opt.action_option("transporter"),
        split: str = typer.Option("val", "--split", help="Split to select on: val only (test is refused)."),
        episodes: int = typer.Option(20, "--episodes", min=1, help="Episodes per task and candidate."),
        seed: int | None = typer.Option(
            None, "--seed", min=0, help="First episode seed, a val seed (default: 1); episodes are 2 apart."
        ),
        stamp: bool = typer.Option(
            False,
            "--stamp",
            help="Also write OUT/model.safetensors (the chosen --checkpoint) and/or OUT/grounding.safetensors "
            "(the chosen --grounding-checkpoint), each with what selected it.",
        ),
        device: str = opt.device_option(),
        lexicon: Path | None = opt.lexicon_option(),
        threads: int | None = opt.threads_option(),
        workers: int | None = opt.workers_option("episodes"),
        executor: str = opt.executor_option(),
        ray_address: str | None = opt.ray_address_option(),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON summary line last on stdout."),
    ) -> None:
        """Play every candidate (each --checkpoint x --grounding-checkpoint x --clip-checkpoint x
        --grounding-options x --action-options) on the same val episodes and keep the one with the best
        mean score over the tasks.

        Selection never reads test seeds (docs/benchmark.md); the choice and every candidate's scores
        with their 95% intervals are written to OUT, and --stamp records the choice in a checkpoint.
        Each candidate's finished episodes are recorded in OUT/candidates/NN/, so a rerun of the same
        selection continues where it stopped.
        """
        from rich.console import Console
        from rich.progress import Progress

        from progport.errors import ConfigError
        from progport.io.lock import folder_lock
        from progport.pipeline.config import RunConfig
        from progport.pipeline.evaluation.select import (
            Candidate,
            candidate_log,
            check_selection_split,
            select,
            selected_by,
            write_selection,
        )
        from progport.pipeline.training.run import set_threads, split_tasks
        from progport.runners import open_pool
        from progport.tasks.seeds import episode_seeds

        check_selection_split(split)  # before anything else: one line, no work
        opt.check_output_folder(out, "--out")
        opt.check_cache_dir()
        task_list = split_tasks(tasks)
        episode_seeds(split, episodes, seed)
        where = opt.executor_config(executor, workers, ray_address)
        set_threads(threads)
        grounding = opt.chosen_grounding(grounding, action, "gt")
        checkpoints: list[Path | None] = list(checkpoint) if checkpoint else [None]
        groundings: list[Path | None] = list(grounding_checkpoint) if grounding_checkpoint else [None]
        clips: list[Path | None] = list(clip_checkpoint) if clip_checkpoint else [None]
        for ckpt in checkpoint or []:  # every candidate's files, before any candidate plays
            opt.check_model_path(ckpt, "--checkpoint")
        for clip in clips:
            opt.check_checkpoint_flags(clip, None)
        for gckpt in grounding_checkpoint or []:
            opt.check_model_path(gckpt, "--grounding-checkpoint")
        candidates = []
        own = ("checkpoint", "device", "clip_checkpoint")  # options with flags of their own
        fields = [f for f in opt.option_fields("action", action) if f not in own]
        acting = [
            opt.field_settings(
                pairs, "--action-options", f"{action} action", fields, f"{(fields or ['x'])[-1]}=..."
            )
            for pairs in _option_sets(action_options)
        ]
        for ckpt, gckpt, clip, settings, action_settings in itertools.product(
            checkpoints, groundings, clips, _option_sets(grounding_options), acting
        ):
            describes: dict[str, Any] = {}
            if ckpt is not None:
                describes["checkpoint"] = str(ckpt)
            if gckpt is not None:
                describes["grounding_checkpoint"] = str(gckpt)
            if clip is not None:
                describes["clip_checkpoint"] = str(clip)
            if grounding_options:
                describes["grounding_options"] = settings
            if action_options:
                describes["action_options"] = [f"{k}={json.dumps(v)}" for k, v in action_settings.items()]
            config = opt.run_config(
                grounding=grounding,
                action=action,
                device=device,
                checkpoint=ckpt,
                clip_checkpoint=clip,
                grounding_checkpoint=gckpt,
                grounding_options=settings or None,
                lexicon=lexicon,
                episodes={"count": episodes, "first_seed": seed},
            )
            if action_settings:  # checked by the action backend's Options, as any option
                data = config.model_dump(mode="json")
                data["action"]["options"].update(action_settings)
                config = RunConfig.build(**data)
                config.validate_names()
            label = "; ".join(
                f"{k}={','.join(v) if isinstance(v, list) else v}" for k, v in describes.items() if v
            )
            candidates.append(Candidate(label or "default", config, describes))
        if stamp and checkpoints == [None] and groundings == [None]:
            raise ConfigError(
                "--stamp needs the candidates' --checkpoint or --grounding-checkpoint (the shipped models "
                "are not rewritten)"
            )
        console = Console(stderr=True)
        with folder_lock(out, "select"):  # one selection at a time per --out
            with open_pool(where) as pool, Progress(console=console, transient=as_json) as bar:
                bars = [bar.add_task(c.label, total=episodes * len(task_list)) for c in candidates]
                best, scored = select(
                    candidates,
                    task_list,
                    split,
                    episodes,
                    seed,
                    on_score=lambda s: console.print(
                        f"{s.candidate.label}: mean {s.mean:.1f} {s.scores}", highlight=False
                    ),
                    pool=pool,
                    logs=lambda i, c, ckpt: candidate_log(out, i, c, split, ckpt),
                    on_episode=lambda i, _task: bar.advance(bars[i]),
                    threads=threads,
                )
            command = shlex.join(["progport", *sys.argv[1:]]) if sys.argv[1:2] == ["select"] else ""
            payload = write_selection(out, best, scored, task_list, split, episodes, seed, command)
            if stamp:
                record = selected_by(best, scored, task_list, episode_seeds(split, episodes, seed))
                chosen = best.candidate.describes
                if "checkpoint" in chosen:
                    from progport.backends.action.transporter.model_io import load_model, save_model

                    model, metadata = load_model(chosen["checkpoint"])
                    save_model(out / "model.safetensors", model, {**metadata, "selected_by": record})
                    payload["stamped"] = str(out / "model.safetensors")
                if "grounding_checkpoint" in chosen:
                    from progport.backends.grounding.learned import checkpoint as learned

                    loaded = learned.load(chosen["grounding_checkpoint"])
                    learned.save(out / GROUNDING_FILE, loaded.net, loaded.embeddings,
                                 {**loaded.metadata, "selected_by": record})  # fmt: skip
                    payload["stamped_grounding"] = str(out / GROUNDING_FILE)
        if as_json:
            typer.echo(
                jsonfile.dumps(
                    {
                        k: payload[k]
                        for k in ("split", "seeds", "tasks", "chosen", "score", *STAMPED)
                        if k in payload
                    }
                )
            )
        else:
            typer.echo((out / "selection.md").read_text())
            typer.echo(f"written: {out}/selection.md and selection.json")
