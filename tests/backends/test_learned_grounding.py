"""The learned grounding: network shapes, targets from the simulator, deterministic resumable training,
sealed checkpoints, the frozen MiniLM encoder and the registered vision-only backend."""

from __future__ import annotations

import dataclasses
import signal
from pathlib import Path

import numpy as np
import pytest
import torch

from progport.backends import sealed
from progport.backends.grounding import GROUNDING, create_grounding
from progport.backends.grounding.learned import checkpoint
from progport.backends.grounding.learned.config import GroundingTrainConfig, NetConfig
from progport.backends.grounding.learned.model import GroundingNet
from progport.backends.grounding.learned.samples import SampleSet, concept_masks, make_sample, pool
from progport.backends.grounding.learned.trainer import (
    STATE_FILE,
    GroundingTrainer,
    choose_concepts,
    draw_batch,
    negative_affinity,
)
from progport.backends.grounding.segments import rgbd_segments, snap
from progport.backends.text.concepts import ConceptEmbedder, prompt_embeddings
from progport.backends.text.minilm import DIMENSION, MiniLMEncoder, verify_weights
from progport.core.records import Observation, Privileged
from progport.core.vocabulary import word_kinds
from progport.errors import ConfigError, DataError, DivergedError
from progport.tasks.env import TabletopEnv

TINY = NetConfig(widths=(8, 8), feature_dim=8, text_hidden=16, templates=("{}",))


@pytest.fixture(scope="module")
def states(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Observation, Privileged]]:
    """Four real train-split scenes of two tasks (colours, shapes, blocks, bowls, a box)."""
    cache = str(tmp_path_factory.mktemp("cache"))
    found = []
    for task in ("packing-shapes", "put-blocks-in-bowls"):
        env = TabletopEnv(task, split="train", cache_dir=cache, privileged=True)
        try:
            for seed in (0, 1):
                env.reset(seed=seed)
                found.append(env.current())
        finally:
            env.close()
    return found


@pytest.fixture(scope="module")
def encoder() -> MiniLMEncoder:
    return MiniLMEncoder.load("cpu")


@pytest.fixture(scope="module")
def samples(states: list[tuple[Observation, Privileged]]) -> SampleSet:
    return SampleSet.build(
        make_sample(obs, privileged, TINY.input_scale, TINY.output_scale) for obs, privileged in states
    )


def trainer(
    samples: SampleSet, encoder: MiniLMEncoder, out: Path, iterations: int, **settings: float
) -> GroundingTrainer:
    config = GroundingTrainConfig(iterations=iterations, batch_size=2, concepts_per_image=4, learning_rate=1e-2,
                         save_every=3, **settings)  # fmt: skip
    embed = lambda words: prompt_embeddings(encoder.encode, words, TINY.templates)  # noqa: E731
    return GroundingTrainer(samples, embed, TINY, config, out, progress=False)


def test_network_scores_every_concept_of_every_image() -> None:
    net = GroundingNet(TINY)
    rgb = torch.zeros(3, 320, 160, 3, dtype=torch.uint8)
    image = net.inputs(rgb, torch.zeros(3, 320, 160))
    assert image.shape == (3, 4, 320, 160) and TINY.output_scale == 4
    assert net(image, torch.randn(3, 5, DIMENSION)).shape == (3, 5, 80, 40)
    unstemmed = GroundingNet(TINY.model_copy(update={"stem_stride": 1, "input_scale": 2}))
    assert unstemmed(
        unstemmed.inputs(rgb[:, ::2, ::2], torch.zeros(3, 160, 80)), torch.randn(3, 2, DIMENSION)
    ).shape == (3, 2, 80, 40)
    finer = TINY.model_copy(update={"stem_depth": 2, "decode_stem": True})
    assert finer.output_scale == 2
    assert GroundingNet(finer)(image, torch.randn(3, 2, DIMENSION)).shape == (3, 2, 160, 80)
    # the new fields' defaults add no parameters: checkpoints saved before them load as they were
    assert (
        GroundingNet(TINY).state_dict().keys()
        == GroundingNet(NetConfig(**TINY.model_dump())).state_dict().keys()
    )
    with pytest.raises(ValueError, match="strided stem"):
        NetConfig(stem_stride=1, decode_stem=True)


def test_targets_are_the_oracles_concept_masks(states: list[tuple[Observation, Privileged]]) -> None:
    obs, privileged = states[2]  # put-blocks-in-bowls
    masks = concept_masks(privileged)
    assert {"block", "bowl"} <= set(masks)
    for word, mask in masks.items():
        ids = [oid for oid, info in privileged.objects.items() if word in info.concepts]
        assert np.array_equal(mask, np.isin(privileged.segm, ids))
    sample = make_sample(obs, privileged, 2, 4)
    assert sample.rgb.shape == (160, 80, 3) and sample.height.shape == (160, 80)
    block = sample.targets["block"]
    assert block.shape == (80, 40) and block.dtype == np.uint8
    assert np.allclose(block / 255.0, pool(masks["block"], 4), atol=1 / 255)


def test_pool_is_a_block_mean() -> None:
    array = np.arange(16, dtype=np.float32).reshape(4, 4)
    assert np.array_equal(pool(array, 2), [[2.5, 4.5], [10.5, 12.5]])


def test_batches_depend_on_seed_and_iteration_only(samples: SampleSet) -> None:
    table = np.eye(len(samples.vocabulary), DIMENSION, dtype=np.float32)
    config = GroundingTrainConfig(batch_size=3, concepts_per_image=4)
    first, again = draw_batch(samples, table, config, 7), draw_batch(samples, table, config, 7)
    assert all(torch.equal(getattr(first, f), getattr(again, f)) for f in ("rgb", "height", "text", "target"))
    assert not torch.equal(first.target, draw_batch(samples, table, config, 8).target)
    assert first.text.shape == (3, 4, DIMENSION) and first.target.shape == (3, 4, 80, 40)
    assert float(first.target.max()) <= 1.0 and (first.target.sum(dim=(-2, -1)) > 0).any()


def test_absent_negatives_follow_text_similarity(samples: SampleSet) -> None:
    vocabulary = samples.vocabulary
    present = sorted(samples.targets[2])  # a put-blocks-in-bowls scene
    absent = [w for w in vocabulary if w not in present]
    anchor, twin = present[0], absent[-1]
    table = np.eye(len(vocabulary), DIMENSION, dtype=np.float32)
    table[vocabulary.index(twin)] = table[vocabulary.index(anchor)] + 0.01  # its nearest word by far
    assert negative_affinity(table, 0.0) is None
    near = negative_affinity(table, 0.02)
    assert near is not None and near.shape == (len(vocabulary),) * 2
    config = GroundingTrainConfig(concepts_per_image=len(present) + 3, negatives=3)
    rng = np.random.default_rng(0)
    closeness = near[vocabulary.index(anchor)]
    drawn = [choose_concepts(rng, anchor, present, samples, config, closeness) for _ in range(10)]
    assert all(words[0] == anchor and twin in words[-3:] for words in drawn)  # its neighbour, every time
    sharp = negative_affinity(table, 1e-4)  # weights of the far words underflow to 0: still three draws
    assert sharp is not None
    assert (
        choose_concepts(rng, anchor, present, samples, config, sharp[vocabulary.index(anchor)])[-3:]
        == [twin] * 3
    )
    uniform = [w for _ in range(10) for w in choose_concepts(rng, anchor, present, samples, config)[-3:]]
    assert uniform.count(twin) < 10 and set(uniform) <= set(absent)
    hard = GroundingTrainConfig(batch_size=3, concepts_per_image=4, negative_temperature=0.05)
    first = draw_batch(samples, table, hard, 7, negative_affinity(table, 0.05))
    again = draw_batch(samples, table, hard, 7, negative_affinity(table, 0.05))
    assert torch.equal(first.target, again.target) and torch.equal(first.text, again.text)


def test_focus_draws_the_worst_grounded_words_as_anchors(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    table = np.eye(len(samples.vocabulary), DIMENSION, dtype=np.float32)
    focus = np.full(len(samples.vocabulary), 1e-9)
    focus[3] = 1.0
    config = GroundingTrainConfig(batch_size=6, concepts_per_image=4)
    assert draw_batch(samples, table, config, 0, focus=focus).anchors == (3,) * 6
    assert len(set(draw_batch(samples, table, config, 0).anchors)) > 1
    run = trainer(samples, encoder, tmp_path, 4, anchor_focus=1.0)
    run.run()
    drawn = run.word_loss != 1.0  # each drawn anchor's running loss moved from 1 toward its measured loss
    assert 0 < drawn.sum() <= 8 and np.all(np.abs(run.word_loss[drawn] - 1.0) < 0.5)


def test_training_lowers_the_loss(samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path) -> None:
    run = trainer(samples, encoder, tmp_path, 40)
    run.run()
    assert np.mean(run.losses[-5:]) < 0.7 * np.mean(run.losses[:5])
    assert (tmp_path / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "settings", [{}, {"anchor_focus": 2.0, "negative_temperature": 0.1}], ids=["uniform", "focused"]
)
def test_resumed_training_equals_uninterrupted(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path, settings: dict[str, float]
) -> None:
    whole = trainer(samples, encoder, tmp_path / "whole", 6, **settings)
    whole.run()
    part = trainer(samples, encoder, tmp_path / "part", 6, **settings)
    part.run(until=3)  # stops as an interrupted run would (the learning-rate schedule spans all 6)
    rest = trainer(samples, encoder, tmp_path / "part", 6, **settings)
    rest.resume()
    assert rest.iteration == 3
    rest.run()
    assert rest.losses == whole.losses and np.array_equal(rest.word_loss, whole.word_loss)
    for name, value in whole.net.state_dict().items():
        assert torch.equal(value, rest.net.state_dict()[name]), name


def test_resume_with_other_settings_is_refused(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    trainer(samples, encoder, tmp_path, 3).run()
    other = GroundingTrainer(samples, lambda w: np.zeros((len(w), DIMENSION), np.float32), TINY,
                             GroundingTrainConfig(iterations=6, batch_size=4), tmp_path, progress=False)  # fmt: skip
    with pytest.raises(ConfigError, match="different train"):
        other.resume()


def test_resuming_for_fewer_iterations_than_done_is_refused(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    trainer(samples, encoder, tmp_path, 6).run(until=4)
    with pytest.raises(ConfigError, match="has done 4 iterations, more than --iters 3"):
        trainer(samples, encoder, tmp_path, 3).resume()  # it trained nothing and reported 4 before
    again = trainer(samples, encoder, tmp_path, 4)
    again.resume()  # as many as done: allowed, nothing left to train
    assert again.iteration == 4


def test_the_run_check_refuses_fewer_iterations_before_any_demo_is_read(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    from progport.pipeline.learned_grounding.train import GroundingTrainRunConfig, check_grounding_run_folder

    trainer(samples, encoder, tmp_path, 6).run(until=4)
    # --data names nothing: the refusal comes before demos are generated or samples built
    config = GroundingTrainRunConfig(tasks=("packing-shapes",), out=tmp_path, data=tmp_path / "none",
                                     iterations=3, resume=True)  # fmt: skip
    with pytest.raises(ConfigError, match="has done 4 iterations, more than --iters 3"):
        check_grounding_run_folder(config)
    check_grounding_run_folder(config.model_copy(update={"iterations": 4}))


def test_fine_tuning_starts_from_a_checkpoint_and_records_it(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    start = trainer(samples, encoder, tmp_path / "start", 3).run().model_path
    config = GroundingTrainConfig(iterations=2, batch_size=2, concepts_per_image=4, negative_temperature=0.1)
    embed = lambda words: prompt_embeddings(encoder.encode, words, TINY.templates)  # noqa: E731
    tuned = GroundingTrainer(samples, embed, TINY, config, tmp_path / "tuned", progress=False, init=start)
    for name, value in checkpoint.load(start).net.state_dict().items():
        assert torch.equal(value, tuned.net.state_dict()[name]), name
    result = tuned.run()
    init = checkpoint.load(result.model_path).metadata["init"]
    assert init["checkpoint"] == str(start) and len(init["sha256"]) == 64
    fresh = GroundingTrainer(samples, embed, TINY, config, tmp_path / "tuned", progress=False)
    with pytest.raises(ConfigError, match="different init"):
        fresh.resume()  # the same folder, not started from that checkpoint
    wider = TINY.model_copy(update={"feature_dim": 12})
    with pytest.raises(ConfigError, match="network settings differ"):
        GroundingTrainer(samples, embed, wider, config, tmp_path / "other", progress=False, init=start)


def test_checkpoint_round_trip_and_damage(samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path) -> None:
    run = trainer(samples, encoder, tmp_path, 3)
    result = run.run()
    loaded = checkpoint.load(result.model_path)
    assert set(loaded.embeddings) == {w.replace("_", " ") for w in samples.vocabulary}
    for name, value in run.net.state_dict().items():
        assert torch.equal(value, loaded.net.state_dict()[name])
    data = bytearray(result.model_path.read_bytes())
    data[-3] ^= 0xFF
    damaged = tmp_path / "damaged.safetensors"
    damaged.write_bytes(bytes(data))
    with pytest.raises(DataError, match="corrupt"):
        checkpoint.load(damaged)
    with pytest.raises(DataError, match="not a progport grounding"):
        checkpoint.load(tmp_path / STATE_FILE)
    with pytest.raises(ConfigError, match="not found"):
        checkpoint.load(tmp_path / "missing.safetensors")


def test_minilm_embeddings_are_unit_deterministic_and_meaningful(encoder: MiniLMEncoder) -> None:
    vectors = encoder.encode(["red", "red", "blue", "hammer"])
    assert vectors.shape == (4, DIMENSION) and vectors.dtype == np.float32
    assert np.allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-5)
    assert np.array_equal(vectors[0], vectors[1])
    assert vectors[0] @ vectors[2] > vectors[0] @ vectors[3]  # colours are nearer each other than a tool


def test_minilm_weights_are_checked_before_loading(tmp_path: Path) -> None:
    (tmp_path / "model.safetensors").write_bytes(b"\0" * 100)
    with pytest.raises(DataError, match="100 bytes"):
        verify_weights(tmp_path)
    with pytest.raises(DataError, match="missing"):
        verify_weights(tmp_path / "nothing")


def test_known_concepts_never_load_the_encoder() -> None:
    loads: list[int] = []

    def load() -> object:
        loads.append(1)
        return lambda texts: np.ones((len(texts), 3), np.float32)

    embedder = ConceptEmbedder(("{}",), load, {"red": np.asarray([1.0, 0.0, 0.0])})  # type: ignore[arg-type]
    assert embedder(["red"]).shape == (1, 3) and not loads
    embedder(["alarm_clock", "alarm clock"])
    assert len(loads) == 1 and "alarm clock" in embedder.known()
    with pytest.raises(ConfigError, match="empty"):
        embedder(["_"])


def test_backend_is_registered_vision_only_and_grounds_pixels(
    samples: SampleSet, encoder: MiniLMEncoder, states: list[tuple[Observation, Privileged]], tmp_path: Path
) -> None:
    model = trainer(samples, encoder, tmp_path, 2).run().model_path
    assert not GROUNDING.get("learned").privileged
    grounding = create_grounding("learned", {"checkpoint": tmp_path})
    obs = states[0][0]
    mask = grounding.ground(obs, "square")  # type: ignore[call-arg]
    assert mask.shape == obs.height.shape and mask.dtype == np.float32
    assert mask.min() >= 0.0 and mask.max() <= 1.0
    assert np.array_equal(mask, create_grounding("learned", {"checkpoint": model}).ground(obs, "square"))  # type: ignore[call-arg]
    raw = create_grounding("learned", {"checkpoint": model, "snap": False}).ground(obs, "square")  # type: ignore[call-arg]
    labels = rgbd_segments(obs)
    assert not np.array_equal(raw, mask) and np.array_equal(snap(raw[None], labels)[0], mask)
    with pytest.raises(ConfigError, match="scene_map"):
        create_grounding("learned", {"scene_map": "nowhere"})
    # averaged over the four training flips, the masks flip with the image (the bare network's do not)
    mirrored = dataclasses.replace(obs, rgb=obs.rgb[::-1].copy(), height=obs.height[::-1].copy())
    unsnapped = create_grounding("learned", {"checkpoint": model, "snap": False})
    raw = unsnapped.ground(obs, "block")  # type: ignore[call-arg]
    averaged = create_grounding("learned", {"checkpoint": model, "snap": False, "flip_average": True})
    mean = averaged.ground(obs, "block")  # type: ignore[call-arg]
    assert np.allclose(averaged.ground(mirrored, "block")[::-1], mean, atol=1e-5)  # type: ignore[call-arg]
    bare = unsnapped.ground(mirrored, "block")  # type: ignore[call-arg]
    assert not np.allclose(bare[::-1], raw, atol=1e-3) and not np.allclose(mean, raw, atol=1e-3)


def test_contrast_scores_a_word_against_the_seen_words_of_its_kind(
    samples: SampleSet, encoder: MiniLMEncoder, states: list[tuple[Observation, Privileged]], tmp_path: Path
) -> None:
    model = trainer(samples, encoder, tmp_path, 2).run().model_path
    plain = create_grounding("learned", {"checkpoint": model, "snap": False, "contrast": []})
    rival = create_grounding("learned", {"checkpoint": model, "snap": False, "contrast": ["shape"]})
    seen = {w for w in samples.vocabulary if word_kinds().get(w) == "shape"}
    assert len(seen) >= 3 and rival.grounder.rivals("square") == sorted(seen - {"square"})  # type: ignore[attr-defined]
    assert rival.grounder.rivals("hexagon") == sorted(seen) and rival.grounder.rivals("block") == []  # type: ignore[attr-defined]
    obs = states[0][0]
    words = sorted(seen)
    odds = [p / (1.0 - p) for p in (plain.ground(obs, w).astype(np.float64) for w in words)]  # type: ignore[call-arg]
    contrasted = [rival.ground(obs, w) for w in words]  # type: ignore[call-arg]
    # the softmax over the background and the seen shapes: each word's share of 1 + the sum of the odds
    for own, mask in zip(odds, contrasted, strict=True):
        assert np.allclose(mask, own / (1.0 + sum(odds)), atol=1e-5)
    assert np.all(sum(contrasted) <= 1.0 + 1e-5) and np.any(sum(plain.ground(obs, w) for w in words) > 1.0)  # type: ignore[call-arg]
    # words of no kind, or of a kind not contrasted, keep the plain mask bit for bit
    for word in ("block", "red"):
        assert np.array_equal(rival.ground(obs, word), plain.ground(obs, word))  # type: ignore[call-arg]
    with pytest.raises(ConfigError, match="unknown word kind 'size'"):
        create_grounding("learned", {"contrast": ["size"]})


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_saves_the_state_then_stops(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path, signum: int
) -> None:
    run = trainer(samples, encoder, tmp_path, 6)
    original = run.step

    def step_then_signal() -> float:
        loss = original()
        if run.iteration == 0:
            signal.raise_signal(signum)  # arrives mid-run, as Ctrl-C or `kill` would
        return loss

    run.step = step_then_signal  # type: ignore[method-assign]
    before = signal.getsignal(signum)
    with pytest.raises(KeyboardInterrupt):
        run.run()
    again = trainer(samples, encoder, tmp_path, 6)
    again.resume()
    assert again.iteration == 1 and len(again.losses) == 1
    assert signal.getsignal(signum) == before  # the run's handler is gone again


def test_shipped_checkpoint_learned_only_train_split_concepts_of_the_basic_tasks() -> None:
    from progport.core.vocabulary import test_only_words
    from progport.tasks.registry import BASIC_TASKS

    shipped = checkpoint.load()
    assert shipped.path == checkpoint.SHIPPED and shipped.path.stat().st_size < 5_000_000
    assert sorted(shipped.metadata["tasks"]) == sorted(BASIC_TASKS)
    vocabulary = set(shipped.metadata["vocabulary"])
    # "ring" is the towers-of-hanoi disk in the train split too (the lexicon bootstraps it for that reason)
    assert vocabulary & test_only_words() == {"ring"}
    assert {"block", "bowl", "box", "blue", "yellow", "letter", "alarm_clock"} <= vocabulary


def test_a_non_finite_loss_stops_training_and_keeps_the_last_state(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    """Issue 27 item 12: NaN settings trained to a NaN checkpoint with exit 0; now training stops at the
    first non-finite loss and the last state written stays as it was."""
    trainer(samples, encoder, tmp_path, 6).run(until=3)
    state, model = (tmp_path / STATE_FILE).read_bytes(), (tmp_path / checkpoint.MODEL_FILE).read_bytes()
    config = GroundingTrainConfig(iterations=6, batch_size=2, concepts_per_image=4, learning_rate=1e-2, save_every=3)
    broken = lambda words: np.full((len(words), DIMENSION), np.nan, np.float32)  # noqa: E731
    rest = GroundingTrainer(samples, broken, TINY, config, tmp_path, progress=False)
    rest.resume()
    with pytest.raises(DivergedError, match=rf"loss is nan at iteration 4 .*{STATE_FILE} keeps the last"):
        rest.run()
    assert (tmp_path / STATE_FILE).read_bytes() == state
    assert (tmp_path / checkpoint.MODEL_FILE).read_bytes() == model
    fresh = GroundingTrainer(samples, broken, TINY, config, tmp_path / "fresh", progress=False)
    with pytest.raises(DivergedError, match=r"iteration 1 \(.*no checkpoint was written before it"):
        fresh.run()


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"metadata": [1, 2]}, "'metadata' must be a JSON object, not list"),
        ({"metadata": 5}, "'metadata' must be a JSON object, not int"),
        ({"metadata": {"vocabulary": 5}}, "'metadata.vocabulary' must be a list of strings, not int"),
        ({"concepts": 5}, "'concepts' must be a list of strings"),
        ({"config": [1]}, "'config' must be a JSON object, not list"),
    ],
)
def test_hand_made_checkpoint_headers_of_the_wrong_type(
    tmp_path: Path, change: dict[str, object], field: str
) -> None:
    """Issue 27 item 9: a valid-looking (resealed) file whose header fields have other types gave a
    TypeError traceback; now one DataError names the file and the field."""
    path = tmp_path / "model.safetensors"
    words = ["red", "block"]
    table = {w: np.ones(DIMENSION, np.float32) for w in words}
    checkpoint.save(path, GroundingNet(TINY), table, {"vocabulary": words})
    assert checkpoint.load(path).metadata == {"vocabulary": words}
    tensors, header = sealed.read_tensors(path, checkpoint.FORMAT, "model")
    sealed.write_tensors(path, tensors, checkpoint.FORMAT, "model", {**header, **change})
    with pytest.raises(DataError, match=field) as caught:
        checkpoint.load(path)
    assert str(path) in str(caught.value)


def test_a_training_state_whose_run_is_not_an_object(
    samples: SampleSet, encoder: MiniLMEncoder, tmp_path: Path
) -> None:
    trainer(samples, encoder, tmp_path, 3).run()
    tensors, header = sealed.read_tensors(tmp_path / STATE_FILE, checkpoint.FORMAT, "training-state")
    state = tmp_path / STATE_FILE
    sealed.write_tensors(state, tensors, checkpoint.FORMAT, "training-state", {**header, "run": 5})
    with pytest.raises(DataError, match="header field 'run' must be a JSON object, not int"):
        trainer(samples, encoder, tmp_path, 3).resume()
