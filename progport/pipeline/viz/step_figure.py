"""One PNG per executed step: the top-down scene, the program, every module's mask, pick and place.

Images are shown transposed (x down, y right) so they look as seen from across the table, like the
paper's Figure 4 and appendix figures.
"""

from __future__ import annotations

import io
import math
import textwrap
from pathlib import Path

import numpy as np

from progport.backends.action.base import ActionResult
from progport.core import workspace
from progport.core.records import Observation
from progport.dsl.interpreter import Trace
from progport.dsl.objects import ObjectSet
from progport.dsl.printer import format_program
from progport.io.atomic import atomic_write_bytes

MAX_MASK_PANELS = 11


def _view(image: np.ndarray) -> np.ndarray:
    """Heightmap (rows y, cols x) -> display (rows x, cols y)."""
    return np.swapaxes(image, 0, 1)


def _marker(pose_x: float, pose_y: float) -> tuple[float, float]:
    """Display coordinates (col, row) of a world point."""
    u, v = workspace.xy_to_pix(pose_x, pose_y)
    return float(u), float(v)


def _module_masks(trace: Trace) -> list[tuple[str, np.ndarray]]:
    """(label, mask) of every Object-valued module call, innermost first, duplicates removed."""
    panels: list[tuple[str, np.ndarray]] = []
    seen: set[str] = set()
    for entry in trace:
        if isinstance(entry.value, ObjectSet) and entry.node.op != "scene":
            label = format_program(entry.node)
            if label not in seen:
                seen.add(label)
                panels.append((label, entry.value.mask))
    return panels[-MAX_MASK_PANELS:]


def step_figure_png(
    obs: Observation,
    program_text: str,
    trace: Trace | None,
    result: ActionResult | None,
    title: str = "",
) -> bytes:
    """Render the step picture and return PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masks = _module_masks(trace) if trace is not None else []
    panels = 1 + len(masks) + (2 if result is not None else 0)
    cols = min(4, panels)
    rows = math.ceil(panels / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.6 * rows + 0.9), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat:
        ax.axis("off")
    rgb = _view(obs.rgb)
    flat[0].imshow(rgb)
    flat[0].set_title("scene", fontsize=8)
    if result is not None:
        flat[0].plot(
            *_marker(result.action.pose0.x, result.action.pose0.y), "o", mfc="none", mec="lime", ms=10,
            label="pick (push: start)",
        )  # fmt: skip
        flat[0].plot(
            *_marker(result.action.pose1.x, result.action.pose1.y), "x", color="red", ms=10, mew=2,
            label="place (push: end)",
        )  # fmt: skip
        flat[0].legend(loc="lower left", fontsize=6, framealpha=0.8)
    for ax, (label, mask) in zip(flat[1:], masks, strict=False):
        ax.imshow(rgb, alpha=0.35)
        shown = ax.imshow(_view(mask), cmap="magma", alpha=0.75, vmin=0.0, vmax=1.0)
        fig.colorbar(shown, ax=ax, fraction=0.046, pad=0.02).ax.tick_params(labelsize=5)
        peak = float(mask.max()) if mask.size else 0.0
        ax.set_title("\n".join([*textwrap.wrap(label, 48)[:3], f"peak {peak:.2f}"]), fontsize=6)
    if result is not None:
        place = result.place_scores.max(axis=0) if result.place_scores.ndim == 3 else result.place_scores
        for ax, scores, name, pose, style in (
            (flat[1 + len(masks)], result.pick_scores, "pick", result.action.pose0, "o"),
            (flat[2 + len(masks)], place, "place", result.action.pose1, "x"),
        ):
            shown = ax.imshow(_view(scores), cmap="viridis")
            fig.colorbar(shown, ax=ax, fraction=0.046, pad=0.02).ax.tick_params(labelsize=5)
            ax.plot(*_marker(pose.x, pose.y), style, color="red", ms=10, mew=2, mfc="none", label=f"chosen {name}")
            ax.legend(loc="lower left", fontsize=6, framealpha=0.8)
            ax.set_title(
                f"{name} scores ({pose.x:.3f}, {pose.y:.3f}, {math.degrees(pose.yaw):.0f} deg)", fontsize=7
            )
    width = min(150, 55 * cols)  # characters per title line that fit the figure's width
    header = [part for line in (title or obs.instruction).splitlines() for part in textwrap.wrap(line, width)]
    fig.suptitle("\n".join([*header, *textwrap.wrap(program_text, width)]), fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    return buffer.getvalue()


def write_step_figure(
    path: Path,
    obs: Observation,
    program_text: str,
    trace: Trace | None,
    result: ActionResult | None,
    title: str = "",
) -> None:
    """Render the step picture (see ``step_figure_png``) and write it atomically."""
    atomic_write_bytes(path, step_figure_png(obs, program_text, trace, result, title))
