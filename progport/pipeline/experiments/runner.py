"""Run an experiment: generate demos, train every configuration once, evaluate every cell, write results.

Every stage resumes: a model whose folder holds a finished checkpoint is reused (an interrupted one
continues from its state), every evaluation appends to an episode log that a rerun continues, and
``results.*`` are rewritten atomically after each model's evaluation.

Everything runs on one work pool (``progport.runners``). On the default one (this process) the
models are trained one after the other here, each generating its missing demos first. On a parallel
one (a local pool or Ray) this process first generates every missing demo folder (attempts on the
workers), then each model still to train is one unit (``train_unit``: one model folder, trained or
continued by the worker, which writes its checkpoints there; on a multi-node cluster ``--out``,
``--data`` and ``--models`` must be on a shared file system), and evaluation episodes are units too.
A model's bytes depend on its seed (and its torch threads), never on the work pool or the workers.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from progport.errors import ConfigError
from progport.io import jsonfile
from progport.io.atomic import atomic_write_text
from progport.io.lock import folder_lock
from progport.pipeline.config import BackendSection, RunConfig, check_options
from progport.pipeline.experiments.config import ExperimentConfig
from progport.pipeline.experiments.paper import paper_numbers
from progport.pipeline.experiments.plan import (
    ACTIONS,
    CLIP_VARIANT,
    Cell,
    Training,
    Unavailable,
    paper_method,
    plan,
    unavailable,
)
from progport.pipeline.experiments.report import ResultRow, write_results
from progport.pipeline.experiments.tables import TableSpec
from progport.pipeline.experiments.training_bars import Bar, TrainingBars
from progport.pipeline.training.run import TrainRunConfig, train_cpu_seconds
from progport.runners import Resources, WorkPool

Log = Callable[[str], None]
EpisodeBar = Bar  # (label, total) -> advance-by-one: episodes of a cell, iterations of a training
CONFIG_FILE = "experiment.json"


@dataclass(frozen=True)
class ExperimentResult:
    """What an invocation produced: every row, the rows it could not fill, models trained and reused."""

    spec: TableSpec
    out: Path
    rows: tuple[ResultRow, ...]
    unavailable: tuple[Unavailable, ...]
    trained: int
    reused: int

    def summary(self) -> dict[str, Any]:
        """The ``--json`` line."""
        return {
            "table": self.spec.name,
            "out": str(self.out),
            "rows": [
                {
                    "method": r.method,
                    "setting": r.setting,
                    "demos": r.demos,
                    "grounding": r.grounding,
                    "task": r.task,
                    "score": r.score,
                    "episodes": r.episodes,
                    "trained_with": r.trained_with,
                }
                for r in self.rows
            ],
            "trained": self.trained,
            "reused": self.reused,
        }


def check_folder(config: ExperimentConfig) -> None:
    """Refuse, before any work, a folder that holds another table's experiment."""
    path = config.out / CONFIG_FILE
    if not path.is_file():
        return
    try:
        table = jsonfile.loads(path.read_text(), str(path), ConfigError)["table"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError(f"{path}: not a progport experiment record; choose another --out") from None
    if table != config.table:
        raise ConfigError(
            f"{config.out} holds the {table} experiment; choose another --out for {config.table}"
        )


def run_experiment(
    config: ExperimentConfig,
    spec: TableSpec,
    log: Log,
    bar: EpisodeBar,
    command: str = "",
    pool: WorkPool[Any, Any] | None = None,
    threads: int | None = None,
) -> ExperimentResult:
    """Train and evaluate everything ``config`` names, writing ``DIR/results.{json,md,png}`` as rows finish.

    Demos, trainings and evaluation episodes run on ``pool`` (default: this process, in turn);
    its workers use ``threads`` torch threads each (default 1).
    """
    pool = pool if pool is not None else WorkPool()
    check_folder(config)
    for section in (*config.groundings, config.gt):
        check_options("grounding", section)
    cells = plan(config, spec)
    trainings = {cell.training.folder(config): cell.training for cell in cells}  # Training holds dicts
    for folder, training in trainings.items():
        training.run_config(config, folder).settings()  # --cooldown, --model: refused before any work
    with folder_lock(config.out, "experiment"):  # one run at a time per --out (made here if missing)
        check_folder(config)  # again, under the lock
        record = json.dumps(config.model_dump(mode="json"), indent=2) + "\n"
        atomic_write_text(config.out / CONFIG_FILE, record)
        missing = tuple(unavailable(config, spec))
        log(f"{spec.paper_table} ({spec.name}): {len(trainings)} model(s), {len(cells)} row(s)")
        trained, reused = train_models(list(trainings.values()), config, log, bar, pool, threads)
        rows: list[ResultRow] = []
        groups: dict[tuple[Path, str], list[Cell]] = {}
        for cell in cells:
            groups.setdefault((cell.training.folder(config), cell.grounding_name), []).append(cell)
        for (folder, _), group in groups.items():
            rows.extend(evaluate_group(group, folder, config, spec, bar, pool, threads))
            write_results(config, spec, rows, missing, command)
    return ExperimentResult(spec, config.out, tuple(rows), missing, trained, reused)


def train_models(
    trainings: list[Training],
    config: ExperimentConfig,
    log: Log,
    bar: EpisodeBar,
    pool: WorkPool[Any, Any],
    threads: int | None = None,
) -> tuple[int, int]:
    """Every model trained or reused (see the module docstring); returns (trained now, reused).

    On a serial ``pool`` each model trains here in turn (``ensure_model``); on a parallel one each
    training gets a ``bar`` moved from its ``metrics.csv`` (``TrainingBars``).
    """
    parallel = pool.kind != "serial"
    if parallel:  # every demo folder first: trainings running side by side only read them
        ensure_experiment_demos(trainings, config, log, pool)
    trained = reused = 0
    units: list[TrainingUnit] = []
    for number, training in enumerate(trainings, start=1):
        log(
            f"model {number}/{len(trainings)}: {training.method} {training.setting} "
            f"{training.demos} demos on {','.join(training.tasks)}"
        )
        if not parallel:
            fresh = ensure_model(training, config, log)
            trained, reused = trained + fresh, reused + (not fresh)
            continue
        run_config = model_to_train(training, config, log)
        if run_config is None:
            reused += 1
        else:
            units.append(TrainingUnit(run_config, threads or 1))
    if units:
        gpus = 1.0 if config.device.startswith("cuda") else 0.0
        need = Resources(cpus=float(threads or 1), gpus=gpus)
        shown = [
            (f"training {u.config.out.name}", u.config.out, u.config.settings()[0].iterations) for u in units
        ]
        with (
            TrainingBars(shown, bar),
            closing(pool.map(train_unit, units, in_flight=pool.slots, resources=need)) as finished,
        ):
            for unit, lines in finished:
                log(f"  trained {unit.config.out.name}")
                for line in lines:
                    log(f"    {line}")
                trained += 1
    return trained, reused


def ensure_experiment_demos(
    trainings: list[Training], config: ExperimentConfig, log: Log, pool: WorkPool[Any, Any]
) -> None:
    """Every training task's demos (the largest count any model needs), generated on ``pool`` where missing."""
    from progport.pipeline.training.demos_source import ensure_demos

    needed: dict[str, int] = {}
    for training in trainings:
        for task in training.tasks:
            needed[task] = max(needed.get(task, 0), training.demos)
    for task, count in needed.items():
        log(f"demos: {task} x{count} in {config.data_dir}")
        ensure_demos(task, count, config.data_dir, config.workers, pool=pool)


def model_to_train(training: Training, config: ExperimentConfig, log: Log) -> TrainRunConfig | None:
    """The run configuration that trains (or continues) ``training``'s model; None when it is finished."""
    from progport.backends.action.transporter.config import profile
    from progport.backends.action.transporter.model_io import MODEL_FILE, load_model
    from progport.backends.action.transporter.train_state import STATE_FILE

    folder = training.folder(config)
    target = config.iterations or profile(config.profile).train.iterations
    if (folder / MODEL_FILE).is_file():
        _, metadata = load_model(folder)
        if int(metadata.get("iteration", 0)) >= target:
            log(f"  reused {folder.name} ({target} iterations)")
            return None
    resume = (folder / STATE_FILE).is_file()
    log(f"  {'continuing' if resume else 'training'} {folder.name}")
    return training.run_config(config, folder, resume)


def ensure_model(training: Training, config: ExperimentConfig, log: Log) -> bool:
    """Train (or continue) ``training``'s model here unless it is finished; True when trained now.

    As ``progport train`` would: missing demos on ``config.workers`` local processes.
    """
    from progport.pipeline.training.launch import train
    from progport.runners import PoolConfig

    run_config = model_to_train(training, config, log)
    if run_config is None:
        return False
    where = PoolConfig(workers=config.workers)
    train(run_config, lambda line: log(f"  {line}"), where, command="experiment")
    return True


@dataclass(frozen=True)
class TrainingUnit:
    """One model to train (or continue) on a worker: its run configuration and the worker's torch threads."""

    config: TrainRunConfig
    threads: int = 1


def train_unit(unit: TrainingUnit) -> tuple[str, ...]:
    """Train ``unit``'s model into its folder in this process (any worker); returns its log lines.

    Its demos are complete (``ensure_experiment_demos``), so the worker generates nothing.
    """
    import torch

    from progport.pipeline.training.launch import locked_run
    from progport.pipeline.training.run import check_train_config, train_run

    torch.set_num_threads(unit.threads)
    lines: list[str] = []
    check_train_config(unit.config)
    with locked_run(unit.config, "experiment"):  # --models may be shared by other experiments
        train_run(unit.config, lines.append, progress=False)  # the experiment draws its bar (TrainingBars)
    return tuple(lines)


def evaluate_group(
    cells: list[Cell],
    folder: Path,
    config: ExperimentConfig,
    spec: TableSpec,
    bar: EpisodeBar,
    pool: WorkPool[Any, Any] | None = None,
    threads: int | None = None,
) -> list[ResultRow]:
    """Evaluate one model with one grounding on each cell's task; a rerun plays only missing episodes.

    The episodes run on ``pool`` (default: this process), workers with ``threads`` torch threads.
    """
    from progport.backends.action.transporter.model_io import load_model, resolve_checkpoint
    from progport.pipeline.evaluation.episode_log import EpisodeLog, fingerprints, log_name
    from progport.pipeline.evaluation.evaluate import evaluate_episodes
    from progport.pipeline.evaluation.stats import summarize
    from progport.pipeline.rollout.build import build_policy
    from progport.pipeline.rollout.episode import score as mean_score
    from progport.tasks.seeds import episode_seeds

    first = cells[0]
    run_config = eval_config(first.training, first.grounding, folder, config)
    policy = build_policy(run_config)
    where = config.evals_dir / folder.name
    with folder_lock(where, "experiment"):  # --evals may be shared by other experiments (made if missing)
        episodes_log = EpisodeLog(
            where / log_name(first.grounding_name, config.split),
            *fingerprints(run_config, resolve_checkpoint(folder), config.split),
        )
        seconds = _Seconds(where / f"seconds-{first.grounding_name}-{config.split}.json")
        _, metadata = load_model(folder)
        seeds = episode_seeds(config.split, config.episodes, config.first_seed, flag="--eval-seed")
        rows = []
        for cell in cells:
            played = sum(episodes_log.get(cell.task, seed) is None for seed in seeds)
            advance = bar(
                f"{cell.training.method} {cell.training.setting} {cell.grounding_name} {cell.task}",
                config.episodes,
            )
            started = time.perf_counter()
            results = evaluate_episodes(
                policy,
                run_config,
                [cell.task],
                config.split,
                config.episodes,
                _hook(advance),
                pool=pool,
                log=episodes_log,
                threads=threads,
                first_seed=config.first_seed,
            )[cell.task]
            spent = seconds.add(cell.task, time.perf_counter() - started if played else 0.0)
            row = _row(cell, round(mean_score(results), 2), metadata, spent, folder, config, spec)
            summary = summarize(results)
            rows.append(
                replace(
                    row,
                    split=config.split,
                    first_seed=seeds[0],
                    stderr=summary.interval.stderr,
                    ci95=(summary.interval.low, summary.interval.high),
                    failed=sum(summary.failures.values()),
                )
            )
        return rows


def eval_config(
    training: Training, grounding: BackendSection | None, folder: Path, config: ExperimentConfig
) -> RunConfig:
    """The run configuration that evaluates ``training``'s model in ``folder`` with ``grounding``."""
    action = ACTIONS[training.method]
    options = {"checkpoint": str(folder), "device": config.device}
    if training.method == CLIP_VARIANT and config.clip_checkpoint is not None:
        options["clip_checkpoint"] = str(config.clip_checkpoint)
    run_config = RunConfig.build(
        parser=config.parser,
        grounding=grounding,
        action={"name": action, "options": options},
        episodes={"count": config.episodes},
    )
    run_config.validate_names()
    return run_config


def _row(
    cell: Cell,
    score: float,
    metadata: dict[str, Any],
    eval_seconds: float,
    folder: Path,
    config: ExperimentConfig,
    spec: TableSpec,
) -> ResultRow:
    t = cell.training
    method = paper_method(t.method)
    if method == "cliport":
        supervision = "clip"
    else:
        supervision = "gt" if spec.ablation and cell.grounding_name == "gt" else "maskclip"
    paper = paper_numbers().lookup(spec.name, method, t.setting, supervision, t.demos, cell.task)
    return ResultRow(
        method=cell.method_label(config),  # "... (stand-in)" on the builtin stand-in CLIP
        setting=t.setting,
        demos=t.demos,
        grounding=cell.grounding_name,
        task=cell.task,
        score=score,
        episodes=config.episodes,
        trained_with=t.grounding.name if t.grounding is not None else "none",
        trained_on=t.tasks,
        profile=config.profile,
        iterations=int(metadata.get("iteration", 0)),
        train_seconds=float(metadata.get("train_seconds", 0.0)),
        eval_seconds=round(eval_seconds, 1),
        model=str(folder.relative_to(config.out) if folder.is_relative_to(config.out) else folder),
        paper=paper,
        paper_supervision=supervision if paper is not None else None,
        stand_in=cell.on_standin(config),
        train_thread_seconds=train_cpu_seconds(metadata),
    )


def _hook(advance: Callable[[], None]) -> Callable[[str, object], None]:
    return lambda _task, _result: advance()


class _Seconds:
    """Evaluation seconds per task, accumulated over invocations in a small JSON file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            loaded = jsonfile.loads(path.read_text(), str(path))
            self.values = {str(k): float(v) for k, v in loaded.items()}
        except (OSError, ValueError, AttributeError, TypeError):
            self.values = {}

    def add(self, task: str, seconds: float) -> float:
        """Add ``seconds`` to ``task``'s total (written atomically); returns the total."""
        self.values[task] = self.values.get(task, 0.0) + seconds
        if seconds:
            atomic_write_text(self.path, json.dumps(self.values, indent=1, sort_keys=True) + "\n")
        return self.values[task]
