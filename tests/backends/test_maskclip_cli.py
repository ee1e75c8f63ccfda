"""``progport act --grounding maskclip`` end to end through the real CLI with a tiny random CLIP checkpoint."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

INSTRUCTION = "pack the blue block in the brown box"


def heightmap_files(folder: Path) -> list[str]:
    """A blue block and a brown box on the 320x160 grid, as the PNG + .npy pair ``progport act`` reads."""
    rgb = np.full((320, 160, 3), 90, np.uint8)
    height = np.zeros((320, 160), np.float32)
    rgb[40:70, 30:60], height[40:70, 30:60] = (20, 40, 220), 0.04
    rgb[200:280, 40:120], height[200:280, 40:120] = (150, 100, 50), 0.02
    Image.fromarray(rgb).save(folder / "rgb.png")
    np.save(folder / "depth.npy", height)
    return ["--rgb", str(folder / "rgb.png"), "--depth", str(folder / "depth.npy")]


def progport(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", *args], capture_output=True, text=True, env=env, timeout=300
    )


@pytest.mark.slow
def test_act_with_a_tiny_checkpoint_from_the_environment(tmp_path: Path) -> None:
    checkpoint = tmp_path / "tiny.safetensors"
    save_clip_checkpoint(tiny_clip("vit", seed=0), checkpoint, tiny_architecture("vit"))
    env = {**os.environ, CHECKPOINT_ENV: str(checkpoint), "OMP_NUM_THREADS": "1"}
    done = progport(["act", *heightmap_files(tmp_path), INSTRUCTION, "--grounding", "maskclip"], env)
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout.strip().splitlines()[-1])
    assert record["ok"] and record["primitive"] == "pick_place"
    assert record["program_text"].startswith("do(goal(filter(filter(scene(), block), blue)")


@pytest.mark.slow
def test_act_without_weights_uses_the_builtin_stand_in_and_says_so(tmp_path: Path) -> None:
    env = {key: value for key, value in os.environ.items() if key != CHECKPOINT_ENV}
    done = progport(["act", *heightmap_files(tmp_path), INSTRUCTION, "--grounding", "maskclip"], env)
    assert done.returncode in (0, 3), done.stderr  # acted, or a JSON reason for not acting
    assert "using the builtin stand-in pretrained by progport" in done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["program_text"].startswith("do(goal(")


def fake_distribution(folder: Path, name: str, version: str) -> None:
    """An installed-package record (dist-info) that ``importlib.metadata`` finds before the real one."""
    info = folder / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")


@pytest.mark.parametrize(
    ("package", "version"), [("open-clip-torch", "5.0.0"), ("open-clip-torch", "2.20.0")]
)
def test_untested_open_clip_is_one_clear_line(tmp_path: Path, package: str, version: str) -> None:
    fake_distribution(tmp_path / "site", package, version)
    env = {
        **os.environ,
        "PYTHONPATH": str(tmp_path / "site"),
        CHECKPOINT_ENV: str(tmp_path / "x.safetensors"),
    }
    done = progport(["act", *heightmap_files(tmp_path), INSTRUCTION, "--grounding", "maskclip"], env)
    assert done.returncode == 2, done.stderr
    line = done.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert line.startswith(f"error: the maskclip grounding backend supports {package} >=")
    assert f"but {package} {version} is installed" in line
