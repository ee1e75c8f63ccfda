"""An experiment as trainings and evaluation cells: what to train once, and which rows it fills.

A ``Training`` is named by a readable prefix and a hash of everything that changes the trained model,
so a rerun finds its models again and a changed option (iterations, profile, seed, tasks) gets a new
folder instead of reusing a model that no longer matches. CLIP weights and a learned grounding's
checkpoint count by what the file holds, not by its name (``builtin``: the shipped stand-in's file), so
other weights under the same name train another model (issue 31).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from progport.errors import ConfigError
from progport.io.atomic import sha256_bytes
from progport.pipeline.config import BackendSection
from progport.pipeline.experiments.config import ExperimentConfig
from progport.pipeline.experiments.tables import TableSpec
from progport.pipeline.training.run import TrainRunConfig, fixed_settings

CLIP_VARIANT = "cliport-clip"  # the cliport method's rows with CLIP towers (only with CLIP weights)
# a row's method -> the action backend it trains ("cliport" rows are the MiniLM variant, cliport-minilm)
ACTIONS = {"progport": "transporter", "cliport": "cliport", CLIP_VARIANT: "cliport-clip"}
NO_GROUNDING = "none"  # the grounding column of a method that reads the whole instruction
# how a row on the shipped stand-in CLIP is named in the results (never mistaken for OpenAI's CLIP; issue 31)
STANDIN_METHODS = {"progport": "progport (maskclip, stand-in)", CLIP_VARIANT: "cliport-clip (stand-in)"}
CLIP_GROUNDINGS = ("maskclip",)  # groundings whose options name CLIP weights
CLIP_WEIGHT_OPTIONS = ("checkpoint", "clip_checkpoint", "pretrained")  # MaskCLIPConfig's weights (and alias)


def variants(method: str, config: ExperimentConfig) -> tuple[str, ...]:
    """The row methods of a ``--methods`` entry: cliport is cliport-minilm, plus cliport-clip with CLIP weights
    (real ones or the stand-in)."""
    clip = config.clip_weights or config.clip_standin
    return ("cliport", CLIP_VARIANT) if method == "cliport" and clip else (method,)


def environment_clip(environ: Mapping[str, str]) -> Path | None:
    """The CLIP weights ``$PROGPORT_CLIP_CHECKPOINT`` names (None: unset), checked to exist, so that an
    experiment keys and labels them as it does ``--clip-checkpoint`` (``uses_standin`` takes ``builtin``)."""
    from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV

    value = environ.get(CHECKPOINT_ENV, "").strip()
    if not value:
        return None
    path = Path(value).expanduser()
    if not path.is_file():
        raise ConfigError(f"${CHECKPOINT_ENV} {value}: no such file")
    return path


def paper_method(method: str) -> str:
    """The paper's method a row sits beside (cliport-clip and cliport-minilm both beside CLIPort)."""
    return "cliport" if method == CLIP_VARIANT else method


@dataclass(frozen=True)
class Training:
    """One model to train: a method (with its training grounding), a setting, demos and training tasks."""

    method: str
    grounding: BackendSection | None
    setting: str
    demos: int
    tasks: tuple[str, ...]

    def run_config(self, config: ExperimentConfig, folder: Path, resume: bool = False) -> TrainRunConfig:
        """The ``progport train`` configuration of this model inside the experiment folder."""
        clip = None
        action = ACTIONS[self.method]
        # --model is for progport's models, a baseline keeps its own (looked up only when given: it imports torch)
        fixed = fixed_settings(action) if config.overrides else ()
        if self.method == CLIP_VARIANT:
            clip = {"checkpoint": str(config.clip_checkpoint)} if config.clip_checkpoint else {}
        return TrainRunConfig.build(
            tasks=self.tasks,
            out=folder,
            demos=self.demos,
            data=config.data_dir,
            workers=1,  # where its demos are generated is the experiment's work pool, not the model's
            action=action,
            grounding=self.grounding,
            clip=clip,
            parser=config.parser,
            profile=config.profile,
            iterations=config.iterations,
            cooldown=config.cooldown,
            batch_size=config.batch_size,
            sampling=config.sampling,
            overrides={name: value for name, value in config.overrides.items() if name not in fixed},
            seed=config.seed,
            device=config.device,
            resume=resume,
        )

    def folder(self, config: ExperimentConfig) -> Path:
        """``DIR/models/<method>-<grounding>-<setting>-<demos>d-<hash>`` (or under ``--models``)."""
        run = self.run_config(config, Path("."), False)
        unkeyed = {"out", "data", "workers", "device", "resume", "nproc", "loader_workers", "overrides"}
        identity = files_by_content(run.model_dump(mode="json", exclude=unkeyed))
        # the model it builds (the --model settings over the defaults), not the flags: a folder trained
        # before a default changed is not resumed as the new default, and a restated default is no change;
        # less the fields its backend sets itself (a baseline's place gate), which no default reaches
        fixed = set(fixed_settings(run.action))
        model = run.settings()[1].model_dump(mode="json")
        identity["model"] = {name: value for name, value in model.items() if name not in fixed}
        digest = sha256_bytes(json.dumps(identity, sort_keys=True).encode())[:10]
        grounding = self.grounding.name if self.grounding is not None else NO_GROUNDING
        return config.models_dir / f"{self.method}-{grounding}-{self.setting}-{self.demos}d-{digest}"


def files_by_content(identity: dict[str, Any]) -> dict[str, Any]:
    """A training's identity with the files it reads as what they hold (``portable``): CLIP weights (the
    cliport-clip ``clip`` section's, a maskclip grounding's; ``builtin``: the stand-in's file) and any other
    grounding's existing path options (a learned grounding's checkpoint), so replaced weights under the same
    name are not taken for the old ones. A training without such files keeps its folder; so does a path
    that names nothing (it keeps its text)."""
    from progport.pipeline.evaluation.portable import path_content, path_fields, weights_content

    def clip_weights(options: dict[str, Any]) -> dict[str, Any]:
        return {
            k: weights_content(v) if k in CLIP_WEIGHT_OPTIONS and isinstance(v, str) else v
            for k, v in options.items()
        }

    out = dict(identity)
    if isinstance(out.get("clip"), dict):
        out["clip"] = clip_weights(out["clip"])
    grounding = out.get("grounding")
    if isinstance(grounding, dict):
        name = str(grounding.get("name"))
        options = dict(grounding.get("options") or {})
        if name in CLIP_GROUNDINGS:
            out["grounding"] = {**grounding, "options": clip_weights(options)}
        else:
            files = {
                key: path_content(options[key])
                for key in path_fields("grounding", name)
                if isinstance(options.get(key), str) and Path(options[key]).exists()
            }
            if files:
                out["grounding"] = {**grounding, "options": {**options, **files}}
    return out


@dataclass(frozen=True)
class Cell:
    """One result row: a trained model evaluated on one task with one grounding (None: reads sentences)."""

    training: Training
    grounding: BackendSection | None
    task: str

    @property
    def grounding_name(self) -> str:
        return self.grounding.name if self.grounding is not None else NO_GROUNDING

    @property
    def key(self) -> tuple[str, str, int, str, str]:
        """(method, setting, demos, grounding, task): what identifies a row of the results."""
        t = self.training
        return (t.method, t.setting, t.demos, self.grounding_name, self.task)

    def on_standin(self, config: ExperimentConfig) -> bool:
        """Whether this row's CLIP is the stand-in: a cliport-clip row, or a maskclip-trained or -evaluated one."""
        if not config.clip_standin:
            return False
        if self.training.method == CLIP_VARIANT:
            return True
        return any(s is not None and s.name == "maskclip" for s in (self.training.grounding, self.grounding))

    def method_label(self, config: ExperimentConfig) -> str:
        """The row's method in the results: the training's, or its stand-in name (``STANDIN_METHODS``)."""
        method = self.training.method
        return STANDIN_METHODS.get(method, method) if self.on_standin(config) else method


@dataclass(frozen=True)
class Unavailable:
    """A row the table has but this machine cannot fill, and why (e.g. 'needs CLIP weights')."""

    method: str
    setting: str
    demos: int
    grounding: str
    reason: str


def plan(config: ExperimentConfig, spec: TableSpec) -> list[Cell]:
    """Every evaluation cell of the experiment, in table order (methods, settings, demos, groundings, tasks)."""
    cells: list[Cell] = []
    for method in (variant for listed in config.methods for variant in variants(listed, config)):
        trained_with: tuple[BackendSection | None, ...] = (
            config.groundings if method == "progport" else (None,)
        )
        for setting in config.settings:
            for demos in config.demos:
                for grounding in trained_with:
                    evaluated = (
                        [grounding, config.gt] if spec.ablation and method == "progport" else [grounding]
                    )
                    for with_grounding in evaluated:
                        for task in config.tasks:
                            tasks = spec.training_tasks(setting, task, config.tasks)
                            training = Training(method, grounding, setting, demos, tasks)
                            cells.append(Cell(training, with_grounding, task))
    return cells


def unavailable(config: ExperimentConfig, spec: TableSpec) -> list[Unavailable]:
    """The paper's rows this run cannot produce: MaskCLIP and CLIPort-with-CLIP rows without CLIP weights
    (with them, cliport's CLIP rows are cliport-clip models; progport's need ``--grounding maskclip``).
    Rows on the stand-in do not fill them: they are rows of their own (``STANDIN_METHODS``)."""
    rows: list[Unavailable] = []
    real_maskclip = not config.clip_standin and "maskclip" in {g.name for g in config.groundings}
    for setting in config.settings:
        for demos in config.demos:
            if "progport" in config.methods and not real_maskclip:
                reason = (
                    "needs CLIP weights (--clip-checkpoint)"
                    if not config.clip_weights
                    else "add --grounding maskclip"
                )
                rows.append(Unavailable("progport", setting, demos, "maskclip", reason))
            if "cliport" in config.methods and not config.clip_weights:
                reason = "needs CLIP weights (--clip-checkpoint)"
                rows.append(Unavailable("cliport", setting, demos, "clip", reason))
    return rows
