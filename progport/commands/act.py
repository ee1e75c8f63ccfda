"""``progport act``: one action on a top-down RGB-D heightmap read from files (the real-robot entry point).

Everything is checked before the model is built: the instruction (valid UTF-8, within the parser's
length limits: exit 2, as ``parse``), the image (rescaled by its bit depth: 16-bit grey divided by
257, float in [0, 1] or [0, 255], alpha dropped; other modes refused, ``progport.io.images``), and
the arrays, whose dtype and shape are read from the .npy header before their data. Heights are
metres within ``progport.core.workspace.MAX_HEIGHT_M`` of the table. A sentence that does not parse is a JSON record with
``"ok": false`` and exit 1; a word nothing in the scene matches (``"reason": "nothing-matches"``) or a
concept grounded below ``--min-confidence`` (``"reason": "abstained"``) is a JSON record with exit
``EXIT_NOT_ACTED`` (3), never 2, the code of bad input. ``--viz`` draws the picture in every case, with
every mask computed before a failing step. The policy is the public ``progport.Policy`` (``progport.pipeline.api``);
the printed record is ``progport.pipeline.outcome.act_outcome``'s, which ``POST /act`` of ``progport serve``
returns too (docs/real-robot.md, "The act JSON").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from progport.commands import _options as opt
from progport.errors import ConfigError, DataError
from progport.io import jsonfile

EXIT_NOT_ACTED = 3
"""Exit code of a decision not to act: nothing in the scene matches a word, or ``--min-confidence``
abstained (0 acted, 1 no parse, 2 bad input or a goal no action module carries out)."""


def register(app: typer.Typer) -> None:
    """Add ``progport act`` to the app."""

    @app.command("act")
    def act(
        instruction: str = typer.Argument(
            ..., help="The instruction, e.g. 'pack the red block in the brown box'."
        ),
        rgb: Path = typer.Option(
            ..., "--rgb", help="Top-down RGB heightmap image (320 rows along y x 160 cols)."
        ),
        depth: Path = typer.Option(
            ..., "--depth", help="Heights above the table in metres (within +-10), .npy of shape (320, 160)."
        ),
        segm: Path | None = typer.Option(
            None, "--segm", help="Optional object-id map (.npy, int): privileged groundings' scene()."
        ),
        grounding: str | None = opt.grounding_option("learned"),
        action: str = opt.action_option("heuristic"),
        checkpoint: Path | None = opt.checkpoint_option(),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        device: str = opt.device_option(),
        viz: Path | None = typer.Option(
            None, "--viz", help="Write the step picture to this PNG (also when it does not act)."
        ),
        lexicon: Path | None = opt.lexicon_option(),
        min_confidence: float | None = opt.min_confidence_option(),
    ) -> None:
        """Parse the instruction, ground it on the given heightmap and print the chosen action as JSON."""
        from progport.pipeline.api import Policy, checked_min_confidence
        from progport.pipeline.outcome import act_outcome

        instruction = checked_instruction(instruction)
        threshold = None if min_confidence is None else checked_min_confidence(min_confidence)
        if viz is not None:
            opt.check_output_file(viz, "--viz")
        _, config = opt.policy_config(
            "learned",
            grounding=grounding,
            action=action,
            device=device,
            checkpoint=checkpoint,
            clip_checkpoint=clip_checkpoint,
            grounding_checkpoint=grounding_checkpoint,
            grounding_options=grounding_option,
            lexicon=lexicon,
        )
        obs, privileged = load_heightmap_observation(rgb, depth, segm, instruction)
        policy = Policy.from_config(config)
        outcome = act_outcome(policy, obs, privileged, threshold)  # the record POST /act returns too
        _picture(viz, obs, outcome.program_text, outcome.trace, outcome.result, outcome.note)
        typer.echo(jsonfile.dumps(outcome.record))
        if outcome.kind != "acted":
            raise typer.Exit(1 if outcome.kind == "no-parse" else EXIT_NOT_ACTED)


def _picture(viz: Path | None, obs: Any, program_text: str, trace: Any, result: Any, note: str) -> None:
    """Write the step picture to ``viz`` (when given): the masks in ``trace``, the action if any, and
    ``note`` (why it did not act) under the instruction."""
    if viz is None:
        return
    from progport.pipeline.viz.step_figure import write_step_figure

    title = f"{obs.instruction}\n{note}" if note else ""
    write_step_figure(viz, obs, program_text, trace, result, title)


def checked_instruction(text: str) -> str:
    """The instruction, refused (exit 2, one line) when it is not valid UTF-8 or is over the parser's
    length limits: bad input, checked before any file is read or model built, as ``parse`` does."""
    from progport.ccg.parser import ParserConfig
    from progport.commands.parse import argument_text

    text = argument_text(text, "the instruction")
    problem = ParserConfig().length_problem(text)
    if problem is not None:
        raise ConfigError(f"the instruction: {problem}")
    return text


def load_heightmap_observation(
    rgb: Path, depth: Path, segm: Path | None, instruction: str
) -> tuple[Any, Any]:
    """Read an RGB image and a height array into an ``Observation`` on the 320x160 workspace grid, and an
    optional object-id map into a ``Privileged`` record (None without ``--segm``)."""
    import numpy as np

    from progport.core import workspace
    from progport.core.records import Observation, Privileged

    shape = (workspace.HEIGHT, workspace.WIDTH)
    image = _load_rgb(rgb, shape)
    heights = _load_npy(depth, "depth", shape, "fiu", "heights must be real numbers")
    if not np.isfinite(heights).all():
        bad = int((~np.isfinite(heights)).sum())
        raise DataError(f"--depth {depth}: {bad} heights are NaN or infinite; fill them before acting")
    _check_heights(depth, heights)
    obs = Observation(image, heights.astype(np.float32), instruction)
    if segm is None:
        return obs, None
    ids = _load_npy(segm, "segm", shape, "iu", "object ids must be integers")
    if ids.size and (int(ids.min()) < 0 or int(ids.max()) > np.iinfo(np.int32).max):
        raise DataError(
            f"--segm {segm}: object ids must lie in [0, {np.iinfo(np.int32).max}], found [{ids.min()}, {ids.max()}]"
        )
    return obs, Privileged(ids.astype(np.int32))


def _check_shape(flag: str, found: tuple[int, ...], shape: tuple[int, int]) -> None:
    from progport.core import workspace

    if tuple(found) != shape:
        raise DataError(
            f"{flag} has shape {found}; a heightmap must be {shape} (rows along y, columns along x, "
            f"{workspace.PIXEL_SIZE * 1000:g} mm pixels over the workspace)"
        )


def _load_rgb(path: Path, shape: tuple[int, int]) -> Any:
    """The image as (H, W, 3) uint8, rescaled by its bit depth (``progport.io.images``)."""
    from progport.io.images import read_rgb

    return read_rgb(path, shape, "--rgb")


def _check_heights(path: Path, heights: Any) -> None:
    """Refuse heights beyond ``MAX_HEIGHT_M`` (millimetres, or a sensor's no-data code, not metres)."""
    import numpy as np

    from progport.core.workspace import MAX_HEIGHT_M

    if heights.size == 0:
        return
    low, high = float(np.min(heights)), float(np.max(heights))
    if max(-low, high) > MAX_HEIGHT_M:
        raise DataError(
            f"--depth {path}: heights must be metres within +-{MAX_HEIGHT_M:g} m of the table, "
            f"found [{low:g}, {high:g}] (millimetres? divide by 1000)"
        )


def _load_npy(path: Path, what: str, shape: tuple[int, int], kinds: str, must: str) -> Any:
    """The array in ``path``, its dtype (kind among ``kinds``) and shape checked from the header
    (a memory map) before its data is read, so a huge or wrong file is refused without loading it."""
    import numpy as np

    from progport.io.arrays import map_npy

    array = map_npy(path, f"--{what} {path}", kinds, must)
    _check_shape(f"--{what}", array.shape, shape)
    try:
        return np.array(array)
    except (OSError, ValueError) as err:  # pragma: no cover - a file changed or unreadable mid-read
        raise DataError(f"--{what} {path}: cannot read the array ({err})") from None
