"""The one URDF/OBJ writer (``progport.tasks.assets.urdf``): exact text, inertia, and what PyBullet loads."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
import trimesh

from progport.errors import ConfigError
from progport.tasks.assets.urdf import (
    Contact,
    Inertia,
    Joint,
    Limit,
    Link,
    ObjTexture,
    Shape,
    box_inertia,
    inertia_of,
    link_urdf,
    mesh_inertia,
    obj_text,
    urdf_text,
    write_obj,
)

# The block every bowl and pile task loads: datasets are byte-identical only while this text is.
BLOCK_URDF = """<?xml version="1.0"?>
<robot name="box">
  <link name="base">
    <contact>
      <lateral_friction value="0.5"/>
      <rolling_friction value="0.0001"/>
      <spinning_friction value="0.0001"/>
      <restitution value="0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.33333e-05" iyy="1.33333e-05" izz="1.33333e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.04"/></geometry>
      <material name="m0"><color rgba="1 1 1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.04"/></geometry>
    </collision>
  </link>
</robot>
"""


@pytest.fixture()
def client() -> Iterator[int]:
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(cid)


def _load(client: int, path: Path, **kwargs: object) -> int:
    return int(pb.loadURDF(str(path), physicsClientId=client, **kwargs))


def test_block_urdf_text_is_unchanged() -> None:
    link = Link(shapes=(Shape("box", (0.04, 0.04, 0.04)),), mass=0.05, contact=Contact(lateral_friction=0.5))
    assert link_urdf("box", link) == BLOCK_URDF


def test_box_inertia_is_the_solid_box_formula() -> None:
    m, (x, y, z) = 0.3, (0.1, 0.2, 0.05)
    expected = Inertia(m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)
    assert np.allclose(box_inertia(m, (x, y, z)).matrix(), expected.matrix(), rtol=1e-12, atol=0)
    # the default inertia of a link is the box spanning its shapes (here two boxes side by side)
    link = Link(
        shapes=(
            Shape("box", (0.05, y, z), xyz=(-0.025, 0, 0)),
            Shape("box", (0.05, y, z), xyz=(0.025, 0, 0)),
        ),
        mass=m,
    )
    assert np.allclose(inertia_of(link).matrix(), box_inertia(m, (x, y, z)).matrix(), rtol=1e-12)
    # massless links still get a (tiny) positive inertia
    assert min(inertia_of(Link(shapes=(), mass=0.0)).matrix().diagonal()) > 0


def test_mesh_inertia_from_trimesh_matches_the_box_and_the_parallel_axis_theorem() -> None:
    m, ext = 0.2, (0.1, 0.06, 0.04)
    box = trimesh.creation.box(extents=ext)
    assert np.allclose(mesh_inertia(box, m).matrix(), box_inertia(m, ext).matrix(), rtol=1e-9)
    d = np.array([0.01, -0.02, 0.03])
    box.apply_translation(d)
    shifted = box_inertia(m, ext).matrix() + m * (d @ d * np.eye(3) - np.outer(d, d))
    assert np.allclose(mesh_inertia(box, m).matrix(), shifted, rtol=1e-9)


def test_box_urdf_loads_with_its_mass_inertia_friction_and_colour(client: int, tmp_path: Path) -> None:
    size, rgba = (0.1, 0.2, 0.05), (0.2, 0.4, 0.6, 1.0)
    link = Link(shapes=(Shape("box", size, rgba=rgba),), mass=0.3, contact=Contact(lateral_friction=0.7))
    path = tmp_path / "box.urdf"
    path.write_text(link_urdf("box", link))
    body = _load(client, path, flags=pb.URDF_USE_INERTIA_FROM_FILE)
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    assert info[0] == pytest.approx(0.3) and info[1] == pytest.approx(0.7)
    assert np.allclose(info[2], box_inertia(0.3, size).matrix().diagonal(), rtol=1e-5)
    lo, hi = pb.getAABB(body, physicsClientId=client)
    assert np.allclose(np.subtract(hi, lo), size, atol=1e-3)
    assert np.allclose(pb.getVisualShapeData(body, physicsClientId=client)[0][7], rgba)


def test_unset_contact_values_and_colours_are_not_written() -> None:
    mesh = Shape("mesh", (1.0, 1.0, 1.0), mesh="m.obj", rgba=None)
    text = link_urdf("o", Link(shapes=(mesh,), contact=Contact(0.5, None, None, None)), link_name="base_link")
    assert '<link name="base_link">' in text and "<material" not in text
    assert "rolling_friction" not in text and "spinning_friction" not in text and "restitution" not in text


def test_mesh_link_loads_as_a_compound_of_its_named_parts(client: int, tmp_path: Path) -> None:
    left = trimesh.creation.box(extents=(0.02, 0.05, 0.03))
    left.apply_translation((-0.04, 0.0, 0.0))
    right = trimesh.creation.box(extents=(0.02, 0.05, 0.03))
    right.apply_translation((0.04, 0.0, 0.0))
    write_obj(tmp_path / "parts.obj", [left, right])
    extent = (0.1, 0.05, 0.03)
    shape = Shape("mesh", (1.0, 1.0, 1.0), mesh="parts.obj", extent=extent)
    (tmp_path / "parts.urdf").write_text(link_urdf("parts", Link(shapes=(shape,), mass=0.1)))
    body = _load(client, tmp_path / "parts.urdf")
    lo, hi = pb.getAABB(body, physicsClientId=client)
    assert np.allclose(np.subtract(hi, lo), extent, atol=0.01)
    # a ray through the gap between the parts misses: each part is its own convex hull
    assert pb.rayTest((0, 0, 1), (0, 0, -1), physicsClientId=client)[0][0] == -1
    assert pb.rayTest((0.04, 0, 1), (0.04, 0, -1), physicsClientId=client)[0][0] == body


def test_obj_text_formats() -> None:
    tri = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]], process=False)
    assert obj_text([tri, tri]).splitlines() == [
        "# generated by progport",
        "o part0",
        "v 0.000000 0.000000 0.000000",
        "v 1.000000 0.000000 0.000000",
        "v 0.000000 1.000000 0.000000",
        "vn 0.000000 -0.000000 1.000000",  # trimesh's normal, sign of zero kept
        "f 1//1 2//1 3//1",
        "o part1",
        "v 0.000000 0.000000 0.000000",
        "v 1.000000 0.000000 0.000000",
        "v 0.000000 1.000000 0.000000",
        "vn 0.000000 -0.000000 1.000000",  # trimesh's normal, sign of zero kept
        "f 4//2 5//2 6//2",
    ]
    assert obj_text([tri], digits=2, normal_digits=None, named=False).splitlines()[1:] == [
        "v 0.00 0.00 0.00",
        "v 1.00 0.00 0.00",
        "v 0.00 1.00 0.00",
        "f 1 2 3",
    ]
    uv = ObjTexture("t.mtl", "palette", ((0.25, 0.5), (0.75, 0.5)), np.array([1]))
    lines = obj_text([tri], normal_digits=1, named=False, texture=uv).splitlines()
    assert lines[1:4] == ["mtllib t.mtl", "vt 0.250000 0.500000", "vt 0.750000 0.500000"]
    assert lines[-2:] == ["usemtl palette", "f 1/2/1 2/2/1 3/2/1"]


def test_joints_load_with_their_kind_axis_and_limits(client: int, tmp_path: Path) -> None:
    base = Link(shapes=(Shape("box", (0.1, 0.1, 0.02)),), mass=1.0)
    slider = Link(shapes=(Shape("cylinder", (0.01, 0.1)),), mass=0.2)
    tip = Link(shapes=(), mass=0.001)
    joints = (
        Joint(
            "slide",
            "prismatic",
            "base",
            "slider",
            xyz=(0, 0, 0.06),
            axis=(1, 0, 0),
            limit=Limit(-0.1, 0.15, 50, 1),
        ),
        Joint("tip_joint", "fixed", "slider", "tip", xyz=(0, 0, 0.05)),
    )
    path = tmp_path / "robot.urdf"
    path.write_text(urdf_text("robot", [("base", base), ("slider", slider), ("tip", tip)], joints))
    body = _load(client, path, useFixedBase=True)
    slide, fixed = (pb.getJointInfo(body, j, physicsClientId=client) for j in range(2))
    assert slide[1] == b"slide" and slide[2] == pb.JOINT_PRISMATIC and slide[12] == b"slider"
    assert (slide[8], slide[9], slide[10], slide[11]) == pytest.approx((-0.1, 0.15, 50, 1))
    assert tuple(slide[13]) == (1, 0, 0)
    assert fixed[2] == pb.JOINT_FIXED and fixed[12] == b"tip"
    with pytest.raises(ConfigError, match="needs an axis and a limit"):
        Joint("bad", "revolute", "base", "slider")
