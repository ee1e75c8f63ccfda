"""``progport run`` and ``progport act`` through the real CLI on real simulated episodes."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import numpy as np
import pytest
from heightmaps import heightmap_files
from PIL import Image

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


@pytest.mark.slow
def test_run_json_contract_and_viz(progport: Runner, tmp_path: Path) -> None:
    viz = tmp_path / "viz"
    done = progport(
        "run", "packing-shapes", "--grounding", "oracle", "--action", "heuristic", "--episodes", "2", "--json",
        "--viz", str(viz), cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    old = {"task", "grounding", "action", "episodes", "score", "parse_failures"}  # scripts read these
    assert old <= set(summary)
    assert set(summary) - old == {
        "split",
        "seeds",
        "stderr",
        "ci95",
        "failed",
        "failures",
        "per_episode",
        "checkpoint",
    }
    assert summary["checkpoint"] is None  # the heuristic module has no weights
    assert summary["task"] == "packing-shapes" and summary["episodes"] == 2
    assert summary["score"] == 100.0 and summary["parse_failures"] == 0
    assert summary["seeds"] == {"split": "test", "first": 10001, "last": 10003, "count": 2}
    assert summary["stderr"] == 0.0 and summary["ci95"] == [100.0, 100.0] and summary["failed"] == 0
    assert [e["seed"] for e in summary["per_episode"]] == [10001, 10003]
    pictures = sorted(viz.glob("*.png"))
    assert len(pictures) == 2
    assert Image.open(pictures[0]).size[0] > 600


@pytest.mark.slow
def test_run_says_which_checkpoint_it_acts_with(progport: Runner, tmp_path: Path) -> None:
    """No --checkpoint: the shipped model, named on stderr before the episodes and in the JSON line."""
    from progport.backends.action.transporter.backend import default_checkpoint

    shipped = default_checkpoint()
    if shipped is None:
        pytest.skip("this install ships no checkpoint")
    done = progport(
        "run", "packing-shapes", "--grounding", "gt", "--action", "transporter", "--episodes", "1", "--json",
        cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"transporter: acting with checkpoint {shipped}" in done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["checkpoint"] == str(shipped)


def test_viz_pictures_the_step_that_failed(progport: Runner, tmp_path: Path) -> None:
    """A parse failure ends the episode; --viz still writes that step's scene with why it failed."""
    lexicon = tmp_path / "articles.lex"  # no verb: no task instruction parses
    lexicon.write_text(
        "category S : Plan\ncategory NP : Object\ncategory N : Object\nthe := NP/N : lambda x. x\n"
    )
    viz = tmp_path / "viz"
    done = progport(
        "run", "packing-shapes", "--grounding", "oracle", "--action", "heuristic", "--episodes", "1", "--json",
        "--lexicon", str(lexicon), "--viz", str(viz), cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["score"] == 0.0 and summary["parse_failures"] == 1
    assert summary["failed"] == 1 and summary["failures"]["parse"] == 1  # why it failed (issue 28)
    assert summary["per_episode"] == [{"seed": 10001, "score": 0.0, "steps": 0, "failure": "parse"}]
    assert summary["stderr"] is None and summary["ci95"] == [0.0, 0.0]  # one episode: no standard error
    assert [p.name for p in viz.glob("*.png")] == ["packing-shapes-seed10001-step00.png"]


def test_run_seed_must_belong_to_the_split(progport: Runner, tmp_path: Path) -> None:
    """--seed is the first episode seed and must be one of --split's (a val seed is not a test one)."""
    done = progport("run", "packing-shapes", "--seed", "5", "--episodes", "1", cache=tmp_path)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert done.stderr.startswith(
        "error: --seed 5 is not a test seed (test seeds: odd 10001..19999; 5 is a val seed)"
    )
    done = progport(
        "run", "packing-shapes", "--split", "val", "--seed", "9999", "--episodes", "2", cache=tmp_path
    )
    assert done.returncode == 2 and "reaches seed 10001, past the val seeds" in done.stderr


def test_run_unknown_task_is_one_line(progport: Runner, tmp_path: Path) -> None:
    done = progport("run", "packing-shape", cache=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "did you mean 'packing-shapes'" in lines[0]


def test_act_on_files_from_a_simulated_observation(progport: Runner, tmp_path: Path) -> None:
    obs, privileged, files = heightmap_files("put-blocks-in-bowls", 10001, tmp_path)
    np.save(tmp_path / "segm.npy", privileged.segm)
    # Without scene metadata the oracle cannot ground anything: a JSON "nothing-matches" record naming
    # the word, exit 3 (not 2, the bad-input code; issue 30 item 3), never a traceback.
    done = progport("act", obs.instruction, *files, "--segm", str(tmp_path / "segm.npy"), "--grounding", "oracle",
                    cache=tmp_path)  # fmt: skip
    assert done.returncode == 3, done.stderr
    record = json.loads(done.stdout)
    assert record["ok"] is False and record["reason"] == "nothing-matches" and record["word"]
    assert "nothing in the scene matches" in record["message"] and "Traceback" not in done.stderr
    bad = tmp_path / "small.npy"
    np.save(bad, np.zeros((10, 10), np.float32))
    done = progport(
        "act", obs.instruction, "--rgb", str(tmp_path / "rgb.png"), "--depth", str(bad), cache=tmp_path
    )
    assert done.returncode == 2 and "(320, 160)" in done.stderr


def test_act_refuses_a_goal_relation_no_action_module_carries_out(progport: Runner, tmp_path: Path) -> None:
    """ "to the left of" parses to goal(..., left), which the action modules cannot do: one error line,
    never an action that silently puts the blocks in the bowl."""
    obs, _, files = heightmap_files("put-blocks-in-bowls", 10001, tmp_path)
    left = obs.instruction.replace(" in ", " to the left of ")
    assert left != obs.instruction
    done = progport("act", left, *files, "--grounding", "learned", "--action", "heuristic", cache=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "cannot place objects 'left' of a target" in lines[0]
    assert "Traceback" not in done.stderr and done.stdout == ""
