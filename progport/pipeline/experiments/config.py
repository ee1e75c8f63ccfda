"""The one typed configuration of a ``progport experiment`` run (saved as ``DIR/experiment.json``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import Field

from progport.core.limits import MAX_BATCH, MAX_DEMOS, MAX_EPISODES, MAX_ITERATIONS, MAX_SEED, MAX_WORKERS
from progport.errors import ConfigError
from progport.pipeline.config import BackendSection, ParserSection, Sampling, Section

if TYPE_CHECKING:
    from progport.pipeline.experiments.tables import TableSpec

Method = Literal["progport", "cliport"]
Setting = Literal["single", "multi"]


class ExperimentConfig(Section):
    """A table, the configurations it compares (methods x settings x demos x groundings) and the budget."""

    table: str
    out: Path
    tasks: tuple[str, ...]  # evaluated tasks, a subset of the table's
    methods: tuple[Method, ...] = ("progport", "cliport")
    settings: tuple[Setting, ...] = ("single", "multi")
    demos: tuple[int, ...] = (100,)
    groundings: tuple[BackendSection, ...]  # progport's main groundings (train and evaluate with each)
    gt: BackendSection | None = None  # the ablation's ground-truth grounding (gt-ablation only)
    data: Path | None = None  # demonstrations folder (None: DIR/demos); tables may share one
    models: Path | None = None  # trained models (None: DIR/models); tables may share them too
    # evaluation episode logs (None: DIR/evals); tables that evaluate the same model with the same
    # grounding on the same seeds (zero-shot and gt-ablation) may share them, and play each episode once
    evals: Path | None = None
    clip_weights: bool = False  # --clip-checkpoint given: rows that need CLIP weights can be produced
    # the CLIP rows run on the shipped stand-in (--clip-checkpoint builtin, or maskclip without weights);
    # their method says so and the paper's CLIP rows stay unavailable (issue 31)
    clip_standin: bool = False
    clip_checkpoint: Path | None = None  # weights of the cliport-clip rows (None: $PROGPORT_CLIP_CHECKPOINT)
    parser: ParserSection = ParserSection()
    profile: str = "cpu-small"
    iterations: int | None = Field(default=None, ge=1, le=MAX_ITERATIONS)  # None: the profile's
    # final iterations of learning-rate decay (None: the profile's)
    cooldown: int | None = Field(default=None, ge=0, le=MAX_ITERATIONS)
    batch_size: int | None = Field(default=None, ge=1, le=MAX_BATCH)  # None: the profile's
    sampling: Sampling = "per-task"  # how multi-task trainings draw their tasks (part of a model's key)
    overrides: dict[str, Any] = Field(default_factory=dict)  # ``--model FIELD=VALUE`` of every training
    episodes: int = Field(default=100, ge=1, le=MAX_EPISODES)
    split: str = "test"  # evaluation split (val to select on, test to report; docs/benchmark.md)
    first_seed: int | None = Field(default=None, ge=0)  # first evaluation episode seed (None: the split's)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)
    device: str = "cpu"
    workers: int = Field(default=1, ge=1, le=MAX_WORKERS)

    @property
    def data_dir(self) -> Path:
        return self.data if self.data is not None else self.out / "demos"

    @property
    def models_dir(self) -> Path:
        return self.models if self.models is not None else self.out / "models"

    @property
    def evals_dir(self) -> Path:
        return self.evals if self.evals is not None else self.out / "evals"

    def check(self) -> TableSpec:
        """The table's spec, once the options are consistent with it (else one ConfigError line)."""
        from progport.pipeline.experiments.tables import TABLES

        spec = TABLES.get(self.table)
        for what, values in (
            ("--tasks", self.tasks),
            ("--methods", self.methods),
            ("--settings", self.settings),
            ("--demos", self.demos),
        ):
            if not values:
                raise ConfigError(f"{what} is empty")
            if len(set(values)) != len(values):
                raise ConfigError(f"{what} names something twice")
        outside = [t for t in self.tasks if t not in spec.eval_tasks]
        if outside:
            raise ConfigError(
                f"--tasks {','.join(outside)}: not in table {self.table} (its tasks: {','.join(spec.eval_tasks)})"
            )
        other = [m for m in self.methods if m not in spec.methods]
        if other:
            raise ConfigError(
                f"--methods {','.join(other)}: table {self.table} compares only {','.join(spec.methods)}"
            )
        if any(d < 1 for d in self.demos):
            raise ConfigError("--demos: every count must be at least 1")
        if any(d > MAX_DEMOS for d in self.demos):
            raise ConfigError(f"--demos: every count must be at most {MAX_DEMOS} (docs/limits.md)")
        names = [g.name for g in self.groundings]
        if "progport" in self.methods and not names:
            raise ConfigError("--grounding is empty: progport needs a grounding backend")
        if len(set(names)) != len(names):
            raise ConfigError("--grounding names a backend twice")
        if spec.ablation and ("gt" in names or self.gt is None):
            raise ConfigError(
                f"table {self.table} compares a main grounding with gt: --grounding must not be gt"
            )
        self._check_model()
        return spec

    def _check_model(self) -> None:
        """The ``--model`` settings over the profile's are valid and every training fits in memory."""
        from progport.backends.action.transporter.config import profile as get_profile
        from progport.pipeline.training.run import check_training_memory

        chosen = get_profile(self.profile)
        model = chosen.model.replace(**self.overrides)
        check_training_memory(model, self.batch_size or chosen.train.batch_size, self.device)
