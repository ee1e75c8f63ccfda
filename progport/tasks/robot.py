"""The arm: pybullet_data's Franka Panda with its hand replaced by a generated suction or spatula tool.

Motions use inverse kinematics computed on a kinematic twin in a separate DIRECT client (so IK never
disturbs the simulated arm) and joint-space interpolation executed by position motors. Every limit is
a number of simulation steps, never wall-clock time. The suction tool attaches an object with a fixed
constraint to the body it touches, as in Ravens.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from progport.errors import ConfigError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Joint, Limit, Link, Shape, joint_xml, link_xml
from progport.tasks.geometry import Vec3, quat_multiply, yaw_quat

ToolName = Literal["suction", "spatula"]
RAIL_LINK = "rail"
TOOL_LINK = "tool"
TIP_LINK = "tip"
DOWN = (1.0, 0.0, 0.0, 0.0)  # tool z axis pointing at the table
TOOL_GREY = (0.55, 0.55, 0.6, 1.0)


@dataclass(frozen=True)
class ToolSpec:
    """A tool mounted on the flange: its shapes (in the flange frame, z along the approach) and tip offset."""

    name: ToolName
    length: float
    shapes: tuple[Shape, ...]


def _suction() -> ToolSpec:
    length = 0.11
    rod = Shape("cylinder", (0.012, length - 0.01), xyz=(0.0, 0.0, (length - 0.01) / 2), rgba=TOOL_GREY)
    cup = Shape("cylinder", (0.014, 0.01), xyz=(0.0, 0.0, length - 0.005), rgba=(0.1, 0.1, 0.1, 1.0))
    return ToolSpec("suction", length, (rod, cup))


def _spatula() -> ToolSpec:
    length = 0.14
    rod = Shape("cylinder", (0.01, length - 0.04), xyz=(0.0, 0.0, (length - 0.04) / 2), rgba=TOOL_GREY)
    blade = Shape("box", (0.006, 0.09, 0.04), xyz=(0.0, 0.0, length - 0.02), rgba=(0.2, 0.2, 0.2, 1.0))
    return ToolSpec("spatula", length, (rod, blade))


TOOLS: dict[str, Callable[[], ToolSpec]] = {"suction": _suction, "spatula": _spatula}


def tool_spec(name: str) -> ToolSpec:
    """The tool named ``name`` ("suction" or "spatula")."""
    if name not in TOOLS:
        raise ConfigError(f"unknown tool {name!r} (valid: {', '.join(TOOLS)})")
    return TOOLS[name]()


def panda_dir() -> Path:
    """Folder of the Franka Panda model shipped with pybullet_data."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "franka_panda"


def robot_urdf(cache: AssetCache, tool: str, rail: tuple[float, float] | None = None) -> Path:
    """Write (once) the Panda arm links 0-8 plus ``tool`` and a ``tip`` frame; returns the URDF path.

    With ``rail`` = (lower, upper) the arm stands on a prismatic joint along world x (a linear axis);
    without it the file is the fixed-base kinematic twin used for IK.
    """
    spec = tool_spec(tool)
    source = panda_dir() / "panda.urdf"
    params = {"tool": tool, "panda": str(source), "size": source.stat().st_size, "rail": rail, "v": 4}

    def build(folder: Path) -> str:
        tree = ET.parse(source)
        root = tree.getroot()
        keep = {f"panda_link{i}" for i in range(9)}
        for el in list(root):
            child = el.find("child")
            if (el.tag == "link" and el.get("name") not in keep) or (
                el.tag == "joint" and child is not None and child.get("link") not in keep
            ):
                root.remove(el)
        for link in root.iter("link"):
            for visual in link.findall("visual"):
                mesh = visual.find("geometry/mesh")
                if mesh is None:
                    continue
                if rail is None:  # the kinematic twin is never rendered
                    link.remove(visual)
                    continue
                # Coarse collision meshes as visuals: TinyRenderer draws the fine ones 15x slower.
                rel = (mesh.get("filename") or "").replace("/visual/", "/collision/").replace(".dae", ".obj")
                mesh.set("filename", rel)
        for mesh in root.iter("mesh"):
            rel = (mesh.get("filename") or "").replace("package://", "")
            mesh.set("filename", os.fspath(panda_dir() / rel))
        root.append(ET.fromstring(link_xml(TOOL_LINK, Link(shapes=spec.shapes, mass=0.1))))
        root.append(ET.fromstring(link_xml(TIP_LINK, Link(shapes=(), mass=0.001))))
        root.append(ET.fromstring(joint_xml(Joint("tool_joint", "fixed", "panda_link8", TOOL_LINK))))
        tip = Joint("tip_joint", "fixed", TOOL_LINK, TIP_LINK, xyz=(0.0, 0.0, spec.length))
        root.append(ET.fromstring(joint_xml(tip)))
        if rail is not None:
            carriage = Link(shapes=(), mass=5.0)
            root.insert(0, ET.fromstring(link_xml(RAIL_LINK, carriage)))
            slide = Joint(
                "rail_joint",
                "prismatic",
                RAIL_LINK,
                "panda_link0",
                axis=(1.0, 0.0, 0.0),
                limit=Limit(lower=rail[0], upper=rail[1], effort=2000.0, velocity=1.0),
            )
            root.append(ET.fromstring(joint_xml(slide)))
        stem = f"panda_{tool}{'_rail' if rail else ''}"
        root.set("name", stem)
        name = f"{stem}.urdf"
        tree.write(folder / name)
        return name

    return cache.get("robot", params, build)


def twin_body(twin: Any, urdf: str) -> int:
    """The body of ``urdf`` in the kinematic twin client, loaded on first use (the twin is never reset)."""
    for body in range(twin.getNumBodies()):
        if twin.getBodyInfo(body)[1].decode() == Path(urdf).stem:
            return body
    return int(twin.loadURDF(urdf, [0, 0, 0], useFixedBase=True))


@dataclass(frozen=True)
class RobotConfig:
    """Mounting and motion limits (all durations in simulation steps).

    A Panda reaches from about 0.3 m to 0.8 m with its tool pointing down, less than the workspace
    spans (0.25 m to 0.9 m from CLIPort's base position), so the arm stands on a linear axis along x
    (``rail``): before each motion the carriage moves so the target lies about ``reach`` m away.
    """

    rail: tuple[float, float] = (-0.10, 0.15)  # carriage travel along world x (m)
    reach: float = 0.5  # preferred horizontal distance from the arm's axis to the tip target
    home_tip: Vec3 = (0.45, 0.0, 0.42)  # above the camera's near plane: the arm never shows in images
    home_seed: tuple[float, ...] = (0.0, -0.85, 0.0, -2.6, 0.0, 1.75, 0.785)
    joint_step: float = 0.03  # largest revolute joint change commanded per step (rad)
    rail_step: float = 0.004  # largest carriage move commanded per step (m)
    settle_tol: float = 4e-3  # joint tracking error accepted at the end of a motion (rad)
    settle_steps: int = 24  # extra steps allowed to reach a commanded configuration
    force: float = 500.0
    position_gain: float = 0.6  # PyBullet's default 0.1 tracks too slowly for step-counted motions
    ik_iterations: int = 4
    ik_tol: float = 5e-4


class Robot:
    """The Panda on its rail in ``client``; ``ik`` solves on a fixed-base twin in its own client.

    Joint vectors ``q`` are (carriage x, seven arm joints).
    """

    def __init__(self, client: Any, twin: Any, cache: AssetCache, tool: str, config: RobotConfig) -> None:
        self.client = client
        self.twin = twin
        self.config = config
        self.tool = tool_spec(tool)
        self.body = client.loadURDF(
            os.fspath(robot_urdf(cache, tool, config.rail)), [0, 0, 0], useFixedBase=True
        )
        self.twin_body = twin_body(twin, os.fspath(robot_urdf(cache, tool)))
        self.joints = self._movable(client, self.body)
        self.twin_joints = self._movable(twin, self.twin_body)
        self._twin_com = tuple(float(v) for v in twin.getDynamicsInfo(self.twin_body, -1)[3])
        n = client.getNumJoints(self.body)
        names = {client.getJointInfo(self.body, j)[12].decode(): j for j in range(n)}
        tnames = {
            twin.getJointInfo(self.twin_body, j)[12].decode(): j
            for j in range(twin.getNumJoints(self.twin_body))
        }
        self.tool_link = names[TOOL_LINK]
        self.tip_link = names[TIP_LINK]
        self.twin_tip = tnames[TIP_LINK]
        info = [client.getJointInfo(self.body, j) for j in self.joints]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        self.held: int | None = None
        self._constraint: int | None = None
        self.home_q = self._solve_home()
        self.reset_joints(self.home_q)

    @staticmethod
    def _movable(client: Any, body: int) -> list[int]:
        kinds = (client.JOINT_REVOLUTE, client.JOINT_PRISMATIC)
        return [j for j in range(client.getNumJoints(body)) if client.getJointInfo(body, j)[2] in kinds]

    # ----- kinematics -------------------------------------------------------------------------
    def _solve_home(self) -> np.ndarray:
        seed = np.concatenate([[0.0], self.config.home_seed])
        q = self.ik(self.config.home_tip, 0.0, seed=seed)
        if q is None:
            raise ConfigError(f"the arm cannot reach its home tip position {self.config.home_tip}")
        return q

    def tip_orientation(self, yaw: float) -> tuple[float, float, float, float]:
        """World orientation of the tip frame pointing down, rotated by ``yaw`` about the world z axis."""
        return quat_multiply(yaw_quat(yaw), DOWN)

    def carriage_for(self, pos: Vec3) -> float:
        """Carriage position putting ``pos`` about ``reach`` m from the arm's axis (within the rail)."""
        lo, hi = self.config.rail
        along = math.sqrt(max(self.config.reach**2 - pos[1] ** 2, 0.0))
        return float(np.clip(pos[0] - along, lo, hi))

    def ik(self, pos: Vec3, yaw: float, seed: np.ndarray | None = None) -> np.ndarray | None:
        """Joints (carriage, arm) putting the tip at ``pos`` pointing down with ``yaw``; None if unreachable."""
        tw, body = self.twin, self.twin_body
        start = self.joint_positions() if seed is None else np.asarray(seed, dtype=np.float64)
        carriage = self.carriage_for(pos)
        com = self._twin_com  # PyBullet places a base by its inertial frame, not its link frame
        tw.resetBasePositionAndOrientation(body, [carriage + com[0], com[1], com[2]], [0, 0, 0, 1])
        lower, upper = self.lower[1:], self.upper[1:]
        orn = self.tip_orientation(yaw)
        best: tuple[float, np.ndarray] | None = None
        seeds = (start[1:], np.asarray(self.config.home_seed, dtype=np.float64))
        for attempt, q0 in enumerate(seeds):
            q = q0.copy()
            use_null_space = attempt == 1  # the home seed with null-space IK avoids local minima
            for _ in range(self.config.ik_iterations):
                self._set_twin(q)
                kwargs: dict[str, Any] = {"maxNumIterations": 100, "residualThreshold": 1e-6}
                if use_null_space:
                    kwargs.update(
                        lowerLimits=lower.tolist(),
                        upperLimits=upper.tolist(),
                        jointRanges=(upper - lower).tolist(),
                        restPoses=list(self.config.home_seed),
                    )
                    use_null_space = False  # only the first iteration uses the null space; then refine
                sol = tw.calculateInverseKinematics(body, self.twin_tip, pos, orn, **kwargs)
                q = np.clip(np.asarray(sol[: len(self.twin_joints)], dtype=np.float64), lower, upper)
                err = self._fk_error(q, pos, orn)
                if best is None or err < best[0]:
                    best = (err, q.copy())
                if err < self.config.ik_tol:
                    return np.concatenate([[carriage], q])
        assert best is not None
        return np.concatenate([[carriage], best[1]]) if best[0] < 5 * self.config.ik_tol else None

    def _set_twin(self, q: np.ndarray) -> None:
        for k, j in enumerate(self.twin_joints):
            self.twin.resetJointState(self.twin_body, j, float(q[k]))

    def _fk_error(self, q: np.ndarray, pos: Vec3, orn: tuple[float, float, float, float]) -> float:
        self._set_twin(q)
        state = self.twin.getLinkState(self.twin_body, self.twin_tip, computeForwardKinematics=True)
        pos_err = float(np.linalg.norm(np.asarray(state[4]) - np.asarray(pos)))
        dot = abs(float(np.dot(np.asarray(state[5]), np.asarray(orn))))
        return pos_err + 0.05 * (1.0 - min(dot, 1.0))

    # ----- state ------------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        """Current (carriage, arm joints) positions."""
        return np.array([s[0] for s in self.client.getJointStates(self.body, self.joints)])

    def reset_joints(self, q: np.ndarray) -> None:
        """Teleport the arm to ``q`` at rest and hold it there (episode start only)."""
        for k, j in enumerate(self.joints):
            self.client.resetJointState(self.body, j, float(q[k]))
        self._command(q)

    def tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and orientation (xyzw) of the tool tip."""
        state = self.client.getLinkState(self.body, self.tip_link, computeForwardKinematics=True)
        return np.asarray(state[4]), np.asarray(state[5])

    def _command(self, q: np.ndarray) -> None:
        self.client.setJointMotorControlArray(
            self.body,
            self.joints,
            self.client.POSITION_CONTROL,
            targetPositions=q.tolist(),
            forces=[self.config.force * 4] + [self.config.force] * (len(self.joints) - 1),
            positionGains=[self.config.position_gain] * len(self.joints),
        )

    # ----- motion -----------------------------------------------------------------------------
    def _steps_for(self, delta: np.ndarray, scale: float) -> int:
        rail = abs(float(delta[0])) / self.config.rail_step
        arm = float(np.max(np.abs(delta[1:]))) / self.config.joint_step
        return max(1, math.ceil(max(rail, arm) / scale))

    def move_joints(
        self,
        target: np.ndarray,
        step: Callable[[], None],
        stop: Callable[[], bool] | None = None,
        n_steps: int | None = None,
        settle: bool = True,
    ) -> tuple[int, bool]:
        """Drive to ``target`` by linear joint interpolation; returns (steps used, stopped early by ``stop``).

        ``n_steps`` fixes the interpolation length (default: the speed limits decide); ``settle`` waits
        (at most ``settle_steps``) for the joints to track the target at the end.
        """
        start = self.joint_positions()
        delta = np.asarray(target) - start
        n = n_steps or self._steps_for(delta, 1.0)
        used = 0
        for i in range(1, n + 1):
            self._command(start + delta * (i / n))
            step()
            used += 1
            if stop is not None and stop():
                self._command(self.joint_positions())
                return used, True
        for _ in range(self.config.settle_steps if settle else 0):
            if float(np.max(np.abs(self.joint_positions() - target))) < self.config.settle_tol:
                break
            step()
            used += 1
            if stop is not None and stop():
                self._command(self.joint_positions())
                return used, True
        return used, False

    def move_line(
        self,
        start: Vec3,
        end: Vec3,
        yaw: float,
        speed: float,
        step: Callable[[], None],
        stop: Callable[[], bool] | None = None,
        waypoint: float = 0.02,
        settle: bool = True,
    ) -> tuple[int, bool, bool]:
        """Straight tip motion at ``speed`` m/step; returns (steps, stopped by ``stop``, every IK solved).

        ``settle`` waits at the end for the joints to track the last waypoint (precise stops only).
        """
        a, b = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
        length = float(np.linalg.norm(b - a))
        segments = max(1, math.ceil(length / waypoint))
        seg_steps = max(1, math.ceil(length / segments / speed))
        used = 0
        for s in range(1, segments + 1):
            point = a + (b - a) * (s / segments)
            q = self.ik((float(point[0]), float(point[1]), float(point[2])), yaw)
            if q is None:
                return used, False, False
            steps, stopped = self.move_joints(
                q, step, stop, n_steps=seg_steps, settle=settle and s == segments
            )
            used += steps
            if stopped:
                return used, True, True
        return used, False, True

    # ----- suction ----------------------------------------------------------------------------
    def touching(self) -> tuple[int, int] | None:
        """The first (body, link) other than the robot touching the tool, or the held object's contact."""
        c = self.client
        if self.held is not None:
            for pt in c.getContactPoints(bodyA=self.held):
                if pt[2] not in (self.body, self.held):
                    return int(pt[2]), int(pt[4])
            return None
        for pt in c.getContactPoints(bodyA=self.body, linkIndexA=self.tool_link):
            if pt[2] != self.body:
                return int(pt[2]), int(pt[4])
        return None

    def attach(self, body: int, link: int = -1) -> bool:
        """Fix ``body`` to the tool where it is now (only movable bodies); returns whether it attached."""
        c = self.client
        if c.getDynamicsInfo(body, link)[0] <= 0:
            return False
        tool = c.getLinkState(self.body, self.tool_link, computeForwardKinematics=True)
        if link == -1:
            obj_pos, obj_orn = c.getBasePositionAndOrientation(body)
        else:
            st = c.getLinkState(body, link, computeForwardKinematics=True)
            obj_pos, obj_orn = st[0], st[1]
        inv_pos, inv_orn = c.invertTransform(tool[0], tool[1])
        rel_pos, rel_orn = c.multiplyTransforms(inv_pos, inv_orn, obj_pos, obj_orn)
        self._constraint = c.createConstraint(
            parentBodyUniqueId=self.body,
            parentLinkIndex=self.tool_link,
            childBodyUniqueId=body,
            childLinkIndex=link,
            jointType=c.JOINT_FIXED,
            jointAxis=(0, 0, 0),
            parentFramePosition=rel_pos,
            parentFrameOrientation=rel_orn,
            childFramePosition=(0, 0, 0),
            childFrameOrientation=(0, 0, 0, 1),
        )
        c.changeConstraint(self._constraint, maxForce=200.0)
        self.held = body
        return True

    def release(self) -> None:
        """Drop whatever the suction holds."""
        if self._constraint is not None:
            self.client.removeConstraint(self._constraint)
        self._constraint = None
        self.held = None
