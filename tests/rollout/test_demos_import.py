"""``progport demos import`` / ``export``: a user's demonstrations folder <-> progport's episodes.

Simulated episodes exported to the folder format and imported back give the same training samples
(built by ``build_bank``, what ``progport train`` uses); every kind of bad input is one error line
naming the file and line, exit 2, nothing written; ``train --data`` trains on imported episodes.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess
from typing import Any

import numpy as np
import pytest
from cli_checks import refused

from progport.pipeline.training.demos_source import demo_steps
from progport.tasks.dataset import Dataset

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py
TASK = "put-blocks-in-bowls"


@pytest.fixture(scope="module")
def folders(progport: Runner, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two oracle episodes (the old `demos TASK` form), exported and imported back, all by the real CLI."""
    root = tmp_path_factory.mktemp("demos-import")
    cache = root / "cache"
    made = progport("demos", TASK, "--n", "2", "--out", str(root / "sim"), "--json", cache=cache)
    assert made.returncode == 0, made.stderr
    summary = json.loads(made.stdout)  # the old form's output, unchanged: one JSON line
    assert list(summary) == ["task", "split", "episodes", "attempts", "mean_reward", "seconds_per_episode"]
    assert summary["episodes"] == 2
    exported = progport("demos", "export", str(root / "sim" / f"{TASK}-train"), "--out", str(root / "folder"),
                        cache=cache)  # fmt: skip
    assert exported.returncode == 0, exported.stderr
    assert json.loads(exported.stdout)["steps"] == 2
    done = progport("demos", "import", str(root / "folder"), "--out", str(root / "imported"), cache=cache)
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout)
    assert record["episodes"] == {TASK: 2} and record["written"] == 2 and record["source"] == "import"
    return {"root": root, "cache": cache, "sim": root / "sim", "folder": root / "folder",
            "imported": root / "imported"}  # fmt: skip


def test_import_gives_the_training_samples_of_the_original(folders: dict[str, Path]) -> None:
    from progport.backends.action.transporter.config import profile
    from progport.backends.grounding.base import create_grounding
    from progport.ccg import Parser, load_lexicon
    from progport.dsl.executor import ProgramExecutor
    from progport.pipeline.rollout.parsing import InstructionCache
    from progport.pipeline.training.sample_bank import build_bank

    original = list(demo_steps(folders["sim"] / f"{TASK}-train", 2))
    imported = list(demo_steps(folders["imported"] / f"{TASK}-train", 2))
    assert len(original) == len(imported) == 2
    for a, b in zip(original, imported, strict=True):
        assert np.array_equal(a.obs.rgb, b.obs.rgb) and np.array_equal(a.obs.height, b.obs.height)
        assert a.obs.instruction == b.obs.instruction and a.repeat == b.repeat
        assert a.action == b.action  # pick and place poses (metres, yaw) and the primitive, exactly
        assert not b.privileged.segm.any() and not b.privileged.objects  # nothing of the simulator's
    config = profile("cpu-small").model
    executor = ProgramExecutor(create_grounding("learned"))  # vision only: sees pixels, as on real data
    banks = []
    for steps in (original, imported):
        parses = InstructionCache(Parser(load_lexicon(None)))
        bank, skipped = build_bank(iter(steps), config, executor, parses)
        assert skipped == 0
        banks.append(bank.data.tensors())
    assert banks[0].keys() == banks[1].keys()
    for name in banks[0]:
        assert bool((banks[0][name] == banks[1][name]).all()), name  # images, maps, pixels, rotation bins
    for episode in Dataset(folders["imported"] / f"{TASK}-train"):
        assert episode.extra["source"] == "import" and len(episode.extra["input_sha256"]) == 64


def test_rerun_is_a_no_op_and_other_demonstrations_are_refused(
    folders: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from progport.cli import main

    out = folders["imported"]
    before = {p.name: p.read_bytes() for p in (out / f"{TASK}-train").glob("episode-*.npz")}
    with pytest.raises(SystemExit) as ended:
        main(["demos", "import", str(folders["folder"]), "--out", str(out)])
    assert ended.value.code == 0
    assert json.loads(capsys.readouterr().out)["written"] == 0
    assert before == {p.name: p.read_bytes() for p in (out / f"{TASK}-train").glob("episode-*.npz")}
    other = _copy(folders["folder"], tmp_path / "other")
    lines = _lines(other)
    lines[0]["instruction"] = "put the red blocks in a gray bowl"
    _write(other, lines)
    refused(capsys, ["demos", "import", str(other), "--out", str(out)], "holds the import of other")
    refused(capsys, ["demos", TASK, "--n", "3", "--out", str(out)], "holds imported demonstrations")
    assert before == {p.name: p.read_bytes() for p in (out / f"{TASK}-train").glob("episode-*.npz")}
    refused(capsys, ["demos", "import", str(other), "--out", str(folders["sim"])], "already holds")


def _copy(folder: Path, to: Path) -> Path:
    shutil.copytree(folder, to, ignore=shutil.ignore_patterns(".*"))
    return to


def _lines(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / "episodes.jsonl").read_text().splitlines()]


def _write(folder: Path, lines: list[dict[str, Any]]) -> None:
    (folder / "episodes.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))


def _set(key: str, value: Any) -> Callable[[Path, list[dict[str, Any]]], None]:
    def change(_: Path, lines: list[dict[str, Any]]) -> None:
        lines[1][key] = value

    return change


def _pick(
    position: list[float] | None = None, rotation: Any = 0.0
) -> Callable[[Path, list[dict[str, Any]]], None]:
    def change(_: Path, lines: list[dict[str, Any]]) -> None:
        lines[1]["pick"] = {"position": position or lines[1]["pick"]["position"], "rotation": rotation}

    return change


def _file(key: str, write: Callable[[Path], None]) -> Callable[[Path, list[dict[str, Any]]], None]:
    def change(folder: Path, lines: list[dict[str, Any]]) -> None:
        write(folder / lines[1][key])

    return change


def _link_out(folder: Path, lines: list[dict[str, Any]]) -> None:
    outside = folder.parent / "outside.png"
    shutil.copy(folder / lines[1]["rgb"], outside)
    (folder / lines[1]["rgb"]).unlink()
    (folder / lines[1]["rgb"]).symlink_to(outside)


def _duplicate(_: Path, lines: list[dict[str, Any]]) -> None:
    lines[1]["episode"] = lines[0]["episode"]


def _height_as_rgb(_: Path, lines: list[dict[str, Any]]) -> None:
    lines[1]["rgb"] = lines[0]["height"]  # checked once as line 1's height: its rgb check was skipped


def _gap(_: Path, lines: list[dict[str, Any]]) -> None:
    lines[1]["step"] = 2


def _small_png(path: Path) -> None:
    from PIL import Image

    Image.new("RGB", (100, 100)).save(path)


BAD = {
    "missing file": (_set("rgb", "nowhere/rgb.png"), "no such file"),
    "dot-dot path": (_set("height", "../outside.npy"), "must be a path inside"),
    "absolute path": (_set("height", "/etc/passwd"), "must be a path inside"),
    "link leading out": (_link_out, "leads outside"),
    "outside the workspace": (_pick([0.9, 0.1]), "outside the workspace"),
    "millimetres": (_pick([500.0, 10.0]), "outside the workspace"),
    "non-finite pose": (_pick(None, float("nan")), "must be finite"),
    "tilted quaternion": (_pick(None, [1.0, 0.0, 0.0, 0.0]), "tilts the z axis"),
    "duplicate step": (_duplicate, "appears twice (first on line 1)"),
    "missing step": (_gap, "has step 2 but no step 0"),
    "unknown key": (_set("gripper", 1), "unknown key 'gripper'"),
    "unknown task": (_set("task", "stack-cups"), "unknown task 'stack-cups'"),
    "image size": (_file("rgb", _small_png), "image is 100x100 pixels"),
    "a height file as rgb": (_height_as_rgb, "cannot read the RGB image"),
    "a 400-digit step": (_set("step", 10**400), "got 100000000000000000...0000000000000000000"),
    "height shape": (
        _file("height", lambda p: np.save(p, np.zeros((160, 320), np.float32))),
        "shape (160, 320)",
    ),
    "height dtype": (
        _file("height", lambda p: np.save(p, np.array(["a"] * 4))),
        "heights must be real numbers",
    ),
    "height NaN": (_file("height", lambda p: np.save(p, np.full((320, 160), np.nan, np.float32))), "NaN"),
    "height mm": (
        _file("height", lambda p: np.save(p, np.full((320, 160), 40.0, np.float32))),
        "millimetres",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_naming_file_and_line_and_writes_nothing(
    case: str, folders: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    change, needle = BAD[case]
    folder = _copy(folders["folder"], tmp_path / "folder")
    lines = _lines(folder)
    change(folder, lines)
    _write(folder, lines)
    out = tmp_path / "out"
    line = refused(capsys, ["demos", "import", str(folder), "--out", str(out)], needle)
    assert f"{folder / 'episodes.jsonl'} line 2" in line
    assert not out.exists()


def test_bad_json_and_flags(
    folders: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    folder = _copy(folders["folder"], tmp_path / "folder")
    (folder / "episodes.jsonl").write_text((folder / "episodes.jsonl").read_text() + "{not json\n")
    refused(capsys, ["demos", "import", str(folder), "--out", str(tmp_path / "o")], "line 3: not valid JSON")
    refused(
        capsys, ["demos", "import", str(tmp_path / "none"), "--out", str(tmp_path / "o")], "no such folder"
    )
    refused(capsys, ["demos", "import", str(folder), "--out", str(tmp_path / "o"), "--task", "x"], "--task")
    assert not (tmp_path / "o").exists()


def test_old_demos_form_and_help(capsys: pytest.CaptureFixture[str]) -> None:
    from progport.cli import main

    for args in (["demos"], ["demos", "--n", "1"]):
        refused(capsys, args, "Missing argument 'task'")  # as before demos had subcommands
    refused(capsys, ["demos", "packing-boxes", "--n", "1", "--out", "x"], "unknown task 'packing-boxes'")
    with pytest.raises(SystemExit) as ended:
        main(["demos", "--help"])
    assert ended.value.code == 0
    shown = capsys.readouterr().out
    assert all(word in shown for word in ("generate", "import", "export", "TASK --n N --out OUT"))


@pytest.mark.slow
def test_train_on_imported_demonstrations(folders: dict[str, Path], progport: Runner) -> None:
    common = ["train", "--tasks", TASK, "--demos", "2", "--batch", "2", "--iters", "2",
              "--data", str(folders["imported"])]  # fmt: skip
    run = folders["root"] / "run"
    done = progport(*common, "--grounding", "learned", "--out", str(run), cache=folders["cache"])
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["samples"] == 2 and summary["skipped_steps"] == 0 and (run / "model.safetensors").is_file()
    record = json.loads((folders["imported"] / "import.json").read_text())
    assert summary["trained_on"]["source"] == "import"
    assert summary["trained_on"]["input_sha256"] == record["input_sha256"]
    gt = progport(*common, "--grounding", "gt", "--out", str(run / "gt"), cache=folders["cache"])
    assert gt.returncode == 2 and gt.stderr.count("\n") == 1 and "--grounding learned" in gt.stderr
    more = progport(*common[:3], "--demos", "5", *common[5:], "--grounding", "learned",
                    "--out", str(run / "more"), cache=folders["cache"])  # fmt: skip
    assert more.returncode == 2 and "pass --demos 2 or fewer" in more.stderr
    assert not (run / "gt").exists() and not (run / "more").exists()


def test_grounding_train_and_an_unfinished_import_are_refused_before_work(
    folders: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    data = folders["imported"]
    grounding = ["grounding", "train", "--tasks", TASK, "--demos", "2", "--data", str(data)]
    refused(capsys, [*grounding, "--out", str(tmp_path / "g")], "no simulator masks")
    unfinished = tmp_path / "unfinished"
    shutil.copytree(data, unfinished)
    record = json.loads((unfinished / "import.json").read_text())
    (unfinished / "import.json").write_text(json.dumps({**record, "complete": False}))
    train = ["train", "--tasks", TASK, "--demos", "2", "--grounding", "learned", "--data", str(unfinished)]
    refused(capsys, [*train, "--out", str(tmp_path / "t")], "import did not finish")
    assert not (tmp_path / "g").exists() and not (tmp_path / "t").exists()


def test_quaternion_and_z_are_read_as_the_stored_yaw(folders: dict[str, Path], tmp_path: Path) -> None:
    from progport.pipeline.demos_import import import_demos

    folder = _copy(folders["folder"], tmp_path / "folder")
    lines = _lines(folder)
    half = 0.25  # a rotation of 0.5 rad about +z
    lines[0]["place"] = {"position": [*lines[0]["place"]["position"], 0.02],
                         "rotation": [0.0, 0.0, float(np.sin(half)), float(np.cos(half))]}  # fmt: skip
    _write(folder, lines)
    import_demos(folder, tmp_path / "out")
    episode = Dataset(tmp_path / "out" / f"{TASK}-train")[0]
    assert episode.actions[0, 5] == pytest.approx(0.5, abs=1e-12)
    assert episode.actions[0, 3:5].tolist() == lines[0]["place"]["position"][:2]


def test_an_interrupted_import_is_completed_by_a_rerun(folders: dict[str, Path], tmp_path: Path) -> None:
    from progport.pipeline.demos_import import import_demos

    out = tmp_path / "out"
    shutil.copytree(folders["imported"], out)
    record = json.loads((out / "import.json").read_text())
    (out / "import.json").write_text(json.dumps({**record, "complete": False}))  # as a killed run leaves it
    (out / f"{TASK}-train" / "episode-000002.npz").unlink()
    assert import_demos(folders["folder"], out)["written"] == 1
    assert json.loads((out / "import.json").read_text())["complete"] is True
    assert len(Dataset(out / f"{TASK}-train")) == 2


def test_export_refuses_its_source_and_a_damaged_episode_before_writing(
    folders: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # Issue 27, round 3: an export into SRC wrote the folder format among progport's episode files, and a
    # damaged episode stopped an export half-way, its earlier episodes' images already written.
    sim = folders["sim"] / f"{TASK}-train"
    before = sorted(p.name for p in sim.iterdir())
    for src, out in ((sim, sim), (sim, sim / "inside"), (folders["sim"], folders["sim"] / "beside")):
        refused(capsys, ["demos", "export", str(src), "--out", str(out)], "export into a folder of its own")
    assert sorted(p.name for p in sim.iterdir()) == before and not (folders["sim"] / "beside").exists()
    damaged = tmp_path / "damaged"
    shutil.copytree(sim, damaged, ignore=shutil.ignore_patterns(".*"))
    last = sorted(damaged.glob("episode-*.npz"))[-1]
    last.write_bytes(last.read_bytes()[:100])
    refused(capsys, ["demos", "export", str(damaged), "--out", str(tmp_path / "out")], "truncated or corrupt")
    assert not (tmp_path / "out").exists()
