"""The CLI's shared options and the one place they become a ``RunConfig`` (and path checks before work).

Each flag reaches only the backend that declares the matching option: ``--device`` goes to every
backend whose ``Options`` has a ``device`` field, ``--checkpoint`` to the action backend's
``checkpoint``, ``--clip-checkpoint`` (maskclip) and ``--grounding-checkpoint`` (learned) to the
grounding backend's ``checkpoint`` (``--clip-checkpoint`` goes to an action backend's own
``clip_checkpoint`` where it has one: ``cliport-clip``). A flag given for a backend that has no such
option, or for another backend than its own, is an error, not silently dropped.
``--grounding-option FIELD=VALUE`` sets any other field of the grounding backend's ``Options``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import typer

from progport.errors import ConfigError

DEVICE_HELP = "Torch device for neural backends: auto, cpu, cuda, cuda:N."
RENDERER_HELP = "Observation renderer: fast or cliport (see docs/benchmark.md)."


def grounding_option(default: str) -> Any:
    """``--grounding``; None when not given (``chosen_grounding`` applies ``default``)."""
    return typer.Option(
        None,
        "--grounding",
        help=f"Grounding backend: gt, oracle, maskclip, learned (or a plugin); default {default} "
        "(none with --action cliport or cliport-clip, which read the whole instruction).",
    )


def chosen_grounding(grounding: str | None, action: str, default: str) -> str | None:
    """The grounding to use: as given, else ``default``; None for an action that reads the instruction."""
    from progport.backends.action.base import ACTION

    if grounding is None and not ACTION.get(action).reads_instruction:
        return default
    return grounding


def action_option(default: str) -> Any:
    return typer.Option(
        default,
        "--action",
        help="Action backend: heuristic, transporter, cliport, cliport-clip (or a plugin).",
    )


def device_option() -> Any:
    return typer.Option("cpu", "--device", help=DEVICE_HELP)


def checkpoint_option() -> Any:
    return typer.Option(None, "--checkpoint", help="Transporter run folder or checkpoint file.")


def clip_checkpoint_option() -> Any:
    return typer.Option(
        None,
        "--clip-checkpoint",
        help="CLIP weights for maskclip or --action cliport-clip (or set PROGPORT_CLIP_CHECKPOINT); builtin: progport's pretrained stand-in (docs/vl-pretraining.md).",
    )


def grounding_checkpoint_option() -> Any:
    return typer.Option(
        None,
        "--grounding-checkpoint",
        help="Learned grounding run folder or checkpoint file (default: the shipped model).",
    )


# The grounding backends that take each checkpoint flag (the flag reaches their ``checkpoint`` option).
GROUNDING_CHECKPOINT_FLAGS = {"--clip-checkpoint": "maskclip", "--grounding-checkpoint": "learned"}


def option_fields(kind: str, name: str) -> Mapping[str, Any]:
    """The fields of the ``Options`` that backend ``name`` of ``kind`` (grounding or action) declares."""
    from progport.backends.action.base import ACTION
    from progport.backends.grounding.base import GROUNDING
    from progport.backends.options import NoOptions

    registry = GROUNDING if kind == "grounding" else ACTION
    return getattr(registry.get(name), "Options", NoOptions).model_fields


def grounding_flags(
    grounding: str, clip_checkpoint: Path | None, grounding_checkpoint: Path | None
) -> dict[str, Any]:
    """The checkpoint flags of the grounding backend, checked: each applies to its own backend only."""
    given = {"--clip-checkpoint": clip_checkpoint, "--grounding-checkpoint": grounding_checkpoint}
    takes_one = "checkpoint" in option_fields("grounding", grounding)
    for flag, value in given.items():
        owner = GROUNDING_CHECKPOINT_FLAGS[flag]
        if (
            value is not None and takes_one and grounding != owner
        ):  # no checkpoint at all: backend_options says so
            raise ConfigError(f"{flag} applies to --grounding {owner}, not --grounding {grounding}")
    return {flag: ("checkpoint", value) for flag, value in given.items()}


def grounding_settings_option() -> Any:
    return typer.Option(
        None,
        "--grounding-option",
        help="A grounding backend option FIELD=VALUE (repeatable; VALUE is JSON or a word), e.g. "
        "--grounding-option flip_average=true --grounding-option 'contrast=[]'. docs/backends.md lists them.",
    )


# Grounding options that have a flag of their own (``--grounding-option`` refuses them).
OWN_FLAG_OPTIONS = {"checkpoint": "--grounding-checkpoint or --clip-checkpoint", "device": "--device"}


def grounding_settings(grounding: str, pairs: list[str] | None) -> dict[str, Any]:
    """``--grounding-option FIELD=VALUE`` pairs -> {field: value} of grounding backend ``grounding``'s
    ``Options`` (values are checked with the whole configuration)."""
    if not pairs:
        return {}
    declared = option_fields("grounding", grounding)
    fields = [name for name in declared if name not in OWN_FLAG_OPTIONS]
    if not fields:
        raise ConfigError(
            f"--grounding-option does not apply to grounding backend {grounding!r} (its options: none)"
        )
    for pair in pairs:
        field = pair.partition("=")[0].strip()
        if field in OWN_FLAG_OPTIONS and field in declared:
            raise ConfigError(
                f"--grounding-option {pair!r}: {field} has its own flag, {OWN_FLAG_OPTIONS[field]}"
            )
    return field_settings(pairs, "--grounding-option", f"{grounding} grounding", fields, f"{fields[-1]}=...")


def lexicon_option() -> Any:
    return typer.Option(None, "--lexicon", help="Lexicon file (default: the shipped one).")


EXECUTOR_HELP = "Where work units run: local (this process, or --workers processes) or ray (docs/scaling.md)."
RAY_ADDRESS_HELP = "Ray cluster to join with --executor ray (default: $RAY_ADDRESS; none: a local Ray instance of --workers CPUs)."


def executor_option() -> Any:
    return typer.Option("local", "--executor", help=EXECUTOR_HELP)


def ray_address_option() -> Any:
    return typer.Option(None, "--ray-address", help=RAY_ADDRESS_HELP)


def sampling_option() -> Any:
    return typer.Option(
        "per-task",
        "--sampling",
        help="How a multi-task training draws each sample's task. per-task: uniformly, then one of its "
        "steps; pooled: all steps alike; sqrt: in proportion to the square root of its steps.",
    )


def cooldown_option() -> Any:
    return typer.Option(
        None,
        "--cooldown",
        min=0,
        help="Final iterations over which the learning rate falls linearly towards 0 (default: the "
        "profile's, 0: constant). A resumed run may add one that starts after its last iteration.",
    )


def net_settings_option() -> Any:
    return typer.Option(
        None,
        "--net",
        help="A network setting FIELD=VALUE (repeatable; VALUE is JSON or a word), e.g. --net stem_depth=2 "
        "--net decode_stem=true. docs/learned-grounding.md lists them.",
    )


def model_settings_option() -> Any:
    return typer.Option(
        None,
        "--model",
        help="A model setting FIELD=VALUE over the profile's (repeatable; VALUE is JSON or a word), "
        "e.g. --model place_gate=object. `progport model info` lists a checkpoint's settings.",
    )


def model_settings(pairs: list[str] | None) -> dict[str, Any]:
    """``--model FIELD=VALUE`` pairs -> {field: value} of TransporterConfig fields."""
    from progport.backends.action.transporter.config import TransporterConfig

    return field_settings(pairs, "--model", "model", TransporterConfig.model_fields, "place_gate=object")


def net_settings(pairs: list[str] | None) -> dict[str, Any]:
    """``--net FIELD=VALUE`` pairs -> {field: value} of the learned grounding's NetConfig fields."""
    from progport.backends.grounding.learned.config import NetConfig

    return field_settings(pairs, "--net", "network", NetConfig.model_fields, "stem_depth=2")


def training_settings(pairs: list[str] | None) -> dict[str, Any]:
    """``--training FIELD=VALUE`` pairs -> {field: value} of the learned grounding's GroundingTrainConfig fields."""
    from progport.backends.grounding.learned.config import GroundingTrainConfig

    return field_settings(pairs, "--training", "training", GroundingTrainConfig.model_fields, "negatives=3")


def field_settings(
    pairs: list[str] | None, flag: str, what: str, fields: Iterable[str], example: str
) -> dict[str, Any]:
    """``FIELD=VALUE`` pairs of ``flag`` (``what`` settings) -> {field: value}; VALUE is read as JSON, else
    kept as a string."""
    from progport.io.jsonfile import MAX_DEPTH, nesting_depth

    names = list(fields)
    settings: dict[str, Any] = {}
    for pair in pairs or []:
        field, sep, text = pair.partition("=")
        if not sep or not field.strip():
            raise ConfigError(f"{flag} {pair!r}: expected FIELD=VALUE, e.g. {example}")
        field = field.strip()
        if field not in names:
            raise ConfigError(
                f"{flag} {pair!r}: {field!r} is not a {what} setting (settings: {', '.join(names)})"
            )
        if nesting_depth(text) > MAX_DEPTH:  # refused here: json.loads would recurse past Python's limit
            raise ConfigError(f"{flag} {field}=...: the value is nested more than {MAX_DEPTH} levels deep")
        try:
            settings[field] = json.loads(text)
        except ValueError:
            settings[field] = text
    return settings


def threads_option() -> Any:
    return typer.Option(None, "--threads", min=1, help="CPU threads for torch (1 is fastest on a busy machine).")


def workers_option(what: str) -> Any:
    return typer.Option(
        None, "--workers", help=f"Parallel workers for {what} (default 1; with a Ray cluster, all its CPUs)."
    )


def executor_config(executor: str, workers: int | None, ray_address: str | None) -> Any:
    """The checked ``PoolConfig`` of ``--executor``/``--workers``/``--ray-address`` (nothing started yet)."""
    from progport.runners import PoolConfig

    config = PoolConfig(kind=executor, workers=workers, address=ray_address)
    config.check()
    return config


def backend_options(
    kind: str, name: str, shared: Mapping[str, Any], flags: Mapping[str, tuple[str, Any]]
) -> dict[str, Any]:
    """Options for backend ``name``: ``shared`` values its Options declares, plus each given flag.

    ``flags`` maps a CLI flag to (option name, value); None values were not given.
    """
    fields = option_fields(kind, name)
    options = {key: value for key, value in shared.items() if key in fields}
    for flag, (field, value) in flags.items():
        if value is None:
            continue
        if field not in fields:
            have = ", ".join(sorted(fields)) or "none"
            raise ConfigError(f"{flag} does not apply to {kind} backend {name!r} (its options: {have})")
        options[field] = value
    return options


def action_takes_clip(action: str) -> bool:
    """Whether ``--clip-checkpoint`` reaches the action backend (its ``clip_checkpoint``: cliport-clip)."""
    return "clip_checkpoint" in option_fields("action", action)


def grounding_section(
    grounding: str | None,
    action: str,
    device: str,
    clip_checkpoint: Path | None,
    grounding_checkpoint: Path | None,
    settings: list[str] | None = None,
) -> dict[str, Any] | None:
    """The grounding section of a run's configuration; None for an action that reads the instruction.

    ``settings``: the ``--grounding-option FIELD=VALUE`` pairs."""
    from progport.pipeline.config import check_grounding_section

    if grounding is None:
        check_grounding_section(action, None)
        for flag, value in (
            ("--clip-checkpoint", clip_checkpoint),
            ("--grounding-checkpoint", grounding_checkpoint),
            ("--grounding-option", settings or None),
        ):
            if value is not None:
                raise ConfigError(f"{flag} does not apply to --action {action}: it uses no grounding")
        return None
    options = backend_options(
        "grounding",
        grounding,
        {"device": device},
        grounding_flags(grounding, clip_checkpoint, grounding_checkpoint),
    )
    return {"name": grounding, "options": {**options, **grounding_settings(grounding, settings)}}


def run_config(
    *,
    grounding: str | None,
    action: str,
    device: str,
    checkpoint: Path | None,
    clip_checkpoint: Path | None,
    lexicon: Path | None,
    grounding_checkpoint: Path | None = None,
    grounding_options: list[str] | None = None,
    env: Mapping[str, Any] | None = None,
    episodes: Mapping[str, Any] | None = None,
) -> Any:
    """The validated ``RunConfig`` of a command's options (names, options, paths checked; nothing built).

    ``grounding`` None: the action backend reads the instruction itself (checked by ``validate_names``).
    """
    from progport.pipeline.config import RunConfig

    shared = {"device": device}
    if checkpoint is None and grounding is not None:
        checkpoint = standin_action_checkpoint(action, grounding, clip_checkpoint)
    flags: dict[str, tuple[str, Any]] = {"--checkpoint": ("checkpoint", checkpoint)}
    if action_takes_clip(action):  # the action's own CLIP towers, not a grounding's
        flags["--clip-checkpoint"] = ("clip_checkpoint", clip_checkpoint)
        clip_checkpoint = None
    config = RunConfig.build(
        env=dict(env) if env is not None else None,
        parser={"lexicon": lexicon},
        grounding=grounding_section(
            grounding, action, device, clip_checkpoint, grounding_checkpoint, grounding_options
        ),
        action={"name": action, "options": backend_options("action", action, shared, flags)},
        episodes=dict(episodes or {}),
    )
    config.validate_names()
    if lexicon is not None:
        check_input_file(lexicon, "--lexicon")
    return config


def standin_action_checkpoint(action: str, grounding: str, clip_checkpoint: Path | None) -> Path | None:
    """The action checkpoint val chose for ``grounding`` where it reads the builtin CLIP stand-in (no
    weights given, or ``builtin``), so ``run --grounding maskclip`` acts with the model trained on the
    stand-in's maps; None elsewhere (the action backend's own default)."""
    from progport.backends.action.base import ACTION
    from progport.backends.grounding.maskclip.config import uses_standin

    if action not in ACTION or not uses_standin(clip_checkpoint, (grounding,), os.environ):
        return None
    return ACTION.get(action).standin_checkpoint(grounding)


def policy_config(
    default_grounding: str,
    *,
    grounding: str | None,
    action: str,
    device: str,
    checkpoint: Path | None,
    clip_checkpoint: Path | None,
    grounding_checkpoint: Path | None,
    grounding_options: list[str] | None,
    lexicon: Path | None,
    env: Mapping[str, Any] | None = None,
    episodes: Mapping[str, Any] | None = None,
    check: Callable[[str | None], None] | None = None,
) -> tuple[str | None, Any]:
    """The policy flags ``act``, ``run`` and ``serve`` share -> (the grounding used, the ``RunConfig``).

    One mapping for the three (issue 29): ``--grounding`` else ``default_grounding`` (``chosen_grounding``),
    then ``run_config``; ``check`` sees that grounding before the configuration is built (``serve``:
    whether it can be served), so each command's checks keep their order and messages."""
    chosen = chosen_grounding(grounding, action, default_grounding)
    if check is not None:
        check(chosen)
    config = run_config(
        grounding=chosen,
        action=action,
        device=device,
        checkpoint=checkpoint,
        clip_checkpoint=clip_checkpoint,
        grounding_checkpoint=grounding_checkpoint,
        grounding_options=grounding_options,
        lexicon=lexicon,
        env=env,
        episodes=episodes,
    )
    return chosen, config


def check_output_folder(path: Path | None, flag: str) -> None:
    """``path`` may be created as a folder (or is one): no file in its place or above it."""
    if path is None:
        return
    for candidate in (path, *path.parents):
        if candidate.exists():
            if not candidate.is_dir():
                where = "" if candidate == path else f" ({candidate} is a file)"
                raise ConfigError(f"{flag} {path}: not a folder{where}")
            if not os.access(candidate, os.W_OK | os.X_OK):
                raise ConfigError(f"{flag} {path}: {candidate} is not writable")
            return


def check_output_file(path: Path, flag: str) -> None:
    """``path`` may be written as a file: not a folder, and its parent can be a folder."""
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder, not a file name")
    check_output_folder(path.parent, flag)


def check_input_file(path: Path, flag: str) -> None:
    """``path`` is an existing readable file."""
    if not path.is_file():
        raise ConfigError(f"{flag} {path}: no such file")


def check_checkpoint_flags(clip_checkpoint: Path | None, grounding_checkpoint: Path | None) -> None:
    """``--clip-checkpoint`` names a file (or ``builtin``) and ``--grounding-checkpoint`` a file or run
    folder, checked before a command makes demos or folders (loading them would fail only after)."""
    from progport.backends.grounding.maskclip.builtin import is_builtin

    if clip_checkpoint is not None and not is_builtin(clip_checkpoint):
        check_input_file(clip_checkpoint, "--clip-checkpoint")
    if grounding_checkpoint is not None:
        check_model_path(grounding_checkpoint, "--grounding-checkpoint")


def check_model_path(path: Path, flag: str) -> None:
    """``path`` (a checkpoint file or a run folder) exists."""
    if not path.exists():
        raise ConfigError(f"{flag} {path}: no such file or run folder")


def check_cache_dir() -> None:
    """``$PROGPORT_CACHE`` (or the default cache) can hold a folder."""
    from progport.tasks.assets.cache import ENV_VAR, default_cache_dir

    check_output_folder(default_cache_dir(), f"${ENV_VAR}")


def min_confidence_option(answer: str = "JSON, exit 3") -> Any:
    """``--min-confidence`` of ``act`` and ``serve`` (``answer``: what abstaining gives); None when not
    given (the grounding's calibrated default)."""
    return typer.Option(
        None,
        "--min-confidence",
        help=f"Abstain ({answer}) when a grounded concept's mask peaks below this (0-1; 0: never). "
        "Default: the grounding's calibrated threshold (learned 0.5; others 0), docs/real-robot.md.",
    )
