"""Bad input through the real CLI: one line naming the problem, exit 2, no traceback, nothing created."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import numpy as np
import pytest
from PIL import Image

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


def one_line_error(done: object, *needles: str) -> str:
    stderr = getattr(done, "stderr", "")
    assert getattr(done, "returncode", None) == 2, stderr
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a-file"
    path.write_text("not a folder")
    return path


def test_output_folders_that_are_files(progport: Runner, tmp_path: Path, a_file: Path) -> None:
    cache = tmp_path / "cache"
    cases = [
        ["demos", "packing-shapes", "--n", "1", "--out", str(a_file)],
        ["run", "packing-shapes", "--episodes", "1", "--viz", str(a_file)],
        ["train", "--tasks", "packing-shapes", "--out", str(a_file)],
        ["train", "--tasks", "packing-shapes", "--out", str(tmp_path / "run"), "--data", str(a_file / "x")],
        ["eval", str(tmp_path), "--out", str(a_file)],
        ["show", "packing-shapes", "--seed", "1", "--out", str(a_file / "x.png")],
    ]
    for args in cases:
        one_line_error(progport(*args, cache=cache), str(a_file))
    assert not (tmp_path / "run").exists()


def test_cache_that_is_a_file(progport: Runner, a_file: Path, tmp_path: Path) -> None:
    done = progport("show", "packing-shapes", "--seed", "1", "--out", str(tmp_path / "x.png"), cache=a_file)
    one_line_error(done, "$PROGPORT_CACHE", str(a_file))


@pytest.mark.parametrize("command", [["run", "packing-shapes"], ["show", "packing-shapes", "--out", "x.png"]])
def test_negative_seed(progport: Runner, command: list[str], tmp_path: Path) -> None:
    one_line_error(progport(*command, "--seed", "-1", cache=tmp_path), "--seed")


def test_bad_renderer_creates_nothing(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "data"
    done = progport(
        "demos", "packing-shapes", "--n", "1", "--out", str(out), "--renderer", "faithful", cache=tmp_path
    )
    one_line_error(done, "unknown renderer 'faithful'")
    assert not out.exists()
    assert "faithful" not in progport("run", "--help", cache=tmp_path).stdout


def test_flag_for_a_backend_without_that_option(progport: Runner, tmp_path: Path) -> None:
    done = progport("run", "packing-shapes", "--clip-checkpoint", str(tmp_path / "w.pt"), cache=tmp_path)
    one_line_error(done, "--clip-checkpoint does not apply to grounding backend 'oracle'")


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (
            ["--grounding", "maskclip", "--clip-checkpoint", "/no/clip.pt"],
            "--clip-checkpoint /no/clip.pt: no such file",
        ),
        (
            ["--action", "cliport-clip", "--clip-checkpoint", "/no/clip.pt"],
            "--clip-checkpoint /no/clip.pt: no such file",
        ),
        (
            ["--grounding", "learned", "--grounding-checkpoint", "/no/run"],
            "--grounding-checkpoint /no/run: no such file or run folder",
        ),
    ],
)
def test_train_names_a_missing_checkpoint_before_any_demo(
    progport: Runner, tmp_path: Path, flags: list[str], message: str
) -> None:
    run = tmp_path / "run"
    done = progport(
        "train", "--tasks", "packing-shapes", "--demos", "1", "--out", str(run), *flags, cache=tmp_path
    )
    one_line_error(done, message)
    assert not run.exists()  # before: the demos were made, then loading the weights failed


def test_existing_run_is_refused_before_any_work(progport: Runner, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.safetensors").write_bytes(b"x")
    done = progport("train", "--tasks", "packing-shapes", "--demos", "1", "--out", str(run), cache=tmp_path)
    one_line_error(done, "already holds a training run")
    assert sorted(p.name for p in run.iterdir()) == ["checkpoint.safetensors"]  # no demos generated


def heightmap(folder: Path) -> list[str]:
    Image.fromarray(np.full((320, 160, 3), 90, np.uint8)).save(folder / "rgb.png")
    return [
        "act",
        "pack the blue block in the brown box",
        "--grounding",
        "oracle",
        "--rgb",
        str(folder / "rgb.png"),
    ]


def png_header_only(path: Path, width: int, height: int) -> None:
    """A PNG whose header claims ``width`` x ``height`` pixels (a decompression bomb's signature)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\x00" * 64)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
    )


@pytest.mark.parametrize(
    ("depth", "message"),
    [
        (np.array(["a"] * 51200).reshape(320, 160), "heights must be real numbers"),
        (np.zeros((320, 160), dtype=[("a", "f4")]), "heights must be real numbers"),
        (np.full((320, 160), np.nan, np.float32), "51200 heights are NaN or infinite"),
        (np.zeros((320, 160), np.complex64), "heights must be real numbers"),
        (np.zeros((100, 160), np.float32), "--depth has shape (100, 160)"),
    ],
)
def test_act_rejects_bad_depth(progport: Runner, tmp_path: Path, depth: np.ndarray, message: str) -> None:
    np.save(tmp_path / "depth.npy", depth)
    done = progport(*heightmap(tmp_path), "--depth", str(tmp_path / "depth.npy"), cache=tmp_path)
    one_line_error(done, message)


def test_act_rejects_wide_segmentation_ids_and_bombs(progport: Runner, tmp_path: Path) -> None:
    np.save(tmp_path / "depth.npy", np.zeros((320, 160), np.float32))
    args = [*heightmap(tmp_path), "--depth", str(tmp_path / "depth.npy")]
    np.save(tmp_path / "segm.npy", np.full((320, 160), 2**40, np.int64))
    one_line_error(
        progport(*args, "--segm", str(tmp_path / "segm.npy"), cache=tmp_path), "object ids must lie in"
    )
    png_header_only(tmp_path / "bomb.png", 100_000, 100_000)
    bomb = [a if a != str(tmp_path / "rgb.png") else str(tmp_path / "bomb.png") for a in args]
    one_line_error(progport(*bomb, cache=tmp_path), "bomb.png")
