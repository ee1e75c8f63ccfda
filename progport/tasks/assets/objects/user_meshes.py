"""A user-supplied object mesh folder in CLIPort's layout: ``meshes_fixed/NAME.obj`` + ``textures/NAME.png``.

Users who own the Google Scanned Objects as CLIPort ships them point ``PROGPORT_OBJECT_MESHES`` (or the
packing tasks' ``meshes`` option) at the folder; the tasks then load those meshes, scaled as CLIPort
does (``globalScaling = 5 x`` the largest side of the slot the object is given), with CLIPort's
seen/unseen name split.
File names use ``_`` for spaces (``toy_school_bus.obj`` is "toy school bus").
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from PIL import Image

from progport.core.vocabulary import vocabulary_of
from progport.errors import DataError
from progport.io import jsonfile
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Contact, Link, Shape, link_urdf, write_mtl

ENV_VAR: Final = "PROGPORT_OBJECT_MESHES"
CLIPORT_SCALE: Final = 5.0  # CLIPort's object template scale per metre of slot size
MASS: Final = 0.1  # CLIPort's object template mass (kg)
FORMAT: Final = 2  # bump when the files written for a user mesh change

# CLIPort's seen (37) / unseen (19) split of the Google Scanned Objects it ships.
CLIPORT_TRAIN_OBJECTS: Final = (
    "alarm clock", "android toy", "black boot with leopard print", "black fedora", "black razer mouse",
    "black sandal", "black shoe with orange stripes", "bull figure", "butterfinger chocolate", "c clamp",
    "can opener", "crayon box", "dog statue", "frypan", "green and white striped towel",
    "grey soccer shoe with cleats", "hard drive", "honey dipper", "magnifying glass", "mario figure",
    "nintendo 3ds", "nintendo cartridge", "office depot box", "orca plush toy", "pepsi gold caffeine free box",
    "pepsi wild cherry box", "porcelain cup", "purple tape", "red and white flashlight", "rhino figure",
    "rocket racoon figure", "scissors", "silver tape", "spatula with purple head", "spiderman figure", "tablet",
    "toy school bus",
)  # fmt: skip
CLIPORT_TEST_OBJECTS: Final = (
    "ball puzzle", "black and blue sneakers", "black shoe with green stripes", "brown fedora",
    "dinosaur figure", "hammer", "light brown boot with golden laces", "lion figure", "pepsi max box",
    "pepsi next box", "porcelain salad plate", "porcelain spoon", "red and white striped towel", "red cup",
    "screwdriver", "toy train", "unicorn toy", "white razer mouse", "yoshi figure",
)  # fmt: skip


@dataclass(frozen=True)
class MeshFolder:
    """An opened CLIPort-layout mesh folder; ``names()`` lists its objects, ``urdf()`` builds one."""

    root: Path

    @property
    def meshes(self) -> Path:
        return self.root / "meshes_fixed"

    @property
    def textures(self) -> Path:
        return self.root / "textures"

    def names(self) -> tuple[str, ...]:
        """Object names of every ``meshes_fixed/*.obj``, sorted, ``_`` read as a space."""
        return tuple(sorted(p.stem.replace("_", " ") for p in self.meshes.glob("*.obj")))

    def names_for(self, split: str) -> tuple[str, ...]:
        """The folder's objects in CLIPort's list for ``split`` (val and test: the test list, as in CLIPort)."""
        wanted = CLIPORT_TEST_OBJECTS if vocabulary_of(split) == "test" else CLIPORT_TRAIN_OBJECTS
        present = set(self.names())
        chosen = tuple(n for n in wanted if n in present)
        if not chosen:
            raise DataError(
                f"{self.meshes}: none of CLIPort's {split}-split objects is present "
                f"(expected files like {wanted[0].replace(' ', '_')}.obj)"
            )
        return chosen

    def files(self, name: str) -> tuple[Path, Path]:
        """The mesh and texture of ``name``; a missing or empty file raises ``DataError`` naming it."""
        stem = name.replace(" ", "_")
        mesh, texture = self.meshes / f"{stem}.obj", self.textures / f"{stem}.png"
        for path in (mesh, texture):
            if not path.is_file():
                raise DataError(
                    f"{path}: missing (object {name!r} needs meshes_fixed/{stem}.obj and textures/{stem}.png)"
                )
            if path.stat().st_size == 0:
                raise DataError(f"{path}: empty file")
        return mesh, texture

    def urdf(self, name: str, cache: AssetCache | None = None) -> Path:
        """URDF of ``name`` at the mesh's own scale, its mesh copied once into the cache next to its texture.

        Load it with ``globalScaling=scale_for(slot)`` to size it as CLIPort does.
        """
        mesh, texture = self.files(name)
        stamp = {str(p): [p.stat().st_size, p.stat().st_mtime_ns] for p in (mesh, texture)}
        params = {"name": name, "files": stamp, "v": FORMAT}
        return (cache or AssetCache()).get(
            "user-mesh", params, lambda folder: _write_user_object(mesh, texture, folder)
        )

    def bounds(
        self, name: str, cache: AssetCache | None = None
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Lower and upper corners (mesh units) of ``name``'s bounding box; multiply by the load scale."""
        path = self.urdf(name, cache).parent / "bounds.json"
        saved = jsonfile.loads(path.read_text(), str(path))
        return tuple(saved["low"]), tuple(saved["high"])

    def size(self, name: str, scale: float, cache: AssetCache | None = None) -> tuple[float, float, float]:
        """Bounding-box extents (m) of ``name`` loaded with ``globalScaling=scale``."""
        low, high = self.bounds(name, cache)
        return ((high[0] - low[0]) * scale, (high[1] - low[1]) * scale, (high[2] - low[2]) * scale)


def scale_for(slot_size: float) -> float:
    """CLIPort's mesh scale for an object given a slot whose largest side is ``slot_size`` metres."""
    return CLIPORT_SCALE * float(slot_size)


def open_mesh_folder(path: str | os.PathLike[str]) -> MeshFolder:
    """Open a CLIPort-layout folder; ``DataError`` if it or its ``meshes_fixed``/``textures`` is missing or empty."""
    folder = MeshFolder(Path(path).expanduser())
    for sub in (folder.root, folder.meshes, folder.textures):
        if not sub.is_dir():
            raise DataError(
                f"{sub}: not a folder (expected CLIPort's layout meshes_fixed/NAME.obj, textures/NAME.png)"
            )
    if not folder.names():
        raise DataError(f"{folder.meshes}: no .obj files")
    return folder


def mesh_folder_from_env() -> MeshFolder | None:
    """The folder named by ``$PROGPORT_OBJECT_MESHES``, or None when it is unset or empty."""
    value = os.environ.get(ENV_VAR, "").strip()
    return open_mesh_folder(value) if value else None


def _write_user_object(mesh: Path, texture: Path, folder: Path) -> str:
    """Copy the mesh (its material lines replaced) and texture into ``folder``, bind them by an MTL, add a URDF."""
    try:
        with Image.open(texture) as image:
            image.verify()
    except Exception as exc:
        raise DataError(f"{texture}: not a readable PNG ({exc})") from None
    (folder / "texture.png").write_bytes(texture.read_bytes())
    write_mtl(folder / "texture.mtl", "texture", "texture.png")
    low, high = [np.inf] * 3, [-np.inf] * 3
    vertices = 0
    with mesh.open("r", encoding="utf-8", errors="replace") as src, (folder / "mesh.obj").open("w") as dst:
        dst.write("mtllib texture.mtl\nusemtl texture\n")
        for number, line in enumerate(src, start=1):
            if line.startswith(("mtllib", "usemtl")):
                continue
            if line.startswith("v "):
                try:
                    xyz = [float(v) for v in line.split()[1:4]]
                except ValueError:
                    raise DataError(f"{mesh}:{number}: bad vertex line {line.strip()[:60]!r}") from None
                low = [min(a, b) for a, b in zip(low, xyz, strict=False)]
                high = [max(a, b) for a, b in zip(high, xyz, strict=False)]
                vertices += 1
            dst.write(line)
    if vertices < 4:
        raise DataError(f"{mesh}: not a Wavefront OBJ mesh (found {vertices} vertex lines)")
    extent = [h - lo for lo, h in zip(low, high, strict=True)]
    (folder / "bounds.json").write_text(json.dumps({"low": low, "high": high}))
    (folder / "object.urdf").write_text(_template("mesh.obj", extent))
    return "object.urdf"


def _template(mesh: str, extent: list[float]) -> str:
    """CLIPort's object template: one link, the mesh as visual (white) and collision, mass 0.1 kg.

    CLIPort writes a unit inertia; the default solid box of the mesh's extents is written instead so
    the file is also sound when loaded with ``URDF_USE_INERTIA_FROM_FILE``. As in the template, no
    spinning friction or restitution is set (PyBullet's defaults apply).
    """
    ex, ey, ez = extent
    shape = Shape("mesh", (1.0, 1.0, 1.0), mesh=mesh, extent=(ex, ey, ez))
    contact = Contact(lateral_friction=0.5, rolling_friction=0.0001, spinning_friction=None, restitution=None)
    return link_urdf("user_object", Link(shapes=(shape,), mass=MASS, contact=contact), link_name="base_link")
