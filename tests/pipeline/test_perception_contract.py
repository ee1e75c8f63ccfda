"""The perception contract: vision-only groundings never see the simulator, in simulation as on a robot.

Segmentation, object metadata and targets are poisoned (random ids, shuffled metadata, wrong
targets); every non-privileged grounding must give bit-identical masks and actions, and ``progport
act`` on the same heightmap files must choose the same action as the simulated episode's policy.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from progport.backends.action import create_action
from progport.backends.grounding import GROUNDING, create_grounding
from progport.ccg import Parser
from progport.core.records import Observation, Privileged
from progport.dsl.executor import ProgramExecutor
from progport.dsl.objects import ObjectSet
from progport.pipeline.rollout.parsing import InstructionCache
from progport.pipeline.rollout.policy import Decision, ProgramPolicy, SentencePolicy
from progport.tasks.env import TabletopEnv
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

TASK, SEED = "packing-shapes", 10001


@pytest.fixture(scope="module")
def clip_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint

    path = tmp_path_factory.mktemp("clip") / "tiny.safetensors"
    save_clip_checkpoint(tiny_clip("vit", seed=0), path, tiny_architecture("vit"))
    return path


def vision_only_variants(clip_file: Path) -> list[tuple[str, dict[str, Any]]]:
    """(backend, options) to build every registered non-privileged grounding (a new one must be added here)."""
    tiny = {"checkpoint": clip_file, "device": "cpu"}
    return [
        ("maskclip", tiny),
        ("maskclip", {**tiny, "scene_map": "height"}),
        ("learned", {}),  # the shipped checkpoint; the test split's unseen words go through MiniLM
        ("learned", {"scene_map": "height"}),
    ]


@pytest.fixture(scope="module")
def state(tmp_path_factory: pytest.TempPathFactory) -> tuple[Observation, Privileged]:
    env = TabletopEnv(TASK, split="test", cache_dir=str(tmp_path_factory.mktemp("cache")), privileged=True)
    try:
        env.reset(seed=SEED)
        return env.current()
    finally:
        env.close()


def poisoned(real: Privileged, seed: int) -> Privileged:
    """Random segmentation ids, the scene's metadata moved to other ids, targets somewhere else."""
    rng = np.random.default_rng(seed)
    ids = sorted(real.objects)
    segm = rng.choice(np.asarray([0, *ids], np.int32), size=real.segm.shape)
    shuffled = rng.permutation(ids)
    objects = {
        int(new): replace(real.objects[old], id=int(new)) for old, new in zip(ids, shuffled, strict=True)
    }
    wrong = np.zeros(real.segm.shape, bool)
    wrong[:40, :40] = True
    return Privileged(segm, objects, wrong, ~wrong)


def decide(policy: ProgramPolicy, obs: Observation, privileged: Privileged | None) -> Decision:
    return policy.decide(obs, privileged)


def masks_of(decision: Decision) -> list[bytes]:
    return [
        np.asarray(entry.value.mask).tobytes()
        for entry in decision.execution.trace
        if isinstance(entry.value, ObjectSet)
    ]


def test_every_vision_only_grounding_ignores_poisoned_simulator_data(
    state: tuple[Observation, Privileged], clip_file: Path
) -> None:
    obs, real = state
    variants = vision_only_variants(clip_file)
    names = [name for name in GROUNDING.names() if not GROUNDING.get(name).privileged]
    assert {"maskclip", "learned"} <= set(names)
    missing = sorted(set(names) - {backend for backend, _ in variants})
    assert not missing, f"add test options for the vision-only groundings {missing}"
    for backend, opts in variants:
        for action in ("heuristic", "transporter"):
            policy = ProgramPolicy(
                InstructionCache(Parser()),
                ProgramExecutor(create_grounding(backend, opts)),
                create_action(action),
            )
            reference = decide(policy, obs, None)
            for privileged in (real, poisoned(real, 1), poisoned(real, 2)):
                other = decide(policy, obs, privileged)
                assert masks_of(other) == masks_of(reference), (backend, opts, action)
                assert other.result.action == reference.result.action, (backend, opts, action)
                assert np.array_equal(other.result.pick_scores, reference.result.pick_scores)


def test_the_cliport_baseline_reads_only_pixels_and_the_sentence(
    state: tuple[Observation, Privileged], tmp_path: Path
) -> None:
    import torch

    from progport.backends.action.cliport import (
        ENCODER_KEY,
        PROTOTYPES_KEY,
        cliport_model_config,
        encoder_identity,
    )
    from progport.backends.action.transporter.config import profile
    from progport.backends.action.transporter.model import build_model
    from progport.backends.action.transporter.model_io import save_model

    obs, real = state
    model = build_model(cliport_model_config(profile("cpu-small").model))
    with torch.no_grad():
        for parameter in model.parameters():  # FiLM starts at zero: random weights make the sentence count
            parameter.normal_(0.0, 0.05)
    unit = [1.0] + [0.0] * (model.config.sentence_dim - 1)
    metadata = {
        ENCODER_KEY: encoder_identity(),
        PROTOTYPES_KEY: {TASK: {"primitive": "pick_place", "embedding": unit}},
    }
    save_model(tmp_path / "cliport.safetensors", model, metadata)
    policy = SentencePolicy(create_action("cliport", {"checkpoint": tmp_path / "cliport.safetensors"}))
    check_reads_only_pixels_and_the_sentence(policy, obs, real)


def test_the_cliport_clip_baseline_reads_only_pixels_and_the_sentence(
    state: tuple[Observation, Privileged], clip_file: Path, tmp_path: Path
) -> None:
    import torch

    from progport.backends.action.cliport import ENCODER_KEY, PROTOTYPES_KEY
    from progport.backends.action.cliport_clip import CLIP_CONFIG_KEY, ClipTowers, cliport_clip_model_config
    from progport.backends.action.transporter.config import profile
    from progport.backends.action.transporter.model import build_model
    from progport.backends.action.transporter.model_io import save_model
    from progport.backends.grounding.maskclip.config import MaskCLIPConfig

    obs, real = state
    towers = ClipTowers.load(MaskCLIPConfig(checkpoint=clip_file))
    model = build_model(cliport_clip_model_config(profile("cpu-small").model, towers.dim))
    with torch.no_grad():
        for parameter in model.parameters():  # FiLM starts at zero: random weights make the sentence count
            parameter.normal_(0.0, 0.05)
    metadata = {
        ENCODER_KEY: towers.identity,
        CLIP_CONFIG_KEY: towers.recorded_config(),
        PROTOTYPES_KEY: {TASK: {"primitive": "pick_place", "embedding": [1.0] + [0.0] * (towers.dim - 1)}},
    }
    save_model(tmp_path / "cliport-clip.safetensors", model, metadata)
    options = {"checkpoint": tmp_path / "cliport-clip.safetensors", "clip_checkpoint": clip_file}
    check_reads_only_pixels_and_the_sentence(
        SentencePolicy(create_action("cliport-clip", options)), obs, real
    )


def check_reads_only_pixels_and_the_sentence(
    policy: SentencePolicy, obs: Observation, real: Privileged
) -> None:
    """Same decision with real or poisoned privileged data; another instruction changes the scores."""
    reference = policy.decide(obs, None)
    assert reference.parsed is None and reference.trace is None
    for privileged in (real, poisoned(real, 1), poisoned(real, 2)):
        other = policy.decide(obs, privileged)
        assert other.result.action == reference.result.action
        assert np.array_equal(other.result.pick_scores, reference.result.pick_scores)
    reworded = policy.decide(replace(obs, instruction="pack the heart in the box"), None)
    assert not np.array_equal(reworded.result.pick_scores, reference.result.pick_scores)


def test_privileged_groundings_do_read_the_simulator(state: tuple[Observation, Privileged]) -> None:
    """The control: oracle masks change with poisoned metadata (so the poisoning is real)."""
    obs, real = state
    policy = ProgramPolicy(
        InstructionCache(Parser()), ProgramExecutor(create_grounding("oracle")), create_action("heuristic")
    )
    assert masks_of(decide(policy, obs, real)) != masks_of(decide(policy, obs, poisoned(real, 1)))


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["maskclip", "learned"])
def test_act_on_files_equals_the_simulated_policy(
    state: tuple[Observation, Privileged], clip_file: Path, tmp_path: Path, backend: str
) -> None:
    obs, real = state
    Image.fromarray(obs.rgb).save(tmp_path / "rgb.png")
    np.save(tmp_path / "depth.npy", obs.height)
    options: dict[str, Any] = {"checkpoint": clip_file, "device": "cpu"} if backend == "maskclip" else {}
    flags = ["--clip-checkpoint", str(clip_file)] if backend == "maskclip" else []
    policy = ProgramPolicy(
        InstructionCache(Parser()),
        ProgramExecutor(create_grounding(backend, options)),
        create_action("heuristic"),
    )
    expected = decide(policy, obs, real).result.action
    # --min-confidence 0: the contract is the same action; the learned default (0.5) would abstain here,
    # "heart" being a test-only word it grounds weakly (peak 0.15; docs/real-robot.md, "Abstention")
    done = subprocess.run(
        [sys.executable, "-m", "progport.cli", "act", obs.instruction, "--rgb", str(tmp_path / "rgb.png"),
         "--depth", str(tmp_path / "depth.npy"), "--grounding", backend, "--min-confidence", "0", *flags],
        capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout.strip().splitlines()[-1])
    for key, pose in (("pose0", expected.pose0), ("pose1", expected.pose1)):
        assert (record[key]["x"], record[key]["y"], record[key]["yaw"]) == (pose.x, pose.y, pose.yaw)
