"""Loss-curve pictures of the training runs (PNG bytes; written beside the run's checkpoints).

Drawn on a figure of their own (no pyplot, no global matplotlib state), so training runs in
threads or workers side by side can draw theirs.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np


def transporter_loss_png(history: list[dict[str, float]]) -> bytes:
    """PNG of total, pick and place loss against iteration (the rows of a Transporter ``metrics.csv``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6, 3.5), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    x = [row["iteration"] for row in history]
    for key, label in (("loss", "total"), ("pick_loss", "pick"), ("place_loss", "place")):
        axes.plot(x, [row[key] for row in history], label=label, linewidth=1.2)
    axes.set_xlabel("iteration")
    axes.set_ylabel("cross-entropy")
    axes.set_yscale("log")
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def grounding_loss_png(losses: Sequence[float], every: int = 25) -> bytes:
    """PNG of a grounding's training loss (running mean over ``every`` steps) against iteration."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    values = np.asarray(losses, dtype=np.float64)
    n = len(values) // every
    means = values[: n * every].reshape(n, every).mean(axis=1) if n else values
    steps = (np.arange(len(means)) + 1) * (every if n else 1)
    figure = Figure(figsize=(6, 3.5), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    axes.plot(steps, means, linewidth=1.2)
    axes.set_xlabel("iteration")
    axes.set_ylabel("BCE + Dice")
    axes.set_yscale("log")
    axes.grid(True, alpha=0.3)
    axes.set_title("learned grounding: training loss")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
