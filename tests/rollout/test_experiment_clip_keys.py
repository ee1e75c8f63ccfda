"""``progport experiment`` keys a model trained with CLIP weights by what the weights file holds, not by
its name (issue 31): once the builtin stand-in (or a file under the same path) is replaced, the maskclip
and cliport-clip models are trained again instead of silently reused. Models without CLIP keep their
folders. Planned only, no training (fast)."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest

from progport.backends.grounding.maskclip.builtin import FILE_NAME, WEIGHTS_DIR, builtin_available
from progport.pipeline.experiments.config import ExperimentConfig
from progport.pipeline.experiments.plan import plan
from progport.pipeline.experiments.tables import TABLES

SPEC = TABLES.get("zero-shot")


def _config(out: Path, clip: Path | str) -> ExperimentConfig:
    """progport trained with maskclip on ``clip`` and the cliport baselines (MiniLM, and CLIP towers on ``clip``)."""
    return ExperimentConfig.build(
        table="zero-shot",
        out=out,
        tasks=("packing-shapes",),
        settings=("single",),
        groundings=({"name": "maskclip", "options": {"device": "cpu", "checkpoint": str(clip)}},),
        clip_weights=True,
        clip_checkpoint=Path(clip),
    )


def _folders(config: ExperimentConfig) -> dict[str, str]:
    return {cell.training.method: cell.training.folder(config).name for cell in plan(config, SPEC)}


def _weights(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def test_clip_weights_key_their_models_by_content_not_name(tmp_path: Path) -> None:
    first = _folders(_config(tmp_path, _weights(tmp_path / "a" / "clip.safetensors", b"weights one")))
    other = _folders(_config(tmp_path, _weights(tmp_path / "b" / "clip.safetensors", b"weights two")))
    moved = _folders(_config(tmp_path, _weights(tmp_path / "c" / "renamed.pt", b"weights one")))
    assert set(first) == {"progport", "cliport", "cliport-clip"}
    for method in ("progport", "cliport-clip"):  # the two that read CLIP
        assert first[method] != other[method], method  # other bytes: another model
        assert first[method] == moved[method], method  # the same bytes elsewhere: the same model
    assert first["cliport"] == other["cliport"] == "cliport-none-single-100d-a2fbd166a6"  # MiniLM: no CLIP
    # the same path with replaced weights (what replacing the stand-in does) trains again
    _weights(tmp_path / "a" / "clip.safetensors", b"weights three")
    again = _folders(_config(tmp_path, tmp_path / "a" / "clip.safetensors"))
    assert again["progport"] != first["progport"] and again["cliport-clip"] != first["cliport-clip"]


@pytest.mark.skipif(not builtin_available(), reason="this install ships no stand-in CLIP")
def test_builtin_is_keyed_by_the_standin_file(tmp_path: Path) -> None:
    copy = tmp_path / "standin-copy.safetensors"
    shutil.copyfile(WEIGHTS_DIR / FILE_NAME, copy)
    builtin = _folders(_config(tmp_path, "builtin"))
    assert builtin == _folders(_config(tmp_path, copy))  # the word stands for the file it loads
    changed = _weights(tmp_path / "standin-next.safetensors", copy.read_bytes() + b" ")
    replaced = _folders(_config(tmp_path, changed))
    assert builtin["progport"] != replaced["progport"] and builtin["cliport-clip"] != replaced["cliport-clip"]


def test_a_learned_grounding_file_keys_its_models_by_content(tmp_path: Path) -> None:
    def folder(checkpoint: Path) -> str:
        learned = {"name": "learned", "options": {"checkpoint": str(checkpoint), "device": "cpu"}}
        config = ExperimentConfig.build(
            table="zero-shot", out=tmp_path, tasks=("packing-shapes",), settings=("single",),
            methods=("progport",), groundings=(learned,),
        )  # fmt: skip
        (cell,) = plan(config, SPEC)
        return cell.training.folder(config).name

    first = folder(_weights(tmp_path / "g" / "model.safetensors", b"grounding one"))
    assert first == folder(_weights(tmp_path / "copy" / "model.safetensors", b"grounding one"))
    assert folder(tmp_path / "copy") == folder(tmp_path / "g")  # a run folder by its model.safetensors
    _weights(tmp_path / "g" / "model.safetensors", b"grounding retrained")
    assert folder(tmp_path / "g" / "model.safetensors") != first  # retrained in place: trained again


def test_model_folder_names_are_stable(tmp_path: Path) -> None:
    # pinned: a folder's name changes only when what it trains does (these since 2026-12-25, when the
    # model it builds, defaults included, joined the key, less what a baseline sets itself), so an
    # experiment finds its models again
    learned = {"name": "learned", "options": {"checkpoint": "/g/model.safetensors", "device": "cpu"}}
    config = ExperimentConfig.build(
        table="zero-shot", out=tmp_path, tasks=("packing-shapes",), groundings=({"name": "oracle"}, learned)
    )
    assert sorted({cell.training.folder(config).name for cell in plan(config, SPEC)}) == [
        "cliport-none-multi-100d-a2fbd166a6",
        "cliport-none-single-100d-a2fbd166a6",
        "progport-learned-multi-100d-1e851987e4",
        "progport-learned-single-100d-1e851987e4",
        "progport-oracle-multi-100d-a8b9410b0e",
        "progport-oracle-single-100d-a8b9410b0e",
    ]


def test_a_progport_default_does_not_move_a_baselines_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The baseline sets its own place gate, so progport's default for it is not in the baseline's key."""
    from progport.backends.action.transporter import config as transporter_config

    config = ExperimentConfig.build(
        table="zero-shot", out=tmp_path, tasks=("packing-shapes",), settings=("single",), groundings=({"name": "oracle"},)
    )
    before = {cell.training.method: cell.training.folder(config).name for cell in plan(config, SPEC)}
    chosen = transporter_config.profile("cpu-small")
    other = chosen.model.replace(place_gate="suction" if chosen.model.place_gate == "object" else "object")
    changed = dataclasses.replace(chosen, model=other)
    monkeypatch.setattr(transporter_config, "profile", lambda name: changed if name == "cpu-small" else chosen)
    after = {cell.training.method: cell.training.folder(config).name for cell in plan(config, SPEC)}
    assert after["cliport"] == before["cliport"]
    assert after["progport"] != before["progport"]  # progport's model did change
