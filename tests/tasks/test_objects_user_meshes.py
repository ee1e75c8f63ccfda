"""The loader of a user's mesh folder in CLIPort's layout (meshes_fixed/NAME.obj, textures/NAME.png) and its use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from PIL import Image

from progport.errors import DataError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.objects.source import BuiltinObjects, UserObjects
from progport.tasks.assets.objects.user_meshes import (
    CLIPORT_TEST_OBJECTS,
    CLIPORT_TRAIN_OBJECTS,
    ENV_VAR,
    MeshFolder,
    mesh_folder_from_env,
    open_mesh_folder,
    scale_for,
)
from progport.tasks.env import TabletopEnv
from progport.tasks.library.packing_objects_group import PackingObjectsGroup
from progport.tasks.library.packing_objects_seq import PackingObjectsSeq
from progport.testing.sim import reset_state

# A 16 x 12 x 6 unit box (CLIPort's meshes span about 0.2 units and are loaded at 5 x the slot size,
# so they fill their slot) with UVs sampling the texture's left (red) half only.
CUBE_OBJ = """mtllib original.mtl
o cube
v -0.08 -0.06 -0.03
v 0.08 -0.06 -0.03
v 0.08 0.06 -0.03
v -0.08 0.06 -0.03
v -0.08 -0.06 0.03
v 0.08 -0.06 0.03
v 0.08 0.06 0.03
v -0.08 0.06 0.03
vt 0.2 0.5
usemtl original
f 1/1 3/1 2/1
f 1/1 4/1 3/1
f 5/1 6/1 7/1
f 5/1 7/1 8/1
f 1/1 2/1 6/1
f 1/1 6/1 5/1
f 2/1 3/1 7/1
f 2/1 7/1 6/1
f 3/1 4/1 8/1
f 3/1 8/1 7/1
f 4/1 1/1 5/1
f 4/1 5/1 8/1
"""


def make_folder(root: Path, names: tuple[str, ...] = ("hammer", "toy school bus")) -> Path:
    (root / "meshes_fixed").mkdir(parents=True)
    (root / "textures").mkdir()
    texture = np.zeros((8, 8, 3), np.uint8)
    texture[:, :4] = (220, 30, 30)
    texture[:, 4:] = (30, 30, 220)
    for name in names:
        stem = name.replace(" ", "_")
        (root / "meshes_fixed" / f"{stem}.obj").write_text(CUBE_OBJ)
        Image.fromarray(texture).save(root / "textures" / f"{stem}.png")
    return root


def test_names_and_clipport_splits(tmp_path: Path) -> None:
    folder = open_mesh_folder(make_folder(tmp_path / "google"))
    assert folder.names() == ("hammer", "toy school bus")
    assert folder.names_for("test") == folder.names_for("val") == ("hammer",)  # val: CLIPort's eval objects
    assert folder.names_for("train") == folder.names_for("heldout") == ("toy school bus",)


def test_urdf_loads_scaled_and_textured(tmp_path: Path) -> None:
    folder = open_mesh_folder(make_folder(tmp_path / "google"))
    cache = AssetCache(tmp_path / "cache")
    urdf = folder.urdf("toy school bus", cache)
    assert urdf.is_file() and (urdf.parent / "texture.png").is_file()
    assert "usemtl texture" in (urdf.parent / "mesh.obj").read_text()
    assert "original" not in (urdf.parent / "mesh.obj").read_text()
    scale = scale_for(0.1)  # a 10 cm slot: CLIPort's 5 x 0.1
    assert scale == pytest.approx(0.5)
    assert folder.size("toy school bus", scale, cache) == pytest.approx((0.08, 0.06, 0.03))
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), (0, 0, 0.1), globalScaling=scale, physicsClientId=cid)
        lo, hi = pb.getAABB(body, physicsClientId=cid)
        width = np.asarray(hi)[0] - np.asarray(lo)[0]  # 8 cm plus PyBullet's collision margin
        assert 0.079 < width < 0.09, width  # unscaled it would be 16 cm
        view = pb.computeViewMatrix((0, 0, 1), (0, 0, 0), (1, 0, 0), physicsClientId=cid)
        proj = pb.computeProjectionMatrix(-0.05, 0.05, -0.05, 0.05, 0.5, 1.5, physicsClientId=cid)
        _, _, rgba, _, seg = pb.getCameraImage(
            32, 32, view, proj, renderer=pb.ER_TINY_RENDERER, shadow=0, physicsClientId=cid
        )
        pixels = np.asarray(rgba, np.uint8).reshape(32, 32, 4)[..., :3][
            np.asarray(seg).reshape(32, 32) == body
        ]
        assert len(pixels) > 20
        mean = pixels.astype(float).mean(axis=0)
        assert mean[0] > mean[2] + 80, mean  # the red half of the texture, not the default white
    finally:
        pb.disconnect(cid)


def test_env_var_selects_the_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert mesh_folder_from_env() is None
    monkeypatch.setenv(ENV_VAR, str(make_folder(tmp_path / "google")))
    found = mesh_folder_from_env()
    assert isinstance(found, MeshFolder) and found.root == tmp_path / "google"


def test_missing_folder_and_subfolders_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="nowhere: not a folder"):
        open_mesh_folder(tmp_path / "nowhere")
    (tmp_path / "half" / "meshes_fixed").mkdir(parents=True)
    with pytest.raises(DataError, match="textures: not a folder"):
        open_mesh_folder(tmp_path / "half")
    (tmp_path / "half" / "textures").mkdir()
    with pytest.raises(DataError, match=r"no \.obj files"):
        open_mesh_folder(tmp_path / "half")


def test_missing_empty_or_corrupt_files_fail_naming_the_file(tmp_path: Path) -> None:
    folder = open_mesh_folder(make_folder(tmp_path / "google"))
    cache = AssetCache(tmp_path / "cache")
    (folder.textures / "hammer.png").unlink()
    with pytest.raises(DataError, match=r"textures/hammer.png: missing"):
        folder.urdf("hammer", cache)
    (folder.textures / "hammer.png").write_bytes(b"")
    with pytest.raises(DataError, match=r"hammer.png: empty file"):
        folder.urdf("hammer", cache)
    (folder.textures / "hammer.png").write_bytes(b"not a png at all")
    with pytest.raises(DataError, match=r"hammer.png: not a readable PNG"):
        folder.urdf("hammer", cache)
    (folder.meshes / "toy_school_bus.obj").write_text("v 1 2 x\n")
    with pytest.raises(DataError, match=r"toy_school_bus.obj:1: bad vertex line"):
        folder.urdf("toy school bus", cache)
    with pytest.raises(DataError, match=r"unicorn_toy.obj: missing"):
        folder.urdf("unicorn toy", cache)
    assert not any(p.name.startswith(".user-mesh") for p in (tmp_path / "cache" / "assets").iterdir())


def test_split_without_any_known_name_is_an_error(tmp_path: Path) -> None:
    folder = open_mesh_folder(make_folder(tmp_path / "google", names=("my mug",)))
    with pytest.raises(DataError, match="none of CLIPort's test-split objects"):
        folder.names_for("test")


def test_user_meshes_replace_the_builtin_objects(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    names = (*CLIPORT_TRAIN_OBJECTS[:5], *CLIPORT_TEST_OBJECTS[:5])
    folder = make_folder(tmp_path / "google", names)
    assert isinstance(PackingObjectsSeq(meshes=folder).source, UserObjects)
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert isinstance(PackingObjectsSeq().source, BuiltinObjects)
    monkeypatch.setenv(ENV_VAR, str(folder))
    assert isinstance(PackingObjectsGroup().source, UserObjects)
    env = TabletopEnv("packing-objects-group", "test", cache_dir=str(tmp_path / "cache"))
    try:
        obs, _ = reset_state(env, 3)
        loaded = {o.name for o in obs.objects.values() if o.category != "box"}
        assert loaded <= set(CLIPORT_TEST_OBJECTS[:5]) and len(loaded) >= 2
        target = obs.objects[env.scene.goals[0].objects[0]] if env.scene else None
        assert (
            target is not None and obs.instruction == f"pack all the {target.name} objects in the brown box"
        )
    finally:
        env.close()
