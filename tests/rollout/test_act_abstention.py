"""``progport act`` and ``Policy.act`` refusing to act (issue 30, items 3 and 6): a word nothing matches
and a concept below ``--min-confidence`` are JSON records with exit 3 (never 2, the bad-input code),
with a ``--viz`` picture of the masks computed before; the default grounding needs no user weights."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import Runner
from heightmaps import heightmap_files
from PIL import Image

import progport
from progport.commands.act import EXIT_NOT_ACTED
from progport.dsl.executor import NothingMatches
from progport.errors import ConfigError
from progport.pipeline.api import default_min_confidence
from progport.pipeline.viz.step_figure import step_figure_png

TASK, SEED = "put-blocks-in-bowls", 10001


@pytest.fixture(scope="module")
def policy() -> progport.Policy:
    return progport.Policy.load(action="heuristic")


def _png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        return image.size


@pytest.mark.slow
def test_act_nothing_matches_is_json_exit_3_with_a_picture_by_default_learned(
    progport: Runner, tmp_path: Path
) -> None:
    obs, _, files = heightmap_files(TASK, SEED, tmp_path)
    text = obs.instruction.replace(" block", " zorp block", 1)
    assert text != obs.instruction
    viz = tmp_path / "fail.png"
    # no --grounding: the default is learned (shipped weights), which runs without any user file
    done = progport("act", text, *files, "--action", "heuristic", "--viz", str(viz), cache=tmp_path)
    assert done.returncode == EXIT_NOT_ACTED == 3, done.stderr
    assert "Traceback" not in done.stderr and "error:" not in done.stderr
    record = json.loads(done.stdout)
    assert record["ok"] is False and record["reason"] == "nothing-matches" and record["word"] == "zorp"
    assert record["instruction"] == text and "zorp" in record["step"] and "zorp" in record["message"]
    assert record["program_text"].startswith("do(")
    # the picture exists and holds more than the scene: the masks computed before the failing step
    assert viz.is_file()
    width, _ = _png_size(viz)
    scene_only = tmp_path / "scene.png"
    scene_only.write_bytes(step_figure_png(obs, "", None, None, "x"))
    assert width > _png_size(scene_only)[0]


@pytest.mark.slow
def test_act_abstains_below_min_confidence_and_acts_at_zero(progport: Runner, tmp_path: Path) -> None:
    obs, _, files = heightmap_files(TASK, SEED, tmp_path)
    viz = tmp_path / "abstain.png"
    done = progport("act", obs.instruction, *files, "--action", "heuristic", "--min-confidence", "1",
                    "--viz", str(viz), cache=tmp_path)  # fmt: skip
    assert done.returncode == 3, done.stderr
    record = json.loads(done.stdout)
    assert record["ok"] is False and record["reason"] == "abstained"
    abstained = record["abstained"]
    assert set(abstained) == {"word", "step", "peak", "min_confidence"}
    assert abstained["min_confidence"] == 1.0 and abstained["peak"] < 1.0
    assert abstained["word"] in record["confidence"] and abstained["step"].startswith("filter(")
    assert record["confidence"][abstained["word"]]["peak"] == abstained["peak"]
    assert viz.is_file()
    done = progport("act", obs.instruction, *files, "--action", "heuristic", "--min-confidence", "0",
                    cache=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["ok"] is True


@pytest.mark.parametrize("value", ["1.5", "-0.1", "nan"])
def test_act_refuses_a_min_confidence_outside_0_1_before_work(
    progport: Runner, tmp_path: Path, value: str
) -> None:
    done = progport("act", "put the red block in the bowl", "--rgb", str(tmp_path / "missing.png"),
                    "--depth", str(tmp_path / "missing.npy"), "--min-confidence", value,
                    cache=tmp_path)  # fmt: skip
    assert done.returncode == 2 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: min_confidence") and "[0, 1]" in lines[0]


def test_act_parse_failure_stays_exit_1_and_writes_its_picture(progport: Runner, tmp_path: Path) -> None:
    _, _, files = heightmap_files(TASK, SEED, tmp_path)
    viz = tmp_path / "noparse.png"
    done = progport("act", "zorp zorp zorp", *files, "--action", "heuristic", "--viz", str(viz), cache=tmp_path)
    assert done.returncode == 1, done.stderr
    assert json.loads(done.stdout)["ok"] is False and viz.is_file()


@pytest.mark.slow
def test_api_abstains_with_the_word_step_and_peak(policy: progport.Policy, tmp_path: Path) -> None:
    obs, _, _ = heightmap_files(TASK, SEED, tmp_path)
    decision = policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=0.0)
    lowest = min(decision.confidence.items(), key=lambda item: item[1].peak)
    with pytest.raises(progport.Abstained) as caught:
        policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=lowest[1].peak + 1e-6)
    err = caught.value
    assert (err.word, err.peak) == (lowest[0], lowest[1].peak) and err.step.startswith("filter(")
    assert err.to_json()["abstained"]["word"] == lowest[0] and err.decision.pick == decision.pick
    # at exactly the lowest peak it acts (abstain only below)
    assert policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=lowest[1].peak).pick == decision.pick
    for bad in (1.5, -0.1, float("nan"), True, "0.5"):
        with pytest.raises(ConfigError, match="min_confidence"):
            policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=bad)  # type: ignore[arg-type]
    # the default: the learned grounding's calibrated threshold (docs/real-robot.md); off for others
    assert policy.grounding == "learned" and policy.default_min_confidence == default_min_confidence("learned") == 0.5
    assert default_min_confidence("maskclip") == default_min_confidence(None) == 0.0
    assert min(c.peak for c in decision.confidence.values()) >= 0.5  # so the default acts on this scene
    assert policy.act(obs.rgb, obs.height, obs.instruction).pick == decision.pick


def test_api_nothing_matches_names_the_word_and_keeps_the_masks_before(
    policy: progport.Policy, tmp_path: Path
) -> None:
    obs, _, _ = heightmap_files(TASK, SEED, tmp_path)
    text = obs.instruction.replace(" block", " zorp block", 1)
    with pytest.raises(NothingMatches) as caught:
        policy.act(obs.rgb, obs.height, text)
    err = caught.value
    assert err.word == "zorp" and "zorp" in err.step and err.path.startswith("do.")
    computed = [entry.node.op for entry in err.trace]
    assert "filter" in computed  # at least filter(scene(), block) ran before filter(..., zorp) failed
    masks = [entry.value.mask for entry in err.trace if entry.node.op == "filter"]
    assert all(m.shape == (320, 160) and np.isfinite(m).all() for m in masks)


def test_run_viz_of_a_step_nothing_matches_shows_the_masks_before(
    policy: progport.Policy, tmp_path: Path
) -> None:
    """``run --viz`` draws a failed grounding step with the masks computed before it, not the scene alone."""
    from progport.core.records import Observation
    from progport.pipeline.rollout.episode import _write_figure

    obs, _, _ = heightmap_files(TASK, SEED, tmp_path)
    text = obs.instruction.replace(" block", " zorp block", 1)
    with pytest.raises(NothingMatches) as caught:
        policy.act(obs.rgb, obs.height, text)
    shown = Observation(obs.rgb, obs.height, text)
    _write_figure(tmp_path / "fail.png", shown, f"{text}\nfailed: {caught.value}", failure=caught.value)
    _write_figure(tmp_path / "scene.png", shown, f"{text}\nfailed: other", failure=ValueError("other"))
    assert _png_size(tmp_path / "fail.png")[0] > _png_size(tmp_path / "scene.png")[0]
