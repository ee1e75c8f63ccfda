"""Loading CLIP weights for MaskCLIP offline: checkpoint round trips, env var, corrupt files, messages."""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import open_clip
import pytest
import torch
from safetensors.torch import save_file

from progport.backends.grounding.maskclip.checkpoint import (
    ARCHITECTURE_KEY,
    read_architecture,
    save_clip_checkpoint,
)
from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, MaskCLIPConfig
from progport.backends.grounding.maskclip.loading import check_model_name, load_clip, missing_weights_message
from progport.errors import ConfigError, DataError, UnknownNameError
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

MISSING = "MaskCLIP needs CLIP weights: pass --clip-checkpoint PATH or set PROGPORT_CLIP_CHECKPOINT ("


@pytest.fixture(autouse=True)
def no_env_checkpoint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(CHECKPOINT_ENV, raising=False)


def same_weights(a: torch.nn.Module, b: torch.nn.Module, atol: float = 0.0) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.allclose(sa[k].float(), sb[k].float(), atol=atol) for k in sa)


@pytest.mark.parametrize("kind", ["vit", "resnet"])
@pytest.mark.parametrize("suffix", [".safetensors", ".pt", ".bin"])
def test_checkpoint_round_trip_by_option(tmp_path: Path, kind: str, suffix: str) -> None:
    model = tiny_clip(kind, seed=3)
    path = tmp_path / f"tiny{suffix}"
    if suffix == ".safetensors":
        save_file(model.state_dict(), str(path))
    else:
        torch.save(model.state_dict(), path)
    loaded = load_clip(MaskCLIPConfig(architecture=tiny_architecture(kind), clip_checkpoint=path))
    assert same_weights(loaded.model, model)
    assert not loaded.model.training and loaded.source.origin == "option checkpoint"
    assert loaded.tokenizer(["a photo of a blue block."]).shape == (1, 77)


def test_checkpoint_from_environment_variable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model = tiny_clip("vit", seed=4)
    path = tmp_path / "env.safetensors"
    save_file(model.state_dict(), str(path))
    monkeypatch.setenv(CHECKPOINT_ENV, str(path))
    loaded = load_clip(MaskCLIPConfig(architecture=tiny_architecture("vit")))
    assert same_weights(loaded.model, model) and loaded.source.origin == f"${CHECKPOINT_ENV}"
    # an explicit option wins over the environment variable
    other = tmp_path / "other.pt"
    torch.save(tiny_clip("vit", seed=5).state_dict(), other)
    assert load_clip(
        MaskCLIPConfig(architecture=tiny_architecture("vit"), checkpoint=other)
    ).source.value == str(other)


@pytest.mark.parametrize("kind", ["vit", "resnet"])
def test_self_describing_checkpoint_needs_no_architecture_option(tmp_path: Path, kind: str) -> None:
    model = tiny_clip(kind, seed=7)
    path = tmp_path / "tiny.safetensors"
    save_clip_checkpoint(model, path, tiny_architecture(kind))
    assert read_architecture(path) == json.loads(json.dumps(tiny_architecture(kind)))
    loaded = load_clip(MaskCLIPConfig(clip_checkpoint=path))  # clip_model keeps its ViT-B/16 default
    assert same_weights(loaded.model, model)


def test_bad_architecture_metadata(tmp_path: Path) -> None:
    path = tmp_path / "bad.safetensors"
    save_file(tiny_clip("vit", seed=0).state_dict(), str(path), metadata={ARCHITECTURE_KEY: "{not json"})
    with pytest.raises(DataError, match="is not JSON"):
        load_clip(MaskCLIPConfig(checkpoint=path))
    save_file(tiny_clip("vit", seed=0).state_dict(), str(path), metadata={ARCHITECTURE_KEY: "[1, 2]"})
    with pytest.raises(DataError, match="not a JSON object"):
        load_clip(MaskCLIPConfig(checkpoint=path))


def test_wrapped_training_checkpoint_with_module_prefix(tmp_path: Path) -> None:
    model = tiny_clip("vit", seed=6)
    wrapped = {"epoch": 3, "state_dict": {f"module.{k}": v for k, v in model.state_dict().items()}}
    torch.save(wrapped, tmp_path / "epoch_3.pt")
    loaded = load_clip(
        MaskCLIPConfig(architecture=tiny_architecture("vit"), checkpoint=tmp_path / "epoch_3.pt")
    )
    assert same_weights(loaded.model, model)


def traced_openai_file(tmp_path: Path, kind: str) -> tuple[Path, open_clip.CLIP]:
    """A TorchScript archive of a tiny CLIP, as OpenAI ships theirs (64-wide heads, no causal-mask buffer)."""
    architecture = tiny_architecture(kind)
    architecture["vision_cfg"]["head_width"] = 64  # OpenAI files imply 64-wide heads
    model = open_clip.CLIP(**architecture).eval()
    mask = model.attn_mask
    del model._buffers["attn_mask"]  # OpenAI's archives keep the causal mask out of the state dict
    model.attn_mask = mask
    image, text = torch.ones(1, 3, 224, 224), torch.zeros(1, 77, dtype=torch.long)
    path = tmp_path / f"{kind}-tiny.pt"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace_module(model, {"encode_image": (image,), "encode_text": (text,)})
        torch.jit.save(traced, str(path))
    return path, model


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["vit", "resnet"])
def test_openai_torchscript_file(tmp_path: Path, kind: str) -> None:
    """An OpenAI-style TorchScript archive loads by its tensors alone: the architecture comes from their shapes."""
    path, model = traced_openai_file(tmp_path, kind)
    loaded = load_clip(MaskCLIPConfig(clip_model="ViT-B-16-quickgelu", checkpoint=path))
    assert same_weights(loaded.model, model)
    with torch.no_grad():
        image = torch.rand(1, 3, 224, 224, generator=torch.Generator().manual_seed(0))
        assert torch.allclose(loaded.model.encode_image(image), model.encode_image(image), atol=1e-5)
    assert loaded.tokenizer(["a blue block"]).shape == (1, 77)


def test_torchscript_archive_that_is_not_clip(tmp_path: Path) -> None:
    path = tmp_path / "linear.pt"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(path))
    with pytest.raises(DataError, match=r"linear\.pt lacks '[a-z0-9_.]+': not a CLIP checkpoint"):
        load_clip(MaskCLIPConfig(checkpoint=path))


class Payload:
    """Unpickling this would run code (create a file): no loading path may do it."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (Path.touch, (str(self.marker),))


@pytest.mark.parametrize("name", ["payload.pt", "payload.bin", "payload.pth"])
def test_no_path_unpickles_python_objects(tmp_path: Path, name: str) -> None:
    marker = tmp_path / "pwned"
    torch.save({"visual.proj": Payload(marker)}, tmp_path / name)
    with pytest.raises(DataError, match="not a weights-only torch file"):
        load_clip(MaskCLIPConfig(architecture=tiny_architecture("vit"), checkpoint=tmp_path / name))
    assert not marker.exists()


def test_missing_weights_message_is_exact(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as caught:
        load_clip(MaskCLIPConfig(), builtin=tmp_path)  # an install without the builtin stand-in
    assert str(caught.value) == missing_weights_message("ViT-B-16-quickgelu")
    assert str(caught.value).startswith(MISSING)
    assert "never downloads" in str(caught.value)


def test_empty_environment_variable_counts_as_unset(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(CHECKPOINT_ENV, "  ")
    with pytest.raises(ConfigError, match="MaskCLIP needs CLIP weights"):
        load_clip(MaskCLIPConfig(clip_model="RN50-quickgelu"), builtin=tmp_path)


def test_missing_file_names_its_origin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CHECKPOINT_ENV, str(tmp_path / "nowhere.safetensors"))
    with pytest.raises(
        DataError, match=r"nowhere\.safetensors \(from \$PROGPORT_CLIP_CHECKPOINT\) does not exist"
    ):
        load_clip(MaskCLIPConfig())


class NotATensor:
    """A pickled Python object: ``torch.load(weights_only=True)`` must refuse to build it."""


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("truncated.safetensors", None, "cannot read CLIP checkpoint"),
        ("garbage.pt", b"\x00not a torch file at all" * 10, "cannot read CLIP checkpoint"),
        ("garbage.safetensors", b"\xff" * 64, "cannot read CLIP checkpoint"),
        ("object.pt", "object", "cannot read CLIP checkpoint"),
        ("numbers.pt", "numbers", "not a tensor"),
        ("weights.ckpt", b"x", "expected one of .safetensors, .pt, .pth, .bin"),
    ],
)
def test_corrupt_or_unsupported_files_are_data_errors(
    tmp_path: Path, name: str, content: bytes | str | None, message: str
) -> None:
    path = tmp_path / name
    if content is None:
        save_file(tiny_clip("vit", seed=0).state_dict(), str(path))
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif content == "object":
        torch.save({"visual.proj": NotATensor()}, path)
    elif content == "numbers":
        torch.save({"visual.proj": 3}, path)
    else:
        assert isinstance(content, bytes)
        path.write_bytes(content)
    with pytest.raises(DataError, match=message):
        load_clip(MaskCLIPConfig(architecture=tiny_architecture("vit"), checkpoint=path))


def test_checkpoint_of_another_architecture_is_explained(tmp_path: Path) -> None:
    path = tmp_path / "resnet.safetensors"
    save_file(tiny_clip("resnet", seed=0).state_dict(), str(path))
    with pytest.raises(
        DataError, match=r"does not fit model 'architecture'.*missing keys.*looks like a CLIP ResNet"
    ):
        load_clip(MaskCLIPConfig(architecture=tiny_architecture("vit"), checkpoint=path))


def test_a_model_that_is_no_clip_is_not_said_to_look_like_one(tmp_path: Path) -> None:
    # Issue 27, round 3: `clip eval GROUNDING-RUN` said the grounding model "looks like a CLIP ViT".
    path = tmp_path / "model.safetensors"
    save_file({"model.down.0.0.weight": torch.zeros(2, 2)}, str(path))
    with pytest.raises(DataError, match=r"holds no image tower \(visual\.\*\): not a CLIP") as caught:
        load_clip(MaskCLIPConfig(architecture=tiny_architecture("vit"), checkpoint=path))
    assert "looks like" not in str(caught.value)


def test_unknown_model_and_device(tmp_path: Path) -> None:
    with pytest.raises(UnknownNameError, match="did you mean 'ViT-B-16-quickgelu'"):
        check_model_name("ViT-B-61-quickgelu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="no CUDA GPU"):
            load_clip(MaskCLIPConfig(checkpoint=tmp_path / "x.safetensors", device="cuda"))


@pytest.mark.parametrize("tag", ["openai", "opnai", "laion2b_s34b_b88k", "hf-hub:timm/x"])
def test_pretrained_tags_are_refused_at_once(tag: str) -> None:
    """Issue 27: progport never downloads; a tag took 52 s to fail without a network."""
    started = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"pretrained '{tag}' is not a local file.*local checkpoint path"):
        MaskCLIPConfig(pretrained=tag)
    assert time.perf_counter() - started < 1.0


def test_a_pretrained_local_file_is_read_as_a_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "tiny.safetensors"
    save_file(tiny_clip("vit", seed=0).state_dict(), str(path))
    loaded = load_clip(MaskCLIPConfig(architecture=tiny_architecture("vit"), pretrained=str(path)))
    assert loaded.source.kind == "checkpoint" and loaded.source.value == str(path)


def test_bad_architecture_config(tmp_path: Path) -> None:
    path = tmp_path / "x.pt"
    torch.save({"a": torch.zeros(1)}, path)
    with pytest.raises(ConfigError, match="architecture: not an open_clip CLIP config MaskCLIP can build"):
        load_clip(
            MaskCLIPConfig(architecture={"embed_dim": 8, "vision_cfg": {}, "txt_cfg": {}}, checkpoint=path)
        )


@pytest.mark.slow
def test_named_architecture_matches_open_clip_and_grounds() -> None:
    """RN50-quickgelu built offline has open_clip's exact parameter layout and grounds at heightmap size."""
    from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder
    from progport.backends.grounding.maskclip.loading import build_architecture

    config = MaskCLIPConfig(clip_model="RN50-quickgelu", templates="simple")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        ours = build_architecture(config).eval()
        reference = open_clip.create_model("RN50-quickgelu", pretrained=None)
    assert {k: v.shape for k, v in ours.state_dict().items()} == {
        k: v.shape for k, v in reference.state_dict().items()
    }
    grounder = MaskCLIPGrounder(ours, open_clip.get_tokenizer("RN50-quickgelu"), config)
    mask = grounder.ground(torch.randint(0, 255, (320, 160, 3), dtype=torch.uint8).numpy(), "blue block")
    assert mask.shape == (320, 160) and 0.0 <= mask.min() <= mask.max() <= 1.0


def test_device_auto_and_import_stays_light() -> None:
    import subprocess
    import sys

    from progport.backends.grounding.maskclip.loading import resolve_device

    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    code = (
        "import sys, progport.backends.grounding.maskclip.backend as b; "
        "print('torch' in sys.modules, 'open_clip' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
