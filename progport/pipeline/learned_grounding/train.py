"""``progport grounding train``: demonstrations -> concept masks -> a trained learned-grounding checkpoint.

Missing train-split demonstrations are generated with the same resumable code as ``progport demos``;
every observation of the first ``demos`` episodes per task becomes one training sample.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import Field, field_validator, model_validator

from progport.core.limits import MAX_BATCH, MAX_DEMOS, MAX_ITERATIONS, MAX_SEED, check_memory
from progport.errors import ConfigError, DataError
from progport.pipeline.training.run import DemoRunConfig, check_state_file, training_budget

if TYPE_CHECKING:
    from progport.backends.grounding.learned.config import GroundingTrainConfig, NetConfig

Log = Callable[[str], None]
CONFIG_FILE = "grounding-config.json"
OWN_FLAGS = {"iterations": "--iters", "batch_size": "--batch", "seed": "--seed"}  # GroundingTrainConfig fields


class GroundingTrainRunConfig(DemoRunConfig):
    """The whole configuration of one grounding training run (saved as ``RUN/grounding-config.json``)."""

    demos: int = Field(default=20, ge=1, le=MAX_DEMOS)
    iterations: int = Field(default=3000, ge=1, le=MAX_ITERATIONS)
    batch_size: int = Field(default=8, ge=1, le=MAX_BATCH)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)
    device: str = "cpu"
    resume: bool = False
    # NetConfig fields set over the defaults (``--net FIELD=VALUE``)
    net: dict[str, Any] = Field(default_factory=dict)
    # GroundingTrainConfig fields set over the defaults (``--training FIELD=VALUE``), bar those with their own flag
    training: dict[str, Any] = Field(default_factory=dict)
    init: Path | None = None  # a learned-grounding checkpoint to start from (``--init``)

    @field_validator("net")
    @classmethod
    def _net_settings(cls, value: dict[str, Any]) -> dict[str, Any]:
        from progport.backends.grounding.learned.config import NetConfig

        NetConfig(**value)  # a bad setting is a ConfigError naming it
        return value

    @field_validator("training")
    @classmethod
    def _training_settings(cls, value: dict[str, Any]) -> dict[str, Any]:
        from progport.backends.grounding.learned.config import GroundingTrainConfig

        flagged = sorted(set(value) & set(OWN_FLAGS))
        if flagged:
            raise ValueError(
                f"set {', '.join(OWN_FLAGS[f] for f in flagged)} with its own flag, not --training"
            )
        GroundingTrainConfig(**value)
        return value

    @model_validator(mode="after")
    def _fits_in_memory(self) -> GroundingTrainRunConfig:
        train = self.train_config()
        needed = self.net_config().training_bytes(train.batch_size, train.concepts_per_image)
        budget, holder = training_budget(self.device)
        check_memory(needed, f"training this network at --batch {train.batch_size}", budget, holder)
        return self

    def train_config(self) -> GroundingTrainConfig:
        """The optimisation of this run: its flags and ``--training`` settings over the defaults."""
        from progport.backends.grounding.learned.config import GroundingTrainConfig

        return GroundingTrainConfig(
            iterations=self.iterations, batch_size=self.batch_size, seed=self.seed, **self.training
        )

    def net_config(self) -> NetConfig:
        """The network of this run: the defaults with its ``--net`` settings."""
        from progport.backends.grounding.learned.config import NetConfig

        return NetConfig(**self.net)


def check_grounding_run_folder(config: GroundingTrainRunConfig) -> None:
    """Refuse, before any work, a new run into a folder that holds one, a resume of nothing, a resume
    with other ``--net``, ``--training`` or ``--init`` than the run's, or an ``--init`` of another network."""
    from progport.backends import sealed
    from progport.backends.grounding.learned.checkpoint import FORMAT
    from progport.backends.grounding.learned.trainer import STATE_FILE

    state = config.out / STATE_FILE
    form = sealed.file_format(state) if state.is_file() else FORMAT
    if form not in (FORMAT, None):  # a clip pretrain run (the same file name); None: the reader names it
        raise ConfigError(f"--out {config.out} holds another kind of run ({state.name} is {form}); choose another --out")
    check_state_file(state, config.resume, "a grounding run")
    from progport.pipeline.demos_import import imported

    if imported(config.data_dir) is not None:
        raise ConfigError(
            f"--data {config.data_dir} holds imported demonstrations, which have no simulator masks to learn "
            "a grounding from; train the action modules on them (`progport train --grounding learned`)"
        )
    if config.init is not None:
        from progport.backends.grounding.learned.checkpoint import load_start

        load_start(config.init, config.net_config())
    saved_file = config.out / CONFIG_FILE
    if config.resume and saved_file.is_file():
        _check_same_settings(config, saved_file)
    if config.resume:  # then a resume below the iterations done, refused before the samples are built
        done = sealed.read_header(state, FORMAT, "training-state").get("iteration")
        if isinstance(done, int) and done > config.iterations:
            raise ConfigError(
                f"--resume: {config.out} has done {done} iterations, more than --iters "
                f"{config.iterations} (give --iters {done} or more)"
            )


def _check_same_settings(config: GroundingTrainRunConfig, saved_file: Path) -> None:
    """Refuse a resume whose ``--net``, ``--training`` or ``--init`` differ from the saved run's."""
    from progport.io import jsonfile

    try:
        saved = jsonfile.loads(saved_file.read_text(), str(saved_file))
        previous = {"--net": saved.get("net", {}), "--training": saved.get("training", {}),
                    "--init": saved.get("init")}  # fmt: skip
    except (OSError, ValueError, AttributeError) as err:
        raise DataError(f"{saved_file}: not a readable grounding run configuration ({err})") from err
    now = {"--net": config.net, "--training": config.training,
           "--init": None if config.init is None else str(config.init)}  # fmt: skip
    for flag, value in now.items():
        if previous[flag] != value:
            raise ConfigError(
                f"cannot resume {config.out}: the run was trained with other {flag} "
                f"({previous[flag]!r} -> {value!r})"
            )


def demo_observations(folders: list[Path], n: int) -> Iterator[Any]:
    """(Observation, Privileged) of every step of the first ``n`` episodes of each folder."""
    from progport.pipeline.training.demos_source import demo_steps

    for folder in folders:
        for step in demo_steps(folder, n):
            yield step.obs, step.privileged


def grounding_train_run(config: GroundingTrainRunConfig, log: Log, progress: bool = True) -> dict[str, Any]:
    """Generate missing demos, build the concept-mask samples, train, and return the run summary.

    The run folder is locked throughout (``progport.io.lock``): a second run on it fails at once.
    """
    from progport.io.lock import folder_lock

    check_grounding_run_folder(config)  # before the lock makes the folder
    with folder_lock(config.out, "grounding train"):
        return _train_locked(config, log, progress)


def _train_locked(config: GroundingTrainRunConfig, log: Log, progress: bool) -> dict[str, Any]:
    """``grounding_train_run`` under the run folder's lock."""
    from progport.backends.grounding.learned.samples import SampleSet, make_sample
    from progport.backends.grounding.learned.trainer import GroundingTrainer
    from progport.backends.text.concepts import prompt_embeddings
    from progport.backends.text.minilm import MiniLMEncoder
    from progport.io.atomic import atomic_write_text
    from progport.pipeline.training.demos_source import demo_provenance
    from progport.pipeline.training.run import ensure_all_demos

    check_grounding_run_folder(config)  # again, under the lock
    net = config.net_config()
    started = time.perf_counter()
    folders = ensure_all_demos(config, log)
    samples = SampleSet.build(make_sample(obs, privileged, net.input_scale, net.output_scale)
                              for obs, privileged in demo_observations(folders, config.demos))  # fmt: skip
    log(f"samples: {len(samples)} observations, {len(samples.vocabulary)} concepts, in "
        f"{time.perf_counter() - started:.0f} s")  # fmt: skip
    encoder = MiniLMEncoder.load(config.device)
    train = config.train_config()
    metadata = {"tasks": list(config.tasks), "demos": config.demos, "observations": len(samples)}
    metadata["trained_on"] = demo_provenance(list(config.tasks), folders, config.demos)  # split, seeds
    config.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(config.out / CONFIG_FILE, config.model_dump_json(indent=2) + "\n")
    trainer = GroundingTrainer(
        samples,
        lambda words: prompt_embeddings(encoder.encode, words, net.templates),
        net,
        train,
        config.out,
        device=config.device,
        metadata=metadata,
        progress=progress,
        init=config.init,
    )
    if config.resume:
        trainer.resume()
    result = trainer.run()
    return {"run": str(config.out), "tasks": list(config.tasks), "demos": config.demos,
            "observations": len(samples), "concepts": len(samples.vocabulary), "iterations": result.iterations,
            "train_seconds": round(result.elapsed_s, 1), "last_loss": result.last_loss,
            "model": str(result.model_path)}  # fmt: skip
