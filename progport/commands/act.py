"""``progport act``: one action on a top-down RGB-D heightmap read from files (the real-robot entry point)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from progport.commands import _options as opt
from progport.errors import DataError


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
            ..., "--depth", help="Heights above the table in metres, .npy of shape (320, 160)."
        ),
        segm: Path | None = typer.Option(
            None, "--segm", help="Optional object-id map (.npy, int): privileged groundings' scene()."
        ),
        grounding: str | None = opt.grounding_option("maskclip"),
        action: str = opt.action_option("heuristic"),
        checkpoint: Path | None = opt.checkpoint_option(),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        device: str = opt.device_option(),
        viz: Path | None = typer.Option(None, "--viz", help="Write the step picture to this PNG."),
        lexicon: Path | None = opt.lexicon_option(),
    ) -> None:
        """Parse the instruction, ground it on the given heightmap and print the chosen action as JSON."""
        from progport.pipeline.rollout.build import build_policy
        from progport.pipeline.rollout.policy import ParseFailure, ProgramPolicy

        if viz is not None:
            opt.check_output_file(viz, "--viz")
        grounding = opt.chosen_grounding(grounding, action, "maskclip")
        config = opt.run_config(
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
        policy = build_policy(config)
        if isinstance(policy, ProgramPolicy):
            parsed = policy.parses.parse(instruction)
            if parsed.program is None:
                error = parsed.failure.to_json() if parsed.failure else {"message": "no reading"}
                typer.echo(json.dumps({"instruction": instruction, "ok": False, "error": error}))
                raise typer.Exit(1)
        try:
            decision = policy.decide(obs, privileged)
        except ParseFailure as err:  # pragma: no cover - parsed above
            raise DataError(str(err)) from None
        if viz is not None:
            from progport.pipeline.viz.step_figure import write_step_figure

            write_step_figure(viz, obs, decision.program_text, decision.trace, decision.result)
        typer.echo(json.dumps(action_json(instruction, decision)))


def action_json(instruction: str, decision: Any) -> dict[str, Any]:
    """The JSON record of one chosen action (a sentence-reading backend has no program: empty text)."""
    from progport.core import workspace

    result = decision.result
    poses = {}
    for key, pose in (("pose0", result.action.pose0), ("pose1", result.action.pose1)):
        u, v = workspace.xy_to_pix(pose.x, pose.y)
        poses[key] = {"x": pose.x, "y": pose.y, "yaw": pose.yaw, "pixel": [int(u), int(v)]}
    return {
        "instruction": instruction,
        "ok": True,
        "program_text": decision.program_text,
        "novel_words": [w.word for w in decision.parsed.novel_words] if decision.parsed else [],
        "primitive": result.action.primitive,
        **poses,
    }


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
    heights = _load_npy(depth, "depth")
    if heights.dtype.kind not in "fiu" or heights.dtype.fields is not None:
        raise DataError(f"--depth {depth}: heights must be real numbers, not dtype {heights.dtype}")
    _check_shape("--depth", heights.shape, shape)
    if not np.isfinite(heights).all():
        bad = int((~np.isfinite(heights)).sum())
        raise DataError(f"--depth {depth}: {bad} heights are NaN or infinite; fill them before acting")
    obs = Observation(image, heights.astype(np.float32), instruction)
    if segm is None:
        return obs, None
    ids = _load_npy(segm, "segm")
    if ids.dtype.kind not in "iu" or ids.dtype.fields is not None:
        raise DataError(f"--segm {segm}: object ids must be integers, not dtype {ids.dtype}")
    _check_shape("--segm", ids.shape, shape)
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
    """The image as (H, W, 3) uint8; its size is checked from the header, before any pixel is decoded."""
    import numpy as np
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            width, height = image.size
            if (height, width) != shape:
                raise DataError(
                    f"--rgb {path}: image is {width}x{height} pixels; a heightmap image is "
                    f"{shape[1]}x{shape[0]} (width x height)"
                )
            return np.asarray(image.convert("RGB"), dtype=np.uint8)
    except (OSError, UnidentifiedImageError, Image.DecompressionBombError, ValueError) as err:
        raise DataError(f"--rgb {path}: cannot read the RGB image ({err})") from None


def _load_npy(path: Path, what: str) -> Any:
    import numpy as np

    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise DataError(f"--{what} {path}: cannot read the array ({err})") from None
    if not isinstance(array, np.ndarray):
        raise DataError(f"--{what} {path}: expected one .npy array, found an .npz archive")
    return array
