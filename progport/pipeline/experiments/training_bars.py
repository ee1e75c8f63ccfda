"""Progress bars for an experiment's trainings that run on other workers.

A worker reports a model only when its training is done, hours later; meanwhile each training appends
its iterations to its own ``metrics.csv`` in the models folder. ``TrainingBars`` reads those files
every few seconds on a thread of its own and moves one bar per training, so a long parallel experiment
shows where each model is. A training whose folder this machine cannot see (a Ray node's disk) keeps
its bar where it was; nothing it reads can stop a training.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from progport.backends.action.transporter.metrics import METRICS_FILE, read_metrics
from progport.errors import DataError

Bar = Callable[[str, int], Callable[[], None]]  # (label, total) -> advance-by-one
POLL_SECONDS = 5.0


def iterations_done(folder: Path) -> int:
    """The last iteration ``folder/metrics.csv`` records (0: none yet, or a file it cannot read)."""
    try:
        rows = read_metrics(folder / METRICS_FILE)
    except DataError:  # absent, or damaged: the training itself names that when it matters
        return 0
    return int(rows[-1]["iteration"]) if rows else 0


@dataclass
class _Shown:
    """One training's bar: its folder, its target iterations, how far the bar stands and how to move it."""

    folder: Path
    total: int
    shown: int
    advance: Callable[[], None]


class TrainingBars:
    """One bar per ``(label, folder, total iterations)``, moved from the trainings' ``metrics.csv`` while
    the ``with`` block runs (and once more when it ends)."""

    def __init__(
        self, trainings: Sequence[tuple[str, Path, int]], bar: Bar, every: float = POLL_SECONDS
    ) -> None:
        self._bars = [_Shown(folder, total, 0, bar(label, total)) for label, folder, total in trainings]
        self._every = every
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="training-bars", daemon=True)

    def __enter__(self) -> TrainingBars:
        self.poll()
        self._thread.start()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self._stop.set()
        self._thread.join()
        self.poll()

    def poll(self) -> None:
        """Move every bar up to its training's last recorded iteration (bars never move back)."""
        for shown in self._bars:
            done = min(iterations_done(shown.folder), shown.total)
            for _ in range(done - shown.shown):
                shown.advance()
            shown.shown = max(shown.shown, done)

    def _watch(self) -> None:
        while not self._stop.wait(self._every):
            self.poll()
