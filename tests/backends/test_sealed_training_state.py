"""The sealed training state the clip pretrainer and the learned grounding trainer share (issue 31): the
weights and AdamW state round-trip through a sealed file under the names both trainers always wrote,
and a resume for another run is one ConfigError naming what differs."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from progport.backends import sealed
from progport.errors import ConfigError


def _stepped(seed: int) -> tuple[torch.nn.Linear, torch.optim.AdamW]:
    """A small model and its AdamW after one step (so the optimizer has moments to save)."""
    torch.manual_seed(seed)
    model = torch.nn.Linear(3, 2)
    optimizer = torch.optim.AdamW(model.parameters(), lr=0.1)
    model(torch.ones(4, 3)).square().sum().backward()
    optimizer.step()
    return model, optimizer


def test_weights_and_optimizer_round_trip_under_the_names_the_trainers_wrote(tmp_path: Path) -> None:
    model, optimizer = _stepped(0)
    tensors, optim_header = sealed.training_state_tensors(model, optimizer)
    assert {"model.weight", "model.bias", "optim.0.exp_avg", "optim.0.exp_avg_sq", "optim.1.step"} <= set(
        tensors
    )
    path = tmp_path / "training-state.safetensors"
    sealed.write_tensors(path, tensors, "progport-test", "training-state", {"optimizer": optim_header})
    read, header = sealed.read_tensors(path, "progport-test", "training-state")
    other, other_optimizer = _stepped(1)
    sealed.restore_training_state(other, other_optimizer, read, header["optimizer"], torch.device("cpu"))
    assert all(
        torch.equal(a, b)
        for a, b in zip(model.state_dict().values(), other.state_dict().values(), strict=True)
    )
    for net, adamw in ((model, optimizer), (other, other_optimizer)):  # the next step is the same too
        adamw.zero_grad()
        net(torch.ones(4, 3)).square().sum().backward()
        adamw.step()
    assert torch.equal(model.weight, other.weight)
    with pytest.raises(RuntimeError, match="Missing key"):  # every weight, strictly
        sealed.restore_training_state(other, other_optimizer, {"model.weight": model.weight}, optim_header,
                                      torch.device("cpu"))  # fmt: skip


def test_a_resume_for_another_run_names_what_differs(tmp_path: Path) -> None:
    sealed.check_same_run(tmp_path, {"net": 1, "train": {"lr": 1}}, {"net": 1, "train": {"lr": 1}})
    with pytest.raises(ConfigError, match=r"saved with a different corpus, train: start a new --out instead"):
        sealed.check_same_run(
            tmp_path, {"net": 1, "train": {"lr": 1}}, {"net": 1, "train": {"lr": 2}, "corpus": None}
        )
