"""``progport heightmap`` (issue 30, item 2): a task scene rendered from CLIPort's three oblique cameras,
written as a real robot's files, fuses into the benchmark's own heightmap, which ``progport act`` reads;
bad inputs are refused before any work with one line naming the file and the field."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from cli_checks import refused
from PIL import Image

from progport.cli import main
from progport.core.records import Observation

Views = tuple[list[str], Observation]


@pytest.fixture(scope="module")
def views(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Views]:
    """The flags of a rendered scene's three views, and the benchmark's observation of that scene."""
    from progport.tasks.env import TabletopEnv
    from progport.testing.camera_views import oblique_views, write_views

    root = tmp_path_factory.mktemp("views")
    env = TabletopEnv("put-blocks-in-bowls", renderer="cliport", cache_dir=str(root / "cache"))
    env.reset(seed=5)
    assert env.observation is not None
    args = write_views(oblique_views(env.world.client, env.renderer.lighting), root / "cams")
    yield args, env.observation
    env.close()


def test_the_command_writes_the_benchmarks_heightmap_which_act_reads(views: Views, tmp_path: Path) -> None:
    from progport.commands.act import load_heightmap_observation

    args, benchmark = views
    out = tmp_path / "hm"
    done = subprocess.run(
        [sys.executable, "-m", "progport.cli", "heightmap", *args, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary == json.loads((out / "heightmap.json").read_text())
    assert summary["shape"] == [320, 160] and summary["views"] == 3 and summary["coverage"] > 0.97
    assert Path(summary["rgb"]) == out / "rgb.png" and Path(summary["depth"]) == out / "depth.npy"
    height = np.load(out / "depth.npy")
    assert height.dtype == np.float32 and height.tobytes() == benchmark.height.tobytes()
    assert np.asarray(Image.open(out / "rgb.png")).tobytes() == benchmark.rgb.tobytes()
    obs, _ = load_heightmap_observation(out / "rgb.png", out / "depth.npy", None, "pack the red block")
    assert obs.height.tobytes() == benchmark.height.tobytes()
    assert sorted(p.name for p in out.iterdir()) == [
        ".progport.lock",
        "depth.npy",
        "heightmap.json",
        "rgb.png",
    ]


def test_bounds_and_pixel_size_change_the_grid(
    views: Views, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args, _ = views
    out = tmp_path / "hm"
    with pytest.raises(SystemExit) as ended:
        main(
            [
                "heightmap",
                *args,
                "--out",
                str(out),
                "--bounds",
                "0.25,0.75,-0.25,0.25,0,0.28",
                "--pixel-size",
                "0.005",
            ]
        )
    assert ended.value.code == 0, capsys.readouterr().err
    assert np.load(out / "depth.npy").shape == (100, 100)


def _one_view(args: list[str]) -> dict[str, str]:
    return dict(zip(args[0:8:2], args[1:8:2], strict=True))


def _flags(view: dict[str, str]) -> list[str]:
    return [item for flag, path in view.items() for item in (flag, path)]


def test_bad_camera_files_are_refused_naming_the_file_and_the_field(
    views: Views, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    view = _one_view(views[0])
    camera = json.loads(Path(view["--intrinsics"]).read_text())
    out = tmp_path / "out"

    def with_camera(flag: str, fields: object, *needles: str) -> None:
        path = tmp_path / "camera.json"
        path.write_text(json.dumps(fields))
        refused(
            capsys, ["heightmap", *_flags({**view, flag: str(path)}), "--out", str(out)], str(path), *needles
        )

    with_camera("--intrinsics", {k: v for k, v in camera.items() if k != "fy"}, "'fy' missing")
    with_camera("--intrinsics", {**camera, "fx": "450"}, "'fx' must be a finite number")
    with_camera("--intrinsics", {**camera, "fx": -1}, "'fx' must be a positive focal length")
    with_camera("--intrinsics", {"K": [[1, 0], [0, 1]]}, "'K'", "3 rows of 3")
    with_camera("--extrinsics", {"fx": 1}, "'camera_to_world' missing")
    with_camera("--extrinsics", {"camera_to_world": camera["camera_to_world"][:3]}, "4 rows of 4")
    scaled = (np.asarray(camera["camera_to_world"]) * [[1000], [1000], [1000], [1]]).tolist()  # mm rotation
    with_camera("--extrinsics", {"camera_to_world": scaled}, "not a rotation")
    with_camera("--extrinsics", [1, 2], "a JSON object")
    (tmp_path / "camera.json").write_text("{fx: 1")
    refused(capsys, ["heightmap", *_flags({**view, "--extrinsics": str(tmp_path / "camera.json")}), "--out", str(out)],
            "not valid JSON")  # fmt: skip
    assert not out.exists()  # refused before any work: nothing written, no folder made


def test_bad_images_counts_and_options_are_refused(
    views: Views, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    view = _one_view(views[0])
    out = ["--out", str(tmp_path / "out")]
    small = tmp_path / "small.png"
    Image.new("RGB", (64, 48)).save(small)
    refused(
        capsys, ["heightmap", *_flags({**view, "--rgb": str(small)}), *out], str(small), "64x48", "same size"
    )
    mm = tmp_path / "mm.npy"
    np.save(mm, (np.load(view["--depth"]) * 1000).astype(np.uint16))
    refused(
        capsys, ["heightmap", *_flags({**view, "--depth": str(mm)}), *out], str(mm), "--depth-scale 0.001"
    )
    main_args = ["heightmap", *_flags({**view, "--depth": str(mm)}), *out, "--depth-scale", "0.001"]
    with pytest.raises(SystemExit) as ended:  # millimetres with their scale: accepted
        main(main_args)
    assert ended.value.code == 0, capsys.readouterr().err
    capsys.readouterr()
    refused(
        capsys, ["heightmap", *_flags(view), "--depth", view["--depth"], *out], "--depth given 2 times for 1"
    )
    refused(capsys, ["heightmap", *_flags(view), *out, "--bounds", "1,2,3"], "--bounds", "six numbers")
    refused(capsys, ["heightmap", *_flags(view), *out, "--bounds", "0.75,0.25,-0.5,0.5,0,0.3"], "min < max")
    refused(capsys, ["heightmap", *_flags(view), *out, "--pixel-size", "0"], "--pixel-size", "positive")
    refused(
        capsys,
        ["heightmap", *_flags({**view, "--rgb": str(tmp_path / "none.png")}), *out],
        "--rgb",
        "no such file",
    )


def test_one_intrinsics_file_serves_every_view_and_a_held_folder_is_refused(
    views: Views, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from progport.io.lock import folder_lock

    args, benchmark = views
    shared = args[args.index("--intrinsics") + 1]  # all three cameras share CLIPort's intrinsics
    flags = [
        a for i, a in enumerate(args) if a != "--intrinsics" and (i == 0 or args[i - 1] != "--intrinsics")
    ]
    out = tmp_path / "hm"
    with folder_lock(out, "train"):
        # this process holds it (re-entrant here), so check the message from another process
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "progport.cli",
                "heightmap",
                *flags,
                "--intrinsics",
                shared,
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    assert done.returncode == 2 and done.stderr.startswith("error: ") and "train" in done.stderr, done.stderr
    assert not (out / "depth.npy").exists()
    with pytest.raises(SystemExit) as ended:
        main(["heightmap", *flags, "--intrinsics", shared, "--out", str(out)])
    assert ended.value.code == 0, capsys.readouterr().err
    assert np.load(out / "depth.npy").tobytes() == benchmark.height.tobytes()
