"""cliport-clip through the real CLI on a tiny random CLIP: train, run, eval, act, model info, refusals."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from subprocess import CompletedProcess

import pytest
from heightmaps import heightmap_files

from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


@dataclass(frozen=True)
class Trained:
    """A cliport-clip run trained by ``progport train``, the CLIP weights it used and another CLIP's."""

    run: Path
    clip: Path
    other_clip: Path
    cache: Path
    summary: dict  # type: ignore[type-arg]


@pytest.fixture(scope="module")
def trained(progport: Runner, tmp_path_factory: pytest.TempPathFactory) -> Trained:
    folder = tmp_path_factory.mktemp("cliport-clip")
    clip, other = folder / "tiny0.safetensors", folder / "tiny1.safetensors"
    save_clip_checkpoint(tiny_clip("vit", seed=0), clip, tiny_architecture("vit"))
    save_clip_checkpoint(tiny_clip("vit", seed=1), other, tiny_architecture("vit"))
    run, cache = folder / "run", folder / "cache"
    done = progport(
        "train", "--action", "cliport-clip", "--clip-checkpoint", str(clip), "--tasks", "packing-shapes",
        "--demos", "2", "--batch", "2", "--iters", "2", "--out", str(run), cache=cache,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return Trained(run, clip, other, cache, json.loads(done.stdout.strip().splitlines()[-1]))


@pytest.mark.slow
def test_train_then_run(progport: Runner, trained: Trained) -> None:
    summary = trained.summary
    assert summary["action"] == "cliport-clip" and summary["grounding"] is None
    assert summary["samples"] == 2 and summary["skipped_steps"] == 0 and summary["iterations"] == 2
    config = json.loads((trained.run / "train-config.json").read_text())
    assert config["clip"] == {"checkpoint": str(trained.clip)}
    played = progport(
        "run", "packing-shapes", "--action", "cliport-clip", "--checkpoint", str(trained.run),
        "--clip-checkpoint", str(trained.clip), "--episodes", "1", "--json", cache=trained.cache,
    )  # fmt: skip
    assert played.returncode == 0, played.stderr
    last = json.loads(played.stdout.strip().splitlines()[-1])
    assert last["action"] == "cliport-clip" and 0.0 <= last["score"] <= 100.0


@pytest.mark.slow
def test_eval_reads_the_action_from_the_checkpoint(progport: Runner, trained: Trained) -> None:
    evaluated = progport(
        "eval", str(trained.run), "--episodes", "1", "--json", "--clip-checkpoint", str(trained.clip),
        cache=trained.cache,
    )  # fmt: skip
    assert evaluated.returncode == 0, evaluated.stderr
    result = json.loads(evaluated.stdout.strip().splitlines()[-1])
    assert result["grounding"] == "none" and set(result["scores"]) == {"packing-shapes"}
    assert "cliport-clip (single)" in (trained.run / "eval" / "results.md").read_text()


@pytest.mark.slow
def test_act_on_heightmap_files_and_model_info(progport: Runner, trained: Trained, tmp_path: Path) -> None:
    obs, _, files = heightmap_files("packing-shapes", 10001, tmp_path)
    acted = progport(
        "act", obs.instruction, *files, "--action", "cliport-clip", "--checkpoint", str(trained.run),
        "--clip-checkpoint", str(trained.clip), cache=trained.cache,
    )  # fmt: skip
    assert acted.returncode == 0, acted.stderr
    chosen = json.loads(acted.stdout)
    assert chosen["ok"] and chosen["program_text"] == "" and chosen["primitive"] == "pick_place"
    info = progport("model", "info", "--checkpoint", str(trained.run), "--json", cache=trained.cache)
    assert info.returncode == 0 and json.loads(info.stdout)["parameters"] > 0


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--action", "cliport-clip", "--clip-checkpoint", "OTHER"], "trained with CLIP weights sha256"),
        (["--action", "cliport-clip"], "needs CLIP weights: pass --clip-checkpoint"),
        (["--action", "cliport"], "use --action cliport-clip, not --action cliport"),
        (
            ["--action", "cliport", "--clip-checkpoint", "CLIP"],
            "--clip-checkpoint does not apply to --action cliport",
        ),
        (
            ["--action", "cliport-clip", "--clip-checkpoint", "CLIP", "--grounding", "gt"],
            "--grounding does not apply",
        ),
    ],
)
def test_wrong_weights_or_backends_are_one_line(
    progport: Runner, trained: Trained, flags: list[str], message: str
) -> None:
    paths = {"OTHER": str(trained.other_clip), "CLIP": str(trained.clip)}
    done = progport(
        "run", "packing-shapes", "--checkpoint", str(trained.run), "--episodes", "1",
        *[paths.get(flag, flag) for flag in flags], cache=trained.cache,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
