"""Eq. 5 loss, learning on a synthetic task, and the trainer's checkpoints, resume, metrics and Ctrl-C."""

from __future__ import annotations

import csv
import dataclasses
import math
import signal
from pathlib import Path

import numpy as np
import pytest
import torch

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.backends.action.transporter.inference import infer
from progport.backends.action.transporter.loss import place_loss, transporter_loss
from progport.backends.action.transporter.model_io import load_model, write_tensors
from progport.backends.action.transporter.train_state import STATE_FILE, read_state
from progport.backends.action.transporter.trainer import Trainer, train
from progport.errors import ConfigError, DataError, DivergedError
from progport.testing.synthetic_transporter import SignallingSource, SyntheticKitting

TINY = TransporterConfig(
    height=48, width=32, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)
QUICK = TransporterTrainConfig(iterations=6, batch_size=2, checkpoint_every=3, log_every=2, seed=11)


def test_loss_is_the_cross_entropy_of_the_expert_cells() -> None:
    g = torch.Generator().manual_seed(0)
    pick = torch.randn(2, 4, 3, generator=g)
    place = torch.randn(2, 5, 4, 3, generator=g)
    pick_pixel = torch.tensor([[1, 2], [3, 0]])
    place_pixel = torch.tensor([[0, 1], [2, 2]])
    rotation = torch.tensor([4, 1])
    terms = transporter_loss(pick, place, pick_pixel, place_pixel, rotation)
    manual_pick = -np.mean(
        [
            torch.log_softmax(pick[i].flatten(), 0)[pick_pixel[i, 0] * 3 + pick_pixel[i, 1]].item()
            for i in range(2)
        ]
    )
    manual_place = -np.mean(
        [
            torch.log_softmax(place[i].flatten(), 0)
            .reshape(5, 4, 3)[rotation[i], place_pixel[i, 0], place_pixel[i, 1]]
            .item()
            for i in range(2)
        ]
    )
    assert terms.pick.item() == pytest.approx(manual_pick, rel=1e-6)
    assert terms.place.item() == pytest.approx(manual_place, rel=1e-6)
    assert terms.total.item() == pytest.approx(manual_pick + manual_place, rel=1e-6)
    uniform = place_loss(torch.zeros(1, 5, 4, 3), torch.tensor([[0, 0]]), torch.tensor([0]))
    assert uniform.item() == pytest.approx(math.log(60), rel=1e-6)


def test_loss_decreases_on_a_tiny_synthetic_set(tmp_path: Path) -> None:
    # Without grounding maps the model must find the red piece and its hole from the pixels alone.
    source = SyntheticKitting(TINY, distractors=1, use_maps=False)
    config = TransporterTrainConfig(
        iterations=40, batch_size=4, lr=2e-3, log_every=5, checkpoint_every=40, augment=False
    )
    trainer = Trainer(TINY, config, source, tmp_path / "run", progress=False)
    trainer.run()
    losses = [row["loss"] for row in trainer.history]
    assert len(losses) == 8
    assert np.mean(losses[-2:]) < 0.75 * np.mean(losses[:2])
    assert trainer.history[-1]["pick_loss"] < 0.6 * trainer.history[0]["pick_loss"]


@pytest.mark.slow
def test_model_learns_pick_place_and_rotation_on_synthetic_kitting(tmp_path: Path) -> None:
    # About 30 s on two idle cores: the held-out scenes need the right pixel and the right rotation bin.
    config = TINY.replace(height=64, width=32, crop_size=16, widths=(8, 16, 32), correlation="fft")
    source = SyntheticKitting(config)
    schedule = TransporterTrainConfig(
        iterations=150, batch_size=8, lr=2e-3, log_every=10, checkpoint_every=150, augment=False
    )
    result = train(config, schedule, source, tmp_path / "run", progress=False)
    model, meta = load_model(result.model_path)
    assert meta["iteration"] == 150
    batch = source(np.random.default_rng(12345), 48)
    out = infer(model, batch.image, batch.pick_map, batch.place_map, batch.action_id, batch.relation_id)
    pick_ok = (out.pick_pixel - batch.pick_pixel).abs().amax(1) <= 1
    place_ok = (out.place_pixel - batch.place_pixel).abs().amax(1) <= 1
    rotation_ok = out.rotation_bin == batch.place_rotation_bin
    assert pick_ok.float().mean() >= 0.9
    assert place_ok.float().mean() >= 0.8
    assert rotation_ok.float().mean() >= 0.75  # chance is 1/4


def _weights(run: Path) -> dict[str, torch.Tensor]:
    model, _ = load_model(run)
    return model.state_dict()


def _metrics(run: Path) -> list[dict[str, str]]:
    with (run / "metrics.csv").open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "elapsed_s"} for row in csv.DictReader(handle)]


def test_resume_reproduces_uninterrupted_training(tmp_path: Path) -> None:
    source = SyntheticKitting(TINY, distractors=1)
    train(TINY, QUICK, source, tmp_path / "straight", progress=False)
    train(TINY, QUICK.replace(iterations=4), source, tmp_path / "split", progress=False)
    result = train(TINY, QUICK, source, tmp_path / "split", resume=True, progress=False)
    assert result.iterations == 6
    straight, split = _weights(tmp_path / "straight"), _weights(tmp_path / "split")
    assert straight.keys() == split.keys()
    for name in straight:
        assert torch.equal(straight[name], split[name]), name
    assert _metrics(tmp_path / "straight") == _metrics(tmp_path / "split")
    assert [row["iteration"] for row in _metrics(tmp_path / "split")] == ["2", "4", "6"]


def test_a_resumed_run_counts_each_stretch_at_its_own_threads(tmp_path: Path) -> None:
    """Its CPU cost: seconds x torch threads of each stretch, not the last stretch's threads for all."""
    from progport.pipeline.training.run import train_cpu_seconds

    source, run, before = SyntheticKitting(TINY, distractors=1), tmp_path / "run", torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        train(TINY, QUICK.replace(iterations=4), source, run, progress=False)
        first = load_model(run / "model.safetensors")[1]
        assert first["train_thread_seconds"] == pytest.approx(first["train_seconds"], abs=1e-3)
        torch.set_num_threads(2)
        train(TINY, QUICK, source, run, resume=True, progress=False)
    finally:
        torch.set_num_threads(before)
    last = load_model(run / "model.safetensors")[1]
    second = last["train_seconds"] - first["train_seconds"]
    assert second > 0
    assert last["train_thread_seconds"] == pytest.approx(first["train_seconds"] + 2 * second, abs=2e-3)
    assert train_cpu_seconds({**last, "processes": 2}) == pytest.approx(2 * last["train_thread_seconds"])
    older = {"train_seconds": 10.0, "torch_threads": 2, "processes": 1}  # saved before they were counted
    assert train_cpu_seconds(older) == 20.0


def test_run_folder_contents(tmp_path: Path) -> None:
    run = tmp_path / "run"
    result = train(
        TINY, QUICK, SyntheticKitting(TINY), run, progress=False, metadata={"tasks": ["synthetic"]}
    )
    assert {p.name for p in run.iterdir()} == {
        "run.json",
        "checkpoint.safetensors",
        "model.safetensors",
        "metrics.csv",
        "loss.png",
    }
    assert (run / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _, meta = load_model(run)
    assert meta["tasks"] == ["synthetic"] and meta["iteration"] == 6
    assert meta["last_loss"] == pytest.approx(result.last_loss)


def test_existing_runs_are_not_overwritten_and_resume_checks_settings(tmp_path: Path) -> None:
    run = tmp_path / "run"
    source = SyntheticKitting(TINY)
    with pytest.raises(ConfigError, match="nothing to resume"):
        Trainer(TINY, QUICK, source, run, resume=True, progress=False)
    train(TINY, QUICK.replace(iterations=3), source, run, progress=False)
    with pytest.raises(ConfigError, match="already holds a training run"):
        Trainer(TINY, QUICK, source, run, progress=False)
    with pytest.raises(ConfigError, match="lr"):
        Trainer(TINY, QUICK.replace(lr=1e-3), source, run, resume=True, progress=False)
    with pytest.raises(ConfigError, match="model config differs from the saved one in embed_dim"):
        Trainer(TINY.replace(embed_dim=8), QUICK, source, run, resume=True, progress=False)


def test_cooldown_lowers_the_learning_rate_linearly_over_the_last_iterations() -> None:
    schedule = TransporterTrainConfig(iterations=10, lr=1e-3, cooldown=4)
    rates = [schedule.lr_at(i) for i in range(10)]
    assert rates[:6] == [1e-3] * 6
    assert rates[6:] == pytest.approx([1e-3, 7.5e-4, 5e-4, 2.5e-4])
    assert all(TransporterTrainConfig(iterations=10, lr=1e-3).lr_at(i) == 1e-3 for i in range(10))
    assert TransporterTrainConfig.from_dict({"iterations": 10}).cooldown == 0  # runs saved before the field: constant
    with pytest.raises(ConfigError, match="cooldown must lie between 0 and the 10 iterations, got 11"):
        TransporterTrainConfig(iterations=10).replace(cooldown=11)


def test_the_trainer_steps_with_the_scheduled_rate_and_logs_it(tmp_path: Path) -> None:
    schedule = QUICK.replace(cooldown=4, log_every=1)
    train(TINY, schedule, SyntheticKitting(TINY), tmp_path / "run", progress=False)
    logged = [float(row["lr"]) for row in _metrics(tmp_path / "run")]
    assert logged == pytest.approx([schedule.lr_at(i) for i in range(6)])
    assert logged[0] == schedule.lr and logged[-1] == pytest.approx(schedule.lr / 4)


def test_a_resumed_run_may_add_a_cooldown_only_after_the_iterations_done(tmp_path: Path) -> None:
    source = SyntheticKitting(TINY, distractors=1)
    straight = QUICK.replace(iterations=8, cooldown=2)
    train(TINY, straight, source, tmp_path / "straight", progress=False)
    train(TINY, QUICK, source, tmp_path / "split", progress=False)  # 6 iterations at a constant rate
    with pytest.raises(ConfigError, match="would change from iteration 5, before the 6 already done"):
        Trainer(TINY, QUICK.replace(cooldown=1), source, tmp_path / "split", resume=True, progress=False)
    train(TINY, straight, source, tmp_path / "split", resume=True, progress=False)
    a, b = _weights(tmp_path / "straight"), _weights(tmp_path / "split")
    assert all(torch.equal(a[name], b[name]) for name in a)  # as if the cooldown had been planned
    with pytest.raises(ConfigError, match="would change from iteration 6, before the 8 already done"):
        Trainer(
            TINY, straight.replace(iterations=10), source, tmp_path / "split", resume=True, progress=False
        )


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message on machines without a GPU")
def test_cuda_without_a_gpu_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no CUDA GPU"):
        Trainer(TINY, QUICK, SyntheticKitting(TINY), tmp_path / "gpu", device="cuda", progress=False)
    with pytest.raises(ConfigError, match="unknown device 'tpu'"):
        Trainer(TINY, QUICK, SyntheticKitting(TINY), tmp_path / "tpu", device="tpu", progress=False)


def test_bad_batches_raise_data_errors(tmp_path: Path) -> None:
    def broken(rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        batch = SyntheticKitting(TINY)(rng, batch_size)
        return TransporterBatch(**{**batch.__dict__, "place_rotation_bin": batch.place_rotation_bin + 10})

    with pytest.raises(DataError, match="place_rotation_bin"):
        train(TINY, QUICK, broken, tmp_path / "run", progress=False)


def test_ctrl_c_checkpoints_the_finished_iteration_and_resume_continues_exactly(tmp_path: Path) -> None:
    source = SignallingSource(TINY, at=2, signum=signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        train(TINY, QUICK, source, tmp_path / "split", progress=False)
    _, meta = load_model(tmp_path / "split")
    assert meta["iteration"] == 2  # the interrupted iteration finished and was checkpointed
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    train(TINY, QUICK, SyntheticKitting(TINY, distractors=1), tmp_path / "split", resume=True, progress=False)
    train(TINY, QUICK, SyntheticKitting(TINY, distractors=1), tmp_path / "straight", progress=False)
    straight, split = _weights(tmp_path / "straight"), _weights(tmp_path / "split")
    assert all(torch.equal(straight[k], split[k]) for k in straight)


class PoisonedSource:
    """Synthetic kitting batches whose images turn NaN from batch number ``at`` on (a corrupt input)."""

    def __init__(self, config: TransporterConfig, at: int) -> None:
        self.inner, self.at, self.calls = SyntheticKitting(config, distractors=1), at, 0

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        self.calls += 1
        batch = self.inner(rng, batch_size)
        if self.calls >= self.at:
            batch = dataclasses.replace(batch, image=torch.full_like(batch.image, math.nan))
        return batch


def test_a_non_finite_loss_stops_training_and_keeps_the_last_checkpoint(tmp_path: Path) -> None:
    """Issue 27 item 12: a run whose loss turned NaN went on to write NaN checkpoints and exit 0."""
    run = tmp_path / "run"
    trainer = Trainer(TINY, QUICK, PoisonedSource(TINY, at=5), run, progress=False)
    with pytest.raises(DivergedError, match=r"loss is nan at iteration 5 .*checkpoint\.safetensors keeps"):
        trainer.run()
    saved = read_state(run / STATE_FILE)
    assert saved.header["counters"]["iteration"] == 3  # the checkpoint of iteration 3, not a NaN one
    assert all(bool(torch.isfinite(t).all()) for t in saved.tensors.values() if t.is_floating_point())
    model, meta = load_model(run)  # the model written with it is that of iteration 3 too
    assert meta["iteration"] == 3 and all(bool(torch.isfinite(p).all()) for p in model.parameters())
    with pytest.raises(DivergedError, match=r"iteration 1 \(.*no checkpoint was written"):
        Trainer(TINY, QUICK, PoisonedSource(TINY, at=1), tmp_path / "other", progress=False).run()


def test_a_training_state_whose_metadata_is_not_an_object(tmp_path: Path) -> None:
    """Issue 27 item 9: a resealed state whose run metadata is a list gave a TypeError on resume."""
    run = tmp_path / "run"
    Trainer(TINY, QUICK.replace(iterations=3), SyntheticKitting(TINY), run, progress=False).run()
    saved = read_state(run / STATE_FILE)
    for metadata in ([1, 2], 5):
        header = {**saved.header, "run": {**saved.header["run"], "metadata": metadata}}
        write_tensors(run / STATE_FILE, saved.tensors, "training-state", header)
        with pytest.raises(DataError, match="header field 'metadata' must be a JSON object"):
            read_state(run / STATE_FILE)
