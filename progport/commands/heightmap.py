"""``progport heightmap``: calibrated RGB-D views -> the benchmark's heightmap (``progport act``'s input).

Each view is ``--rgb``, ``--depth``, ``--intrinsics`` and ``--extrinsics`` (repeat all four per view,
in the same order; one ``--intrinsics`` may serve every view). Writes OUT/rgb.png, OUT/depth.npy and
OUT/heightmap.json, and prints that summary as one JSON line. docs/real-robot.md, "Camera to heightmap".
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from progport.errors import ConfigError

BOUNDS_HELP = "Workspace bounds in metres: X0,X1,Y0,Y1,Z0,Z1 (default 0.25,0.75,-0.5,0.5,0,0.28)."


def register(app: typer.Typer) -> None:
    """Add ``progport heightmap`` to the app."""

    @app.command("heightmap")
    def heightmap(
        rgb: Annotated[
            list[Path], typer.Option("--rgb", help="A view's colour image (PNG); repeat per view.")
        ],
        depth: Annotated[
            list[Path], typer.Option("--depth", help="A view's depth (.npy, metres along the optical axis).")
        ],
        intrinsics: Annotated[
            list[Path], typer.Option("--intrinsics", help='Camera JSON with "fx","fy","cx","cy" (pixels).')
        ],
        extrinsics: Annotated[
            list[Path],
            typer.Option("--extrinsics", help='Camera JSON with "camera_to_world" (4x4 row-major, metres).'),
        ],
        out: Annotated[
            Path, typer.Option("--out", help="Output folder (rgb.png, depth.npy, heightmap.json).")
        ],
        bounds: Annotated[str | None, typer.Option("--bounds", help=BOUNDS_HELP)] = None,
        pixel_size: Annotated[
            float, typer.Option("--pixel-size", help="Grid cell size in metres (default 0.003125).")
        ] = 0.003125,
        depth_scale: Annotated[
            float, typer.Option("--depth-scale", help="Metres per depth unit (0.001 for millimetres).")
        ] = 1.0,
    ) -> None:
        """Fuse calibrated RGB-D views into the top-down colour map and heightmap `progport act` reads."""
        from progport.commands._options import check_input_file, check_output_folder
        from progport.io.jsonfile import dumps
        from progport.pipeline.heightmap import HeightmapJob, read_views, write_heightmap

        inputs = {"--rgb": rgb, "--depth": depth, "--intrinsics": intrinsics, "--extrinsics": extrinsics}
        for flag, paths in inputs.items():
            for path in paths:
                check_input_file(path, flag)
        check_output_folder(out, "--out")
        extra = {} if bounds is None else {"bounds": parse_bounds(bounds)}
        job = HeightmapJob(
            rgb=tuple(rgb),
            depth=tuple(depth),
            intrinsics=tuple(intrinsics),
            extrinsics=tuple(extrinsics),
            out=out,
            pixel_size=pixel_size,
            depth_scale=depth_scale,
            **extra,
        )
        views = read_views(job)
        typer.echo(dumps(write_heightmap(job, views)))


def parse_bounds(text: str) -> tuple[tuple[float, float], ...]:
    """``X0,X1,Y0,Y1,Z0,Z1`` as ((x0, x1), (y0, y1), (z0, z1)); ConfigError naming --bounds otherwise."""
    parts = [part.strip() for part in text.split(",")]
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) != 6:
        raise ConfigError(f"--bounds {text!r}: expected six numbers X0,X1,Y0,Y1,Z0,Z1 in metres")
    return tuple((values[i], values[i + 1]) for i in (0, 2, 4))
