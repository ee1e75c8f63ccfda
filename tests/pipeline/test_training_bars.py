"""An experiment's parallel trainings show bars moved from their ``metrics.csv`` (``TrainingBars``): the
last whole row counts, a torn or missing file counts as nothing done yet, and bars never move back."""

from __future__ import annotations

import time
from pathlib import Path

from progport.backends.action.transporter.metrics import METRICS_FILE, write_metrics
from progport.pipeline.experiments.training_bars import TrainingBars, iterations_done


def _row(iteration: int) -> dict[str, float]:
    return {
        "iteration": iteration,
        "loss": 1.0,
        "pick_loss": 0.5,
        "place_loss": 0.5,
        "lr": 1e-4,
        "elapsed_s": 1.0,
    }


def _metrics(folder: Path, *iterations: int, torn: str = "") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    write_metrics(folder / METRICS_FILE, [_row(i) for i in iterations])
    if torn:
        with (folder / METRICS_FILE).open("a") as handle:
            handle.write(torn)


def test_iterations_done_reads_the_last_whole_row(tmp_path: Path) -> None:
    assert iterations_done(tmp_path / "none") == 0  # not started
    _metrics(tmp_path / "a")
    assert iterations_done(tmp_path / "a") == 0  # the header only
    _metrics(tmp_path / "b", 10, 20, torn="3")  # a row being appended
    assert iterations_done(tmp_path / "b") == 20
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / METRICS_FILE).write_text("not,a,metrics,file\n")
    assert iterations_done(tmp_path / "c") == 0


class _Bars:
    """A stand-in for the CLI's rich bars: each label's total and how far it was advanced."""

    def __init__(self) -> None:
        self.totals: dict[str, int] = {}
        self.done: dict[str, int] = {}

    def __call__(self, label: str, total: int):  # type: ignore[no-untyped-def]
        self.totals[label], self.done[label] = total, 0

        def advance() -> None:
            self.done[label] += 1

        return advance


def test_bars_follow_each_training_and_stop_with_the_block(tmp_path: Path) -> None:
    bars = _Bars()
    first, second = tmp_path / "first", tmp_path / "second"
    _metrics(first, 10, 20)  # resumed: the bar starts where the run is
    with TrainingBars([("training first", first, 50), ("training second", second, 30)], bars, every=0.01):
        assert bars.done == {"training first": 20, "training second": 0}
        _metrics(second, 10)
        deadline = time.monotonic() + 10
        while bars.done["training second"] < 10 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert bars.done["training second"] == 10  # moved by the watcher thread
        _metrics(first, 10)  # a resume rewrote the file from its checkpoint: the bar stays
        _metrics(second, 10, 20, 30, 40)  # past the target (a cooldown row): held at the total
    assert bars.totals == {"training first": 50, "training second": 30}
    assert bars.done == {"training first": 20, "training second": 30}
