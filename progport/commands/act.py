"""``progport act``: one action on a top-down RGB-D heightmap read from files (the real-robot entry point)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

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
            None, "--segm", help="Optional object-id map (.npy, int) for scene()."
        ),
        grounding: str = typer.Option(
            "maskclip", "--grounding", help="Grounding backend (maskclip for real images)."
        ),
        action: str = typer.Option("heuristic", "--action", help="Action backend: heuristic, transporter."),
        checkpoint: Path | None = typer.Option(
            None, "--checkpoint", help="Transporter run folder or checkpoint."
        ),
        clip_checkpoint: Path | None = typer.Option(
            None, "--clip-checkpoint", help="CLIP weights for maskclip."
        ),
        device: str = typer.Option("cpu", "--device", help="Torch device: cpu, cuda."),
        viz: Path | None = typer.Option(None, "--viz", help="Write the step picture to this PNG."),
        lexicon: Path | None = typer.Option(
            None, "--lexicon", help="Lexicon file (default: the shipped one)."
        ),
    ) -> None:
        """Parse the instruction, ground it on the given heightmap and print the chosen action as JSON."""
        from progport.backends.action.base import create_action
        from progport.backends.grounding.base import create_grounding
        from progport.ccg import Parser, load_lexicon
        from progport.dsl.executor import Plan, ProgramExecutor
        from progport.dsl.printer import format_program

        obs = load_heightmap_observation(rgb, depth, segm, instruction)
        parsed = Parser(load_lexicon(lexicon)).parse(instruction)
        if parsed.program is None:
            error = parsed.failure.to_json() if parsed.failure else {"message": "no reading"}
            typer.echo(json.dumps({"instruction": instruction, "ok": False, "error": error}))
            raise typer.Exit(1)
        executor = ProgramExecutor(
            create_grounding(grounding, device=device, clip_checkpoint=clip_checkpoint),
            create_action(action, device=device, checkpoint=checkpoint),
        )
        execution = executor.execute(parsed.program, obs)
        assert isinstance(execution.value, Plan)
        result = executor.act(execution.value, obs)
        if viz is not None:
            from progport.viz.step_figure import write_step_figure

            write_step_figure(viz, obs, format_program(parsed.program), execution.trace, result)
        typer.echo(json.dumps(action_json(instruction, parsed.program_text or "", parsed, result)))


def action_json(instruction: str, program_text: str, parsed: Any, result: Any) -> dict[str, Any]:
    """The JSON record of one chosen action."""
    from progport.tasks import workspace

    poses = {}
    for key, pose in (("pose0", result.action.pose0), ("pose1", result.action.pose1)):
        u, v = workspace.xy_to_pix(pose.x, pose.y)
        poses[key] = {"x": pose.x, "y": pose.y, "yaw": pose.yaw, "pixel": [int(u), int(v)]}
    return {
        "instruction": instruction,
        "ok": True,
        "program_text": program_text,
        "novel_words": [w.word for w in parsed.novel_words],
        "primitive": result.action.primitive,
        **poses,
    }


def load_heightmap_observation(rgb: Path, depth: Path, segm: Path | None, instruction: str) -> Any:
    """Read an RGB image and a height array into an ``Observation`` on the 320x160 workspace grid."""
    import numpy as np
    from PIL import Image, UnidentifiedImageError

    from progport.tasks import workspace
    from progport.tasks.records import Observation

    shape = (workspace.HEIGHT, workspace.WIDTH)
    try:
        image = np.asarray(Image.open(rgb).convert("RGB"), dtype=np.uint8)
    except (OSError, UnidentifiedImageError) as err:
        raise DataError(f"{rgb}: cannot read the RGB image ({err})") from None
    heights = _load_npy(depth, "depth")
    ids = _load_npy(segm, "segm").astype(np.int32) if segm is not None else np.zeros(shape, np.int32)
    for name, array in (("--rgb", image[..., 0]), ("--depth", heights), ("--segm", ids)):
        if array.shape != shape:
            raise DataError(
                f"{name} has shape {array.shape[:2]}; a heightmap must be {shape} (rows along y, columns along x, "
                f"{workspace.PIXEL_SIZE * 1000:g} mm pixels over the workspace)"
            )
    return Observation(image, heights.astype(np.float32), ids, instruction)


def _load_npy(path: Path, what: str) -> Any:
    import numpy as np

    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise DataError(f"{path}: cannot read the {what} array ({err})") from None
