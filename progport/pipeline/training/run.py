"""Imitation training of the action modules from nothing: the run's configuration and what one worker does.

``TrainRunConfig`` is the whole configuration of ``progport train``, checked where it is built (its
validators) and, for what needs the backends' registries or the disk, by ``check_train_config`` and
``check_run_folder`` before any work. ``train_run`` is what one worker does with a checked config:
generate missing demonstrations, build the samples (``samples.py``), train Q_pick/Q_place and
record the configuration next to its checkpoints. ``launch.train`` checks, locks the run folder and
starts the processes: one, ``nproc`` DDP ranks, or this process as one rank of a ``torchrun`` launch
(``ddp.py``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, is_dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import Field, ValidationError, field_validator, model_validator
from typing_extensions import Self

from progport.backends.options import validation_message
from progport.core.limits import (
    GIB,
    MACHINE,
    MAX_BATCH,
    MAX_DEMOS,
    MAX_ITERATIONS,
    MAX_SEED,
    MAX_THREADS,
    MAX_WORKERS,
    MEMORY_BUDGET,
    memory_problem,
)
from progport.errors import ConfigError, DataError, ProgportError
from progport.pipeline.config import (
    BackendSection,
    ParserSection,
    Sampling,
    Section,
    check_grounding_section,
    check_options,
)

if TYPE_CHECKING:
    from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
    from progport.backends.grounding.maskclip.config import MaskCLIPConfig
    from progport.runners import WorkPool

Log = Callable[[str], None]


class DemoRunConfig(Section):
    """What every run trained from demonstrations has: tasks, output folder, demos per task and where."""

    tasks: tuple[str, ...]
    out: Path
    demos: int = Field(default=100, ge=1, le=MAX_DEMOS)
    data: Path | None = None
    workers: int = Field(default=1, ge=1, le=MAX_WORKERS)  # processes generating missing demonstrations

    @property
    def data_dir(self) -> Path:
        return self.data if self.data is not None else self.out / "demos"


class TrainRunConfig(DemoRunConfig):
    """The whole configuration of one training run (saved as ``RUN/train-config.json``)."""

    grounding: BackendSection | None  # None exactly for an action that reads the instruction (cliport)
    action: str = Field(default="transporter", pattern=r"^(transporter|cliport|cliport-clip)$")
    # cliport-clip only: MaskCLIPConfig options of its frozen CLIP towers (checkpoint, clip_model, ...;
    # None or {}: weights from $PROGPORT_CLIP_CHECKPOINT); they run on the run's device
    clip: dict[str, Any] | None = None
    parser: ParserSection = ParserSection()
    profile: str = "cpu-small"
    rotations: int | None = Field(default=None, ge=1)  # place rotation bins (default: the profile's)
    iterations: int | None = Field(default=None, ge=1, le=MAX_ITERATIONS)
    # final iterations of linear learning-rate decay (None: the profile's)
    cooldown: int | None = Field(default=None, ge=0, le=MAX_ITERATIONS)
    batch_size: int | None = Field(default=None, ge=1, le=MAX_BATCH)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)
    device: str = "cpu"
    resume: bool = False
    # DDP processes on this machine (the global batch stays batch_size)
    nproc: int = Field(default=1, ge=1, le=MAX_WORKERS)
    precision: str = Field(default="auto", pattern=r"^(auto|fp32|bf16)$")  # auto: bf16 on CUDA if supported
    # DataLoader workers (None: 2 on CUDA, 0 on CPU)
    loader_workers: int | None = Field(default=None, ge=0, le=MAX_WORKERS)
    # pooled lets a task with long episodes, like separating-small-piles, dominate a multi-task run
    sampling: Sampling = "per-task"
    # TransporterConfig fields set over the profile's (``--model FIELD=VALUE``)
    overrides: dict[str, Any] = Field(default_factory=dict)

    @classmethod
    def build(cls, **values: Any) -> Self:
        """As ``Section.build``, but a refusal of the run's own checks (an unknown ``profile``,
        ``_settings_hold``) is raised as it is: its message is the one line the CLI prints."""
        try:
            return cls.model_validate(values)
        except ValidationError as error:
            problems = error.errors()
            own = problems[0].get("ctx", {}).get("error") if len(problems) == 1 else None
            if isinstance(own, ProgportError) and problems[0]["loc"] in ((), ("profile",)):
                raise own from None
            raise ConfigError(validation_message(error, cls, f"{cls.__name__} configuration")) from None

    @field_validator("profile")
    @classmethod
    def _known_profile(cls, value: str) -> str:
        from progport.backends.action.transporter.config import profile as get_profile

        get_profile(value)  # an unknown name lists the valid ones
        return value

    @field_validator("clip")
    @classmethod
    def _clip_options(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        if value is not None:
            from progport.backends.grounding.maskclip.config import MaskCLIPConfig

            MaskCLIPConfig(**value)  # a bad option is a ConfigError naming it
        return value

    @model_validator(mode="after")
    def _clip_for_cliport_clip(self) -> TrainRunConfig:
        if self.clip is not None and self.action != "cliport-clip":
            where = f"--action cliport-clip, not {self.action}"
            raise ValueError(f"CLIP towers (--clip-checkpoint) apply to {where}")
        return self

    @model_validator(mode="after")
    def _settings_hold(self) -> TrainRunConfig:
        """``--cooldown`` within the run, valid ``--model`` settings, a step that fits in memory."""
        train, model = self.settings()
        check_training_memory(model, train.batch_size, self.device)
        return self

    def check_backends(self) -> None:
        """The checks that look the action and grounding up in their registries: a grounding where the
        action needs one, its options, no ``--model`` setting the action fixes itself.

        Not validators: a lookup imports the backend (torch), and an experiment builds a config per
        model only to name its folder.
        """
        check_grounding_section(self.action, self.grounding)
        check_options("grounding", self.grounding)
        check_fixed_settings(self)

    def clip_config(self, device: str) -> MaskCLIPConfig:
        """The CLIP towers of a cliport-clip run, on ``device``."""
        from progport.backends.grounding.maskclip.config import MaskCLIPConfig

        return MaskCLIPConfig(**{**(self.clip or {}), "device": device})

    def settings(self) -> tuple[TransporterTrainConfig, TransporterConfig]:
        """The profile's training and model configs with this run's changes (a bad one: one ConfigError;
        a config built by ``build`` has had them checked, and its step's memory, once already)."""
        from progport.backends.action.transporter.config import profile as get_profile

        chosen = get_profile(self.profile)
        changes: dict[str, int] = {"seed": self.seed}
        if self.iterations is not None:
            changes["iterations"] = self.iterations
        if self.cooldown is not None:
            iterations = changes.get("iterations", chosen.train.iterations)
            if self.cooldown > iterations:
                raise ConfigError(
                    f"--cooldown {self.cooldown} is longer than the run's {iterations} iterations (--iters)"
                )
            changes["cooldown"] = self.cooldown
        if self.batch_size is not None:
            changes["batch_size"] = self.batch_size
        settings = dict(self.overrides) | ({} if self.rotations is None else {"n_rotations": self.rotations})
        return chosen.train.replace(**changes), chosen.model.replace(**settings)

    def batch(self) -> int:
        """The global batch size: ``batch_size``, else the profile's."""
        from progport.backends.action.transporter.config import profile as get_profile

        return self.batch_size or get_profile(self.profile).train.batch_size


def check_training_memory(model: TransporterConfig, batch: int, device: str = "cpu") -> None:
    """Refuse (one ConfigError) a training whose step is estimated not to fit in memory, before any work."""
    budget, holder = training_budget(device)
    needed = model.training_bytes(batch)
    problem = memory_problem(needed, f"training this model at batch {batch}", budget, holder)
    if problem is not None:
        raise ConfigError(problem)


def training_budget(device: str) -> tuple[int, str]:
    """What a training step on ``device`` may take, and what gives it: ``MEMORY_BUDGET`` of this machine
    on the CPU, 90% of the GPU's own memory on CUDA (the activations live there)."""
    if device == "cpu":
        return MEMORY_BUDGET, MACHINE
    import torch

    from progport.backends.device import resolve_device

    where = resolve_device(device)
    if where.type != "cuda":
        return MEMORY_BUDGET, MACHINE
    total = torch.cuda.get_device_properties(where).total_memory
    return int(0.9 * total), f"{where} ({total / GIB:.0f} GiB)"


def split_tasks(text: str) -> list[str]:
    """``"a,b"`` -> ``["a", "b"]``, validated against the task registry; ``basic`` names the 10 basic tasks."""
    from progport.tasks.registry import BASIC_TASKS, get_task

    tasks: list[str] = []
    for name in (t.strip() for t in text.split(",") if t.strip()):
        for task in BASIC_TASKS if name == "basic" else (name,):
            get_task(task)
            if task in tasks:
                raise ConfigError(f"--tasks names {task!r} twice")
            tasks.append(task)
    if not tasks:
        raise ConfigError("--tasks is empty: give one or more task ids separated by commas (or basic)")
    return tasks


def check_threads(threads: int | None) -> None:
    """``--threads`` within ``MAX_THREADS`` (checked before any work; each thread reserves a stack)."""
    if threads is not None and threads > MAX_THREADS:
        raise ConfigError(f"--threads must be at most {MAX_THREADS}, got {threads}")


def set_threads(threads: int | None) -> None:
    """Limit torch's CPU threads (oversubscribed threads are many times slower on a shared machine)."""
    check_threads(threads)
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


# what a resumed run must share with the run it continues (it defines the samples); a field missing from
# an older run's train-config.json had this value then
RESUME_FIXED: dict[str, Any] = {
    "tasks": None, "demos": None, "action": None, "grounding": None, "sampling": "pooled", "rotations": None,
    "overrides": {},
}  # fmt: skip
RESUME_FLAGS = {name: "--model" if name == "overrides" else f"--{name}" for name in RESUME_FIXED}  # as typed


def check_run_folder(config: TrainRunConfig) -> None:
    """Refuse, before any work, a new run into a folder that holds one, a resume of nothing, or a resume
    whose tasks, demos, action, grounding backend, sampling, rotations or --model settings differ from the run's."""
    from progport.backends.action.transporter.train_state import STATE_FILE
    from progport.io import jsonfile

    check_state_file(config.out / STATE_FILE, config.resume, "a training run")
    saved_file = config.out / "train-config.json"
    if not config.resume or not saved_file.is_file():
        return
    try:
        saved = jsonfile.loads(saved_file.read_text(), str(saved_file))
    except (OSError, ValueError) as err:
        raise DataError(f"{saved_file}: not a readable run configuration ({err})") from err
    now = config.model_dump(mode="json")

    def fixed(values: dict[str, Any], name: str) -> Any:
        value = values.get(name, RESUME_FIXED[name])
        if name == "grounding" and isinstance(value, dict):
            return value.get("name")  # a grounding's name, not its options
        return value

    model = model_change(config, fixed(saved, "overrides"))  # None before the run wrote its model
    changed = [
        f"{RESUME_FLAGS[name]} ({fixed(saved, name)!r} -> {fixed(now, name)!r})"
        for name in RESUME_FIXED
        if fixed(saved, name) != fixed(now, name) and (name != "overrides" or model is None)
    ]
    if model:
        changed.append(model)
    if changed:
        raise ConfigError(f"cannot resume {config.out}: the run was trained with other {', '.join(changed)}")


def model_change(config: TrainRunConfig, saved_overrides: dict[str, Any]) -> str | None:
    """How the model this resume would build differs from the one the run in ``config.out`` trains
    (``--model (...) -> (...)``; "" when they agree; None when the run has not written its model yet).
    The model's own settings count, not the --model flags as typed. A field that neither the run nor
    this resume set is a default changed since the run began (the place gate, 2026-12-25): named,
    with the --model settings that continue the run as it was trained."""
    import json

    from progport.backends.action.transporter.config import TransporterConfig
    from progport.backends.action.transporter.trainer import RUN_FILE
    from progport.io import jsonfile

    run_file = config.out / RUN_FILE
    if not run_file.is_file() or config.action != "transporter":
        return None  # the baselines build their own model config from the profile's
    try:
        record = jsonfile.loads(run_file.read_text(), str(run_file))
        saved = TransporterConfig.from_saved(record["model"], source=f"{run_file} (model config)")
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DataError(f"{run_file}: not a readable run record ({err})") from err
    built = config.settings()[1]
    fields = saved.differing_fields(built)
    if not fields:
        return ""
    saved_values, built_values = saved.model_dump(mode="json"), built.model_dump(mode="json")
    old = {name: saved_values[name] for name in fields}
    new = {name: built_values[name] for name in fields}
    text = f"--model ({old} -> {new})"
    if not set(fields) & (set(config.overrides) | set(saved_overrides)):
        flags = " ".join(
            f"--model {name}={value if isinstance(value, str) else json.dumps(value)}" for name, value in old.items()
        )
        text += f"; a default changed since it began: {flags} continues it as it was trained"
    return text


def check_state_file(state: Path, resume: bool, what: str) -> None:
    """A resume needs ``state``; a new run refuses a folder that has one (``what`` names the run)."""
    if resume and not state.is_file():
        raise ConfigError(f"nothing to resume: {state} does not exist")
    if not resume and state.exists():
        raise ConfigError(
            f"{state.parent} already holds {what}; pass --resume to continue it or choose another --out"
        )


def torch_threads() -> int:
    """Torch's intra-op CPU threads in this process (recorded with a run to state its CPU cost)."""
    import torch

    return int(torch.get_num_threads())


def train_cpu_seconds(metadata: Mapping[str, Any]) -> float:
    """A model's training cost in thread-seconds over all its processes, from what it records: the
    counted ``train_thread_seconds`` (each stretch at its own threads), else, for a model saved before
    they were counted, ``train_seconds`` at the threads of its last stretch."""
    processes = max(1, int(float(metadata.get("processes", 1) or 1)))
    counted = metadata.get("train_thread_seconds")
    if counted is not None:
        return float(counted) * processes
    threads = max(1, int(float(metadata.get("torch_threads", 1) or 1)))
    return float(metadata.get("train_seconds", 0.0)) * threads * processes


def precision_for(precision: str, device: str) -> str:
    """``auto`` -> ``bf16`` on a CUDA device that supports it, else ``fp32``; other values unchanged."""
    if precision != "auto":
        return precision
    import torch

    from progport.backends.device import resolve_device

    on_cuda = resolve_device(device).type == "cuda"
    return "bf16" if on_cuda and torch.cuda.is_bf16_supported() else "fp32"


def ensure_all_demos(config: DemoRunConfig, log: Log, pool: WorkPool[Any, Any] | None = None) -> list[Path]:
    """The demonstration folder of every task, generated (on ``pool``) where missing."""
    from progport.pipeline.training.demos_source import ensure_demos

    folders = []
    for task in config.tasks:
        log(f"demos: {task} x{config.demos} in {config.data_dir}")
        folder, _ = ensure_demos(task, config.demos, config.data_dir, config.workers, pool=pool)
        folders.append(folder)
    return folders


def check_train_config(config: TrainRunConfig) -> None:
    """Refuse, before any work, what the config's validators cannot see: a grounding or option the
    backends refuse (``check_backends``) and imported demonstrations that cannot serve the run."""
    config.check_backends()
    from progport.pipeline.training.demos_source import check_imported_demos

    grounding = config.grounding.name if config.grounding is not None else None
    check_imported_demos(config.data_dir, config.tasks, config.demos, grounding)


def train_run(
    config: TrainRunConfig, log: Log, pool: WorkPool[Any, Any] | None = None, progress: bool = True
) -> dict[str, Any]:
    """Run the training of ``config`` in this process (one rank when ``torch.distributed`` is initialised);
    ``progress``: its own bar (off where the caller draws one, as an experiment's parallel trainings).

    ``config`` is checked and its folder locked by the caller (``launch.train``, ``launch.locked_run``).
    Rank 0 generates missing demonstrations (on the work pool ``pool``) while the other ranks wait; every rank
    builds the same samples; the trainer splits each batch over the ranks and rank 0 writes.
    """
    from progport.backends.action.transporter.trainer import train as run_training
    from progport.backends.action.transporter.trainer import world
    from progport.io.atomic import atomic_write_text
    from progport.pipeline.training.ddp import rank_device, wait_for_rank_zero
    from progport.pipeline.training.demos_source import demo_provenance, demo_steps
    from progport.pipeline.training.samples import samples_for

    rank, size = world()
    train_config, base = config.settings()
    started = time.perf_counter()
    if rank == 0:
        folders = ensure_all_demos(config, log, pool)
    wait_for_rank_zero()
    if rank != 0:
        folders = ensure_all_demos(config, log)  # complete by now: nothing is generated
    steps = (
        (task, replace(step, task=task))
        for task, folder in zip(config.tasks, folders, strict=True)
        for step in demo_steps(folder, config.demos)
    )
    local_rank = int(os.environ.get("LOCAL_RANK", "0")) if size > 1 else 0
    device = rank_device(config.device, local_rank) if size > 1 else config.device
    clip = config.clip_config(device) if config.action == "cliport-clip" else None
    model_config, bank, skipped, extra = samples_for(
        config.action, base, steps, grounding=config.grounding, parser=config.parser,
        sampling=config.sampling, clip=clip,
    )  # fmt: skip
    from progport.pipeline.training.sample_bank import SAMPLING_DESCRIPTIONS

    log(
        f"samples: {bank.size} grounded steps from {len(config.tasks)} task(s) ({skipped} skipped: "
        f"instruction not parsed or not grounded) in {time.perf_counter() - started:.0f} s, "
        f"sampled {SAMPLING_DESCRIPTIONS[config.sampling]}"
    )
    metadata = {
        "tasks": list(config.tasks),
        "demos": config.demos,
        "action": config.action,
        "grounding": config.grounding.name if config.grounding is not None else None,
        "profile": config.profile,
        "samples": bank.size,
        "sampling": config.sampling,
        "task_samples": bank.group_sizes(),
        "task_shares": {task: round(share, 4) for task, share in bank.group_shares().items()},
        "skipped_steps": skipped,
        "torch_threads": torch_threads(),  # per process: CPU-hours = train_seconds x threads x processes
        "processes": size,
        "trained_on": demo_provenance(list(config.tasks), folders, config.demos),  # split and seeds
        **extra,
        "run_config": config.model_dump(mode="json"),  # inside every checkpoint of the run
    }
    if rank == 0:
        config.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(config.out / "train-config.json", config.model_dump_json(indent=2) + "\n")
    on_cuda = rank_device(device, 0) != "cpu"
    loader_workers = config.loader_workers if config.loader_workers is not None else (2 if on_cuda else 0)
    result = run_training(
        model_config,
        train_config,
        bank,
        config.out,
        device=device,
        resume=config.resume,
        metadata=metadata,
        precision=precision_for(config.precision, device),
        loader_workers=loader_workers,
        progress=progress,
    )
    summary = {key: value for key, value in metadata.items() if key not in ("run_config", *extra)}
    return {"run": str(config.out), **summary, **_result_json(result)}


def fixed_settings(action: str) -> tuple[str, ...]:
    """The model fields ``action`` sets itself, which ``--model`` may not change (the baselines' sentence model)."""
    from progport.backends.action.base import ACTION

    return ACTION.get(action).fixed_settings


def check_fixed_settings(config: TrainRunConfig) -> None:
    """Refuse a ``--model`` setting that the run's action sets itself."""
    fixed = fixed_settings(config.action)
    clash = [name for name in config.overrides if name in fixed]
    if clash:
        raise ConfigError(
            f"--model {clash[0]}={config.overrides[clash[0]]}: --action {config.action} sets "
            f"{', '.join(fixed)} itself; drop it"
        )


def _result_json(result: object) -> dict[str, object]:
    if is_dataclass(result) and not isinstance(result, type):
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(result).items()}
    return {}
