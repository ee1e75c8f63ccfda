"""Checkpoints: round trip with identical outputs, corruption detection, and the size/FLOPs summary."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import TransporterNet, build_model
from progport.backends.action.transporter.model_io import (
    load_model,
    read_tensors,
    resolve_checkpoint,
    save_model,
    summarize,
    write_tensors,
)
from progport.errors import ConfigError, DataError

TINY = TransporterConfig(
    height=32, width=16, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)


def _batch_outputs(model: TransporterNet) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    image = torch.randn(2, 6, 32, 16, generator=g)
    maps = torch.rand(2, 1, 32, 16, generator=g)
    ids = torch.tensor([1, 3])
    pick_pixel = torch.tensor([[4, 5], [20, 9]])
    with torch.no_grad():
        return model.pick(image, maps, maps, ids, ids), model.place(image, maps, maps, ids, ids, pick_pixel)


@pytest.mark.parametrize("norm", ["group", "batch"])
def test_checkpoint_round_trip_gives_identical_outputs(tmp_path: Path, norm: str) -> None:
    config = TINY.replace(norm=norm, correlation="fft")
    model = build_model(config, seed=9)
    if norm == "batch":  # give the running statistics non-default values
        model.train()
        _batch_outputs(model)
    model.eval()
    path = tmp_path / "ckpt" / "model.safetensors"
    save_model(path, model, {"tasks": ["packing-shapes"], "demos": 100})
    loaded, meta = load_model(tmp_path / "ckpt")  # a folder means its model.safetensors
    assert meta == {"tasks": ["packing-shapes"], "demos": 100}
    assert loaded.config == config
    assert not loaded.training
    for before, after in zip(_batch_outputs(model), _batch_outputs(loaded), strict=True):
        assert torch.equal(before, after)
    assert [p.name for p in path.parent.iterdir()] == ["model.safetensors"]  # no temp files left


def test_corrupt_truncated_and_foreign_files_are_detected(tmp_path: Path) -> None:
    path = tmp_path / "model.safetensors"
    save_model(path, build_model(TINY))
    data = bytearray(path.read_bytes())
    flipped = tmp_path / "flipped.safetensors"
    data[-5] ^= 0xFF  # inside the last tensor's bytes
    flipped.write_bytes(bytes(data))
    with pytest.raises(DataError, match="corrupt: its tensors do not match"):
        load_model(flipped)
    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(DataError, match="truncated or corrupt"):
        load_model(truncated)
    state = tmp_path / "state.safetensors"
    write_tensors(state, {"x": torch.zeros(2)}, "training-state", {})
    with pytest.raises(DataError, match="not a progport transporter model file"):
        load_model(state)
    assert read_tensors(state, "training-state")[1] == {}
    with pytest.raises(ConfigError, match="checkpoint not found"):
        resolve_checkpoint(tmp_path / "missing")


def test_weights_that_do_not_fit_the_config_are_reported(tmp_path: Path) -> None:
    model = build_model(TINY)
    path = tmp_path / "model.safetensors"
    header = {"config": TINY.replace(embed_dim=8).model_dump(mode="json"), "metadata": {}}
    write_tensors(path, model.state_dict(), "model", header)
    with pytest.raises(DataError, match="weights do not fit its config"):
        load_model(path)


def test_summary_counts_parameters_and_flops() -> None:
    conv = build_model(TINY)
    fft = build_model(TINY.replace(correlation="fft"))
    s_conv, s_fft = summarize(conv), summarize(fft)
    assert s_conv.parameters == sum(p.numel() for p in conv.parameters()) == s_fft.parameters
    assert s_conv.pick_parameters == sum(p.numel() for p in conv.pick.parameters())
    # the direct correlation alone costs 2 * R * D * C^2 * H * W FLOPs
    correlation = 2 * 4 * 3 * 8 * 8 * 32 * 16
    assert s_conv.place_flops > correlation + s_conv.pick_flops
    assert s_conv.pick_flops == s_fft.pick_flops > 0
    assert s_fft.place_flops != s_conv.place_flops
    info = s_conv.as_dict()
    assert info["flops"] == s_conv.pick_flops + s_conv.place_flops and info["n_rotations"] == 4
    assert f"total {s_conv.parameters:,}" in s_conv.as_text()


def test_configs_saved_before_a_field_existed_load_with_it_off() -> None:
    saved = TINY.model_dump(mode="json")
    for field in ("push_reach", "pick_sees_goal"):
        del saved[field]
    legacy = TransporterConfig.from_saved(saved, source="old.safetensors")
    assert legacy.push_reach == 0.0 and legacy.pick_sees_goal is False
    assert TransporterConfig.from_saved(TINY.model_dump(mode="json"), source="new") == TINY
    with pytest.raises(ConfigError, match=r"old\.safetensors: crop_size"):
        TransporterConfig.from_saved({**saved, "crop_size": 0}, source="old.safetensors")
