"""Issue 27 (items 5, 7, 8, 11, 12a): settings that passed validation and then crashed, hung, exhausted
memory or trained to NaN are refused by the real CLI before any work: exit 2, one ``error:`` line naming
the setting, nothing created. The paper's own settings still pass."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from cli_checks import refused

from progport.backends.action.transporter.config import PROFILES, TransporterConfig, profile
from progport.backends.action.transporter.model import build_model
from progport.backends.device import resolve_device
from progport.backends.grounding.learned.config import GroundingTrainConfig, NetConfig
from progport.core.limits import MACHINE, MEMORY_BUDGET
from progport.errors import ConfigError
from progport.pipeline.training.run import check_training_memory, training_budget

DEEP = "[" * 50_000 + "]" * 50_000  # 50,000 nested levels: json.loads raised RecursionError


@pytest.fixture(autouse=True)
def _cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PROGPORT_CACHE", str(tmp_path / "cache"))


GROUNDING_CASES = [
    ("--net", "widths=[]", "net.widths"),
    ("--net", "widths=[0]", "net.widths"),
    ("--net", "widths=[-5]", "net.widths"),
    ("--net", "widths=[64,64,64,64,64,64,64,64,64]", "net.widths"),
    ("--net", "templates=[]", "net.templates"),
    ("--net", 'templates=["a {} {}"]', "net.templates"),
    ("--net", 'templates=["{x}"]', "net.templates"),
    ("--net", "text_dim=5", "net.text_dim"),
    ("--net", "stem_stride=1000", "net.stem_stride"),
    ("--net", "input_scale=1000", "net.input_scale"),
    ("--net", "input_scale=3", "must divide 160"),
    ("--net", "feature_dim=100000", "net.feature_dim"),
    ("--net", "height_scale=NaN", "net.height_scale"),
    ("--net", "height_scale=Infinity", "net.height_scale"),
    ("--net", "height_scale=1e999", "net.height_scale"),
    ("--training", "anchor_focus=Infinity", "training.anchor_focus"),
    ("--training", "anchor_focus=1000", "training.anchor_focus"),
    ("--training", "concepts_per_image=100000", "training.concepts_per_image"),
    ("--training", "learning_rate=Infinity", "training.learning_rate"),
    ("--training", "learning_rate=NaN", "training.learning_rate"),
    ("--training", "dice_weight=Infinity", "training.dice_weight"),
    ("--training", "weight_decay=Infinity", "training.weight_decay"),
    ("--training", "positive_weight=-Infinity", "training.positive_weight"),
]


@pytest.mark.parametrize(("flag", "setting", "needle"), GROUNDING_CASES)
def test_grounding_train_settings_are_refused_before_any_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, flag: str, setting: str, needle: str
) -> None:
    out = tmp_path / "run"
    args = ["grounding", "train", "--tasks", "packing-shapes", "--demos", "1", "--iters", "1"]
    refused(capsys, [*args, "--out", str(out), flag, setting], needle)
    assert not out.exists()  # no demos generated, no run folder


def test_a_grounding_training_over_the_memory_budget_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    wide = "widths=[1024,1024,1024,1024,1024,1024,1024,1024]"
    args = ["grounding", "train", "--tasks", "packing-shapes", "--out", str(tmp_path / "run")]
    refused(capsys, [*args, "--net", wide, "--batch", "1000"], "GiB", "this machine (", "docs/limits.md")
    assert not (tmp_path / "run").exists()


MODEL_CASES = [
    ("embed_dim=-1", "embed_dim"),
    ("embed_dim=1e9", "embed_dim"),
    ("feature_dim=100000", "feature_dim"),
    ("crop_size=1000000", "crop_size"),
    ("n_rotations=100000", "n_rotations"),
    ("blocks_per_level=1000", "blocks_per_level"),
    ("widths=[4096]", "widths"),
    ("norm_groups=0", "norm_groups"),
    ("push_reach=Infinity", "push_reach"),
    ("push_reach=NaN", "push_reach"),
    ("push_reach=100", "push_reach"),
    ("mask_floor=NaN", "mask_floor"),
    (f"actions={DEEP}", "nested more than 64 levels"),
]


@pytest.mark.parametrize(("setting", "needle"), MODEL_CASES)
def test_train_model_settings_are_refused_before_any_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, setting: str, needle: str
) -> None:
    out = tmp_path / "run"
    args = ["train", "--tasks", "packing-shapes", "--demos", "1", "--iters", "1", "--out", str(out)]
    refused(capsys, [*args, "--model", setting], needle)
    assert not out.exists()


def test_a_transporter_training_over_the_memory_budget_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "run"
    args = ["train", "--tasks", "packing-shapes", "--out", str(out), "--profile", "paper"]
    refused(capsys, [*args, "--batch", "100"], "at batch 100", "GiB", "docs/limits.md")
    refused(capsys, [*args, "--model", "n_rotations=360", "--model", "crop_size=320"], "GiB")
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--episodes", "99999999999999999999999"], "episodes"),
        (["--model", "n_rotations=100000"], "n_rotations"),
        (["--profile", "paper", "--batch", "100"], "GiB"),
        (["--demos", "100,99999999"], "--demos"),
        (["--iters", "99999999999"], "iterations"),
        (["--grounding-option", f"contrast={DEEP}"], "--grounding-option contrast"),
    ],
)
def test_experiment_settings_are_refused_before_any_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str], needle: str
) -> None:
    out = tmp_path / "exp"
    grounding = ["--grounding", "learned"] if args[0] == "--grounding-option" else []
    refused(capsys, ["experiment", "zero-shot", "--out", str(out), *grounding, *args], needle)
    assert not (out / "demos").exists() and not (out / "models").exists()


def test_unbounded_splits_still_bound_the_episode_count(capsys: pytest.CaptureFixture[str]) -> None:
    # train and heldout seeds are unbounded: the seed list of 1e23 episodes was built in memory
    for command in (["run", "packing-shapes"], ["run", "packing-shapes", "--json"]):
        refused(capsys, [*command, "--split", "train", "--episodes", "99999999999999999999999"], "100000")


def test_demos_and_workers_are_bounded(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    refused(capsys, ["demos", "packing-shapes", "--n", "999999", "--out", str(tmp_path / "d")], "--n")
    refused(capsys, ["run", "packing-shapes", "--workers", "100000"], "--workers")
    assert not (tmp_path / "d").exists()


def test_deeply_nested_grounding_options_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "packing-shapes", "--grounding", "learned", "--grounding-option", f"contrast={DEEP}"]
    refused(capsys, args, "--grounding-option contrast", "nested more than 64 levels")


def test_a_pretrained_tag_fails_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "packing-shapes", "--grounding", "maskclip", "--grounding-option", "pretrained=openai"]
    refused(capsys, args, "pretrained 'openai'", "never downloads", "local checkpoint path")


@pytest.mark.parametrize("name", sorted(PROFILES.names()))
def test_the_profiles_pass_with_their_own_batch(name: str) -> None:
    chosen = profile(name)
    check_training_memory(chosen.model, chosen.train.batch_size)  # paper: 36 rotations, batch 8
    assert chosen.model.training_bytes(chosen.train.batch_size) < MEMORY_BUDGET


def test_the_papers_settings_and_the_bounds_edges_pass() -> None:
    assert TransporterConfig().n_rotations == 36
    TransporterConfig(n_rotations=360, crop_size=64)
    NetConfig(input_scale=2)
    NetConfig(stem_stride=4, decode_stem=True)
    GroundingTrainConfig(anchor_focus=10, concepts_per_image=256)
    with pytest.raises(ConfigError, match="at batch 12"):  # the paper profile is near the budget
        check_training_memory(profile("paper").model, 12)


@pytest.mark.parametrize("name", ["cpu-small", "paper"])
def test_the_parameter_estimate_matches_the_built_model(name: str) -> None:
    config = profile(name).model
    built = sum(p.numel() for p in build_model(config).parameters())
    assert abs(config.parameter_count() - built) < 0.02 * built


@pytest.mark.parametrize(
    ("grounding", "setting", "needle"),
    [
        ("maskclip", "image_size=[100000,100000]", "image_size"),
        ("maskclip", "temperature=NaN", "temperature"),
        ("maskclip", "image_cache_size=99999999999", "image_cache_size"),
        ("learned", "image_cache_size=99999999999", "image_cache_size"),
    ],
)
def test_grounding_backend_options_are_bounded(
    capsys: pytest.CaptureFixture[str], grounding: str, setting: str, needle: str
) -> None:
    args = ["run", "packing-shapes", "--grounding", grounding, "--grounding-option", setting]
    refused(capsys, args, needle)


def test_threads_and_grounding_eval_episodes_are_bounded(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Found beside issue 27: --threads 100000 exhausted memory in thread stacks (an ImportError traceback
    while demos were generated); grounding eval --episodes 1e11 printed a demos line before failing."""
    args = ["train", "--tasks", "packing-shapes", "--out", str(tmp_path / "t"), "--threads", "100000"]
    refused(capsys, args, "--threads must be at most 256")
    args = ["grounding", "train", "--tasks", "packing-shapes", "--out", str(tmp_path / "g")]
    refused(capsys, [*args, "--threads", "100000"], "--threads")
    refused(capsys, ["run", "packing-shapes", "--threads", "100000"], "--threads must be at most 256")
    args = ["grounding", "eval", "--out", str(tmp_path / "e"), "--split", "val", "--episodes", "99999999999"]
    refused(capsys, args, "episodes")
    assert not any((tmp_path / name).exists() for name in ("t", "g", "e"))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_a_cuda_index_past_the_machines_gpus(capsys: pytest.CaptureFixture[str]) -> None:
    """Found beside issue 27: torch.device('cuda:5') on a 1-GPU machine passed, the first tensor moved
    there raised a CUDA RuntimeError traceback."""
    count = torch.cuda.device_count()
    for index in (count, 99999999999999999999):
        device = ["--device", f"cuda:{index}", "--episodes", "1"]
        args = ["run", "packing-shapes", "--action", "transporter", *device]
        refused(capsys, args, f"cuda:{index}", f"this machine has {count} CUDA GPU(s)")
    assert resolve_device(f"cuda:{count - 1}").index == count - 1


def test_the_budget_is_the_gpus_own_memory_on_cuda() -> None:
    assert training_budget("cpu") == (MEMORY_BUDGET, MACHINE)
    if torch.cuda.is_available():  # a training on the GPU keeps its activations there
        budget, holder = training_budget("cuda:0")
        assert budget == int(0.9 * torch.cuda.get_device_properties(0).total_memory) and "cuda:0" in holder
