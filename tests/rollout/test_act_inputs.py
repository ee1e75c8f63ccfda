"""``progport act``'s readers (issue 27, items 13 and 15): images rescaled by their bit depth or
refused, heights within a bound, the instruction checked before any file is read."""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from progport.commands.act import load_heightmap_observation
from progport.core.workspace import MAX_HEIGHT_M
from progport.errors import DataError
from progport.io.images import read_rgb

SHAPE = (320, 160)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_rgb16(path: Path, rgb: np.ndarray) -> None:
    """A 16-bit-per-channel RGB PNG (Pillow cannot write one)."""
    height, width, _ = rgb.shape
    rows = b"".join(b"\x00" + rgb[y].astype(">u2").tobytes() for y in range(height))
    header = struct.pack(">IIBBBBB", width, height, 16, 2, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows)) + _chunk(b"IEND", b"")
    )


def test_a_16_bit_grey_png_is_rescaled_not_clipped_to_white(tmp_path: Path) -> None:
    # it was read as all white (clipped to 255)
    grey = np.tile(np.linspace(0, 65535, SHAPE[1]).astype(np.uint16), (SHAPE[0], 1))
    Image.fromarray(grey).save(tmp_path / "grey16.png")
    assert Image.open(tmp_path / "grey16.png").mode == "I;16"
    rgb = read_rgb(tmp_path / "grey16.png", SHAPE)
    assert rgb.shape == (*SHAPE, 3) and rgb.dtype == np.uint8
    expected = np.rint(grey / 257.0).astype(np.uint8)
    assert (rgb == expected[:, :, None]).all()
    assert rgb[0, 0, 0] == 0 and rgb[0, -1, 0] == 255 and 100 < rgb[0, SHAPE[1] // 2, 0] < 155


def test_a_16_bit_rgb_png_keeps_its_colours(tmp_path: Path) -> None:
    colour = np.zeros((*SHAPE, 3), np.uint16)
    colour[..., 0], colour[..., 1], colour[..., 2] = 65535, 257 * 128, 0
    png_rgb16(tmp_path / "rgb16.png", colour)
    rgb = read_rgb(tmp_path / "rgb16.png", SHAPE)
    assert (rgb[0, 0] == [255, 128, 0]).all()


def test_float_images_in_0_1_and_0_255_are_scaled_and_others_refused(tmp_path: Path) -> None:
    # a float TIFF came out nearly black (0.5 -> 0)
    Image.fromarray(np.full(SHAPE, 0.5, np.float32)).save(tmp_path / "unit.tif")
    assert (read_rgb(tmp_path / "unit.tif", SHAPE) == 128).all()
    Image.fromarray(np.full(SHAPE, 200.0, np.float32)).save(tmp_path / "bytes.tif")
    assert (read_rgb(tmp_path / "bytes.tif", SHAPE) == 200).all()
    Image.fromarray(np.full(SHAPE, 4000.0, np.float32)).save(tmp_path / "wide.tif")
    with pytest.raises(DataError, match=r"--rgb .*wide\.tif: float image \(mode F\) has values in \[4000, 4000\]"):
        read_rgb(tmp_path / "wide.tif", SHAPE)
    Image.fromarray(np.full(SHAPE, np.nan, np.float32)).save(tmp_path / "nan.tif")
    with pytest.raises(DataError, match=r"nan\.tif: float image \(mode F\) has 51200 NaN or infinite"):
        read_rgb(tmp_path / "nan.tif", SHAPE)


def test_32_bit_integer_images_are_refused_naming_the_mode(tmp_path: Path) -> None:
    Image.fromarray(np.full(SHAPE, 300, np.int32)).save(tmp_path / "int.tif")
    with pytest.raises(DataError, match=r"int\.tif: 32-bit integer image \(mode I\)"):
        read_rgb(tmp_path / "int.tif", SHAPE)


def test_one_bit_palette_and_alpha_images_convert(tmp_path: Path) -> None:
    bits = np.zeros(SHAPE, bool)
    bits[:, 80:] = True
    Image.fromarray(bits).save(tmp_path / "bits.png")
    assert Image.open(tmp_path / "bits.png").mode == "1"
    rgb = read_rgb(tmp_path / "bits.png", SHAPE)
    assert (rgb[:, :80] == 0).all() and (rgb[:, 80:] == 255).all()
    colour = np.zeros((*SHAPE, 4), np.uint8)
    colour[...] = (200, 10, 30, 0)  # fully transparent: the alpha is dropped, the colour kept
    Image.fromarray(colour, "RGBA").save(tmp_path / "rgba.png")
    assert (read_rgb(tmp_path / "rgba.png", SHAPE) == [200, 10, 30]).all()
    Image.fromarray(colour[..., :3]).convert("P", palette=Image.Palette.ADAPTIVE).save(tmp_path / "palette.png")
    assert (read_rgb(tmp_path / "palette.png", SHAPE) == [200, 10, 30]).all()
    la = np.stack([np.full(SHAPE, 77, np.uint8), np.zeros(SHAPE, np.uint8)], axis=-1)
    Image.fromarray(la, "LA").save(tmp_path / "la.png")
    assert (read_rgb(tmp_path / "la.png", SHAPE) == 77).all()


def test_an_animated_image_is_refused(tmp_path: Path) -> None:
    frames = [Image.fromarray(np.full((*SHAPE, 3), v, np.uint8)) for v in (0, 255)]
    frames[0].save(tmp_path / "anim.gif", save_all=True, append_images=frames[1:])
    with pytest.raises(DataError, match=r"anim\.gif: the image has 2 frames"):
        read_rgb(tmp_path / "anim.gif", SHAPE)


def test_an_image_turned_by_its_exif_orientation_is_refused(tmp_path: Path) -> None:
    image = Image.fromarray(np.zeros((*SHAPE, 3), np.uint8))
    exif = image.getexif()
    exif[0x0112] = 6  # shown turned by 90 degrees: rows would not run along y as stored
    image.save(tmp_path / "turned.jpg", exif=exif)
    with pytest.raises(DataError, match=r"turned\.jpg: EXIF orientation 6 turns or mirrors"):
        read_rgb(tmp_path / "turned.jpg", SHAPE)
    exif[0x0112] = 1
    image.save(tmp_path / "upright.jpg", exif=exif)
    assert read_rgb(tmp_path / "upright.jpg", SHAPE).shape == (*SHAPE, 3)


@pytest.mark.parametrize(
    ("heights", "message"),
    [
        (np.full(SHAPE, 70000.0, np.float32), r"found \[70000, 70000\]"),  # overflowed float16 later
        (np.full(SHAPE, 1e39, np.float64), r"found \[1e\+39, 1e\+39\]"),  # float32 infinity after the cast
        (np.full(SHAPE, 1500, np.uint16), r"found \[1500, 1500\] \(millimetres\?"),
        (np.full(SHAPE, -11.0, np.float32), r"found \[-11, -11\]"),
    ],
)
def test_heights_beyond_the_bound_are_refused(tmp_path: Path, heights: np.ndarray, message: str) -> None:
    Image.fromarray(np.zeros((*SHAPE, 3), np.uint8)).save(tmp_path / "rgb.png")
    np.save(tmp_path / "depth.npy", heights)
    with pytest.raises(DataError, match=rf"--depth .*depth\.npy: heights must be metres within \+-10 m.*{message}"):
        load_heightmap_observation(tmp_path / "rgb.png", tmp_path / "depth.npy", None, "pack it")


def test_heights_within_the_bound_and_a_shape_checked_from_the_header(tmp_path: Path) -> None:
    Image.fromarray(np.zeros((*SHAPE, 3), np.uint8)).save(tmp_path / "rgb.png")
    heights = np.zeros(SHAPE, np.float16)
    heights[0, 0], heights[-1, -1] = MAX_HEIGHT_M, -MAX_HEIGHT_M
    np.save(tmp_path / "depth.npy", heights)
    obs, privileged = load_heightmap_observation(tmp_path / "rgb.png", tmp_path / "depth.npy", None, "x")
    assert obs.height.dtype == np.float32 and obs.height[0, 0] == 10.0 and privileged is None
    # a header claiming far more data than the file holds: refused from the header, nothing loaded
    header = {"descr": "<f4", "fortran_order": False, "shape": (100_000, 100_000)}
    with (tmp_path / "huge.npy").open("wb") as out:
        np.lib.format.write_array_header_1_0(out, header)
    with pytest.raises(DataError, match=r"--depth .*huge\.npy: cannot read the array"):
        load_heightmap_observation(tmp_path / "rgb.png", tmp_path / "huge.npy", None, "x")


def _act(*args: str | bytes, cache: Path) -> subprocess.CompletedProcess[bytes]:
    env = {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", "act", *args], capture_output=True, timeout=120, env=env, check=False
    )


@pytest.mark.parametrize(
    ("instruction", "message"),
    [
        ("a " * 70, "error: the instruction: instruction too long: 70 words (at most 60)"),
        ("x" * 1001, "error: the instruction: instruction too long: 1001 characters (at most 1000)"),
        (b"pack the \xff box", "error: the instruction is not valid UTF-8: byte 0xff at byte offset 9"),
    ],
)
def test_act_refuses_a_bad_instruction_with_exit_2_before_reading_files(
    tmp_path: Path, instruction: str | bytes, message: str
) -> None:
    # an over-long instruction exited 1 with a JSON record, where parse exits 2 (item 15e)
    missing = str(tmp_path / "missing.png")
    done = _act(instruction, "--rgb", missing, "--depth", missing, cache=tmp_path)
    assert done.returncode == 2 and done.stdout == b"", done.stderr
    assert done.stderr.decode("utf-8").strip().splitlines() == [message]
