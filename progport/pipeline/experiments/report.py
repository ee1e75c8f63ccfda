"""An experiment's results: ``results.json`` (every row), ``results.md`` (the paper's layout) and ``results.png``.

``results.md`` has one row per (method, setting, grounding) and one column per (task, demos), each
cell "ours (paper)"; the rows this machine cannot fill are listed with the reason, never guessed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from progport.io import jsonfile
from progport.io.atomic import atomic_open, atomic_write_text
from progport.pipeline.evaluation.stats import Z95
from progport.pipeline.experiments.config import ExperimentConfig
from progport.pipeline.experiments.paper import paper_numbers
from progport.pipeline.experiments.plan import Unavailable
from progport.pipeline.experiments.tables import TableSpec

FORMAT = "progport-experiment-results"
LABELS = {"progport": "progport", "cliport": "cliport-minilm", "cliport-clip": "cliport-clip"}  # row names
# the paper's name of each row method, and of the grounding behind each of its numbers
PAPER_METHODS = {"progport": "ProgramPort", "cliport": "CLIPort", "cliport-clip": "CLIPort"}
SUPERVISIONS = {"maskclip": "MaskCLIP", "gt": "GT", "clip": "CLIP"}
STANDIN_NOTE = (
    "rows named stand-in ran on progport's builtin stand-in CLIP (--clip-checkpoint builtin, "
    "docs/vl-pretraining.md), a small model pretrained here on rendered scenes, not OpenAI's CLIP: they are "
    "not the paper's CLIP rows, which need real CLIP weights"
)


@dataclass(frozen=True)
class ResultRow:
    """One measured cell, with what it cost and the paper's number for the same cell (None: none)."""

    method: str
    setting: str
    demos: int
    grounding: str
    task: str
    score: float
    episodes: int
    trained_with: str
    trained_on: tuple[str, ...]
    profile: str
    iterations: int
    train_seconds: float
    eval_seconds: float
    model: str  # the model folder (relative to the experiment folder when inside it)
    paper: float | None
    paper_supervision: str | None  # the paper's grounding for that number: maskclip, gt or clip
    split: str = "test"  # the evaluation split and its first seed (episodes are 2 apart)
    first_seed: int | None = None
    stderr: float | None = None  # standard error of the score (None: under two episodes)
    ci95: tuple[float, float] | None = None  # mean +- 1.96 standard errors, clipped to [0, 100]
    failed: int = 0  # episodes that did not succeed
    stand_in: bool = False  # its CLIP is the shipped stand-in, not OpenAI's (method says so too; issue 31)
    # its model's training in thread-seconds, all processes (``train_cpu_seconds``); None: one thread
    train_thread_seconds: float | None = None


@dataclass(frozen=True)
class Cost:
    """What an experiment's rows cost: each model's training counted once (``models``), every cell's
    evaluation; CPU-hours are training thread-hours (each resumed stretch at its own torch threads) plus
    evaluation hours times the evaluation workers (each episode runs on one thread)."""

    models: int
    train_hours: float
    eval_hours: float
    cpu_hours: float

    @classmethod
    def of(cls, rows: Sequence[ResultRow], workers: int) -> Cost:
        trained = {r.model: r for r in rows}  # a model's rows share its training time
        train = sum(r.train_seconds for r in trained.values()) / 3600
        train_cpu = sum(
            r.train_seconds if r.train_thread_seconds is None else r.train_thread_seconds for r in trained.values()
        ) / 3600
        evaluate = sum(r.eval_seconds for r in rows) / 3600
        return cls(
            len(trained), round(train, 2), round(evaluate, 2), round(train_cpu + evaluate * workers, 2)
        )


def write_results(
    config: ExperimentConfig,
    spec: TableSpec,
    rows: Sequence[ResultRow],
    missing: Sequence[Unavailable],
    command: str,
) -> None:
    """Rewrite the three results files atomically from ``rows``."""
    out = config.out
    payload = {
        "format": FORMAT,
        "version": 1,
        "table": spec.name,
        "paper_table": spec.paper_table,
        "title": spec.title,
        "command": command,
        "config": config.model_dump(mode="json"),
        "rows": [asdict(r) | {"trained_on": list(r.trained_on), "ci95": _ci95(r)} for r in rows],
        "unavailable": [asdict(u) for u in missing],
        "cost": asdict(Cost.of(rows, config.workers)),
    }
    atomic_write_text(out / "results.json", jsonfile.dumps(payload, indent=1) + "\n")
    atomic_write_text(out / "results.md", markdown(config, spec, rows, missing, command))
    if rows:
        write_chart(out / "results.png", spec, rows)


def _ci95(row: ResultRow) -> list[float] | None:
    return None if row.ci95 is None else [round(row.ci95[0], 2), round(row.ci95[1], 2)]


def _half_width(row: ResultRow) -> str:
    """`` ± 9.7``: half the 95% interval (nothing without a standard error)."""
    return "" if row.stderr is None else f" ± {Z95 * row.stderr:.1f}"


def _series(row: ResultRow) -> tuple[str, str, str, str]:
    """A table row / chart series: method, setting, evaluated grounding and the grounding trained with
    (gt-ablation evaluates models trained with several groundings under gt)."""
    return (row.method, row.setting, row.grounding, row.trained_with)


def series_label(series: tuple[str, str, str, str]) -> str:
    method, setting, grounding, trained_with = series
    where = "" if grounding == "none" else f", {grounding}"
    trained = "" if trained_with in ("none", grounding) else f", trained with {trained_with}"
    return f"{LABELS.get(method, method)} ({setting}{where}{trained})"


def _paper_label(method: str, setting: str, rows: Sequence[ResultRow | None]) -> str:
    """The paper's series a chart series sits beside, e.g. "ProgramPort (single, MaskCLIP)"."""
    supervision = next((r.paper_supervision for r in rows if r is not None and r.paper_supervision), None)
    where = f", {SUPERVISIONS.get(supervision, supervision)}" if supervision else ""
    return f"{PAPER_METHODS.get(method, method)} ({setting}{where})"


def markdown(
    config: ExperimentConfig,
    spec: TableSpec,
    rows: Sequence[ResultRow],
    missing: Sequence[Unavailable],
    command: str,
) -> str:
    """The paper-layout table, the unavailable rows and the cost of every measured row."""
    numbers = paper_numbers()
    columns = [(task, demos) for task in config.tasks for demos in config.demos]
    header = ["Method", *(f"{task} ({demos})" for task, demos in columns), "Mean"]
    lines = [
        f"# {spec.paper_table}: {spec.title}",
        "",
        f"Command: `{command}`" if command else "",
        "",
        f"Each cell: ours, mean reward x100 over {config.episodes} {config.split} episodes "
        f"(seeds {_seed_text(config)}; ± half its 95% interval, 1.96 standard errors) "
        f"(profile {config.profile}), then the paper's number in parentheses ({spec.paper_table}; "
        f"progport rows beside the paper's ProgramPort with MaskCLIP{', or GT for gt rows' if spec.ablation else ''}, "
        "cliport-minilm and cliport-clip beside the paper's CLIPort with CLIP). Column headers: task (demos).",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    by_key = {(_series(r), r.task, r.demos): r for r in rows}
    for series in dict.fromkeys(_series(r) for r in rows):
        cells, ours = [], []
        for task, demos in columns:
            row = by_key.get((series, task, demos))
            if row is None:
                cells.append("-")
                continue
            ours.append(row.score)
            paper = f" ({row.paper:.1f})" if row.paper is not None else ""
            cells.append(f"{row.score:.1f}{_half_width(row)}{paper}")
        mean = f"{sum(ours) / len(ours):.1f}" if ours else "-"
        lines.append("| " + " | ".join([series_label(series), *cells, mean]) + " |")
    for gap in missing:
        supervision = "clip" if gap.method == "cliport" else "maskclip"
        cells = []
        for task, demos in columns:
            theirs = numbers.lookup(spec.name, gap.method, gap.setting, supervision, demos, task)
            cells.append("n/a" + (f" ({theirs:.1f})" if theirs is not None else ""))
        label = f"{gap.method} ({gap.setting}, {gap.grounding}): {gap.reason}"
        lines.append("| " + " | ".join([label, *cells, "-"]) + " |")
    lines += ["", "## Cost of each row", ""]
    lines += [
        "| Method | Setting | Grounding | # demos | Task | Trained on | Trained with | Iterations | Train s | Eval s | Episodes |",
        "|" + "---|" * 11,
    ]
    for r in rows:
        lines.append(
            f"| {LABELS.get(r.method, r.method)} | {r.setting} | {r.grounding} | {r.demos} | {r.task} | "
            f"{','.join(r.trained_on)} | {r.trained_with} | {r.iterations} | {r.train_seconds:.0f} | "
            f"{r.eval_seconds:.0f} | {r.episodes} |"
        )
    cost = Cost.of(rows, config.workers)
    lines += [
        "",
        f"Total: {cost.models} model(s) trained in {cost.train_hours:.2f} h, {len(rows)} cell(s) evaluated in "
        f"{cost.eval_hours:.2f} h ({config.workers} worker(s)): about {cost.cpu_hours:.2f} CPU-hours. A model "
        "reused from an earlier run counts with its own training time.",
    ]
    notes = [note for key, note in numbers.notes.items() if key in ("supervision", spec.name)]
    if any(r.stand_in for r in rows):
        notes.append(STANDIN_NOTE)
    lines += ["", *(f"Note: {note}." for note in notes), ""]
    return "\n".join(lines)


def _seed_text(config: ExperimentConfig) -> str:
    from progport.tasks.seeds import episode_seeds

    seeds = episode_seeds(config.split, config.episodes, config.first_seed)
    return f"{seeds[0]}-{seeds[-1]}, 2 apart" if len(seeds) > 1 else str(seeds[0])


def write_chart(path: Path, spec: TableSpec, rows: Sequence[ResultRow]) -> list[str]:
    """Grouped bars per task: each series' score (solid, with its 95% interval as an error bar) beside
    the paper's number (hatched); the legend names only the series drawn. Returns the legend's labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    tasks = list(dict.fromkeys(r.task for r in rows))
    series = list(dict.fromkeys((*_series(r), r.demos) for r in rows))
    by_key = {((*_series(r), r.demos), r.task): r for r in rows}
    width = 0.8 / (2 * len(series))
    x = np.arange(len(tasks))
    figure, axes = plt.subplots(figsize=(max(6.0, 1.6 * len(tasks) + 2), 5.2))
    colours = plt.get_cmap("tab10")
    for index, key in enumerate(series):
        method, setting, _grounding, _trained_with, demos = key
        ours = [by_key[(key, t)].score if (key, t) in by_key else np.nan for t in tasks]
        paper = [_paper_or_nan(by_key.get((key, t))) for t in tasks]
        errors = np.array([_error_bar(by_key.get((key, t))) for t in tasks]).T  # (2, tasks): below, above
        offset = (2 * index - len(series)) * width + width / 2
        label = f"{series_label(key[:4])}, {demos} demos (95% interval)"
        axes.bar(x + offset, ours, width, color=colours(index % 10), label=label)
        axes.errorbar(x + offset, ours, yerr=errors, fmt="none", ecolor="black", elinewidth=0.8, capsize=2)
        if not np.all(np.isnan(paper)):  # the legend lists only what is drawn
            axes.bar(
                x + offset + width,
                paper,
                width,
                color=colours(index % 10),
                alpha=0.35,
                hatch="//",
                label=f"paper: {_paper_label(method, setting, [by_key.get((key, t)) for t in tasks])}, {demos} demos",
            )
    axes.set_xticks(x, tasks, rotation=20, ha="right", fontsize=8)
    axes.set_ylabel("mean reward x100")
    axes.set_ylim(0, 105)
    axes.set_title(f"{spec.paper_table}: ours (solid) beside the paper (hatched)", fontsize=10)
    legend = axes.legend(fontsize=6, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.28), frameon=False)
    figure.tight_layout()
    with atomic_open(path) as handle:
        figure.savefig(handle, format="png", dpi=110, bbox_inches="tight")
    plt.close(figure)
    return [text.get_text() for text in legend.get_texts()]


def _error_bar(row: ResultRow | None) -> tuple[float, float]:
    """How far the 95% interval reaches below and above the score (0, 0 without one)."""
    if row is None or row.ci95 is None:
        return (0.0, 0.0)
    return (max(0.0, row.score - row.ci95[0]), max(0.0, row.ci95[1] - row.score))


def _paper_or_nan(row: ResultRow | None) -> float:
    return row.paper if row is not None and row.paper is not None else float("nan")
