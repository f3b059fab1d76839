"""Differential IK with placo on the FR3 URDF (the second backend, same interface as mink).

The URDF is the project's FR3 URDF with its visual elements removed and the obstacles added as
fixed links ``ik_obstacle_<name>`` with box collision geometry. placo's self-collision
constraint then runs on the loaded pairs (every arm link against every obstacle), which is how
placo avoids the environment. Each iteration solves one QP with

* a frame task on ``fr3_tcp`` (position and orientation),
* a joints task towards the ready pose,
* placo's joint limits (set to the IK's padded limits less ``min_distance_from_limits``) and
  velocity limits (``dq_max``, integrated over ``step_dt``),
* the collision constraint (margin ``collision_margin``, active within
  ``collision_detection_distance``),

with the floating base and the finger joints masked. placo weighs a soft task by its weight
times the squared error, mink by its cost squared, so the weights here are mink's costs squared:
both backends solve the same problem.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import placo
from numpy.typing import NDArray

from franka_icem.errors import IKError, ModelError
from franka_icem.ik.base import IKStep, orientation_error
from franka_icem.ik.config import IKConfig
from franka_icem.ik.obstacles import BoxObstacle
from franka_icem.limits import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, FR3_LIMITS, HOME_Q

__all__ = ["TCP_FRAME", "PlacoBackend", "urdf_with_obstacles"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

TCP_FRAME = "fr3_tcp"
OBSTACLE_PREFIX = "ik_obstacle_"


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence C-level stderr: placo prints every colliding link pair of the neutral
    configuration while it loads, before the collision pairs can be restricted."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no real file descriptor 2
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _default_urdf() -> Path:
    from franka_icem.robot import fr3_urdf_path

    return Path(fr3_urdf_path())


def _rpy(rot: Array) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = float(np.arcsin(-np.clip(rot[2, 0], -1.0, 1.0)))
    if abs(np.cos(pitch)) > 1e-9:
        roll = float(np.arctan2(rot[2, 1], rot[2, 2]))
        yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = float(np.arctan2(-rot[0, 1], rot[1, 1]))
    return roll, pitch, yaw


def urdf_with_obstacles(text: str, obstacles: Sequence[BoxObstacle]) -> tuple[str, str, list[str]]:
    """The URDF without visuals, with the obstacles as fixed links on the root link.

    Returns:
        (URDF text, root link name, names of the links that carry arm collision geometry).

    Raises:
        ModelError: if the URDF cannot be parsed.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"cannot parse the FR3 URDF: {exc}") from exc
    links = [link.get("name", "") for link in root.findall("link")]
    parents: dict[str, str] = {}
    first_moving = ""
    for joint in root.findall("joint"):
        child, parent = joint.find("child"), joint.find("parent")
        if child is None or parent is None:
            raise ModelError(f"URDF joint {joint.get('name')!r} lacks a parent or child")
        parents[child.get("link", "")] = parent.get("link", "")
        if joint.get("name") == ARM_JOINT_NAMES[0]:
            first_moving = child.get("link", "")
    roots = [name for name in links if name not in parents]
    if len(roots) != 1:
        raise ModelError(f"the FR3 URDF must have one root link, found {roots}")
    if not first_moving:
        raise ModelError(f"the FR3 URDF has no joint {ARM_JOINT_NAMES[0]!r}")
    base = roots[0]
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            link.remove(visual)

    def on_arm(name: str) -> bool:
        while True:
            if name == first_moving:
                return True
            if name not in parents:
                return False
            name = parents[name]

    arm_links = [link.get("name", "") for link in root.findall("link")
                 if link.find("collision") is not None and on_arm(link.get("name", ""))]
    for obstacle in obstacles:
        name = OBSTACLE_PREFIX + obstacle.name
        link = ET.SubElement(root, "link", name=name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "mass", value="1.0")
        ET.SubElement(inertial, "inertia", ixx="1", ixy="0", ixz="0", iyy="1", iyz="0", izz="1")
        coll = ET.SubElement(link, "collision")
        r, p, y = _rpy(obstacle.rotation())
        ET.SubElement(coll, "origin", xyz=" ".join(f"{v:.9g}" for v in obstacle.pos),
                      rpy=f"{r:.12g} {p:.12g} {y:.12g}")
        geometry = ET.SubElement(coll, "geometry")
        ET.SubElement(geometry, "box", size=" ".join(f"{2 * v:.9g}" for v in obstacle.half_size))
        joint = ET.SubElement(root, "joint", name=name + "_joint", type="fixed")
        ET.SubElement(joint, "parent", link=base)
        ET.SubElement(joint, "child", link=name)
    return ET.tostring(root, encoding="unicode"), base, arm_links


class PlacoBackend:
    """placo differential IK (see the module docstring).

    Args:
        config: IK settings.
        obstacles: boxes to keep away from.
        urdf_path: robot URDF (default: the project's FR3 URDF).
        tcp_frame: the TCP frame's name in the URDF.
    """

    name = "placo"

    def __init__(
        self, config: IKConfig, obstacles: Sequence[BoxObstacle] = (),
        urdf_path: str | Path | None = None, tcp_frame: str = TCP_FRAME,
    ) -> None:
        self.config = config
        path = Path(urdf_path) if urdf_path is not None else _default_urdf()
        try:
            raw = path.read_text()
        except OSError as exc:
            raise ModelError(f"cannot read the FR3 URDF {str(path)!r}: {exc}") from exc
        text, _, arm_links = urdf_with_obstacles(raw, obstacles)
        self._joints = list(ARM_JOINT_NAMES)
        self._obstacle_links = [OBSTACLE_PREFIX + o.name for o in obstacles]
        self._pairs = [[a, o] for a in arm_links for o in self._obstacle_links]
        self.robot = self._load(text)
        self._fk = self._load(text)
        if tcp_frame not in list(self.robot.frame_names()):
            raise ModelError(f"the FR3 URDF has no frame {tcp_frame!r}")
        self.tcp_frame = tcp_frame
        lo, hi = config.joint_bounds()
        for robot in (self.robot, self._fk):
            for i, name in enumerate(self._joints):
                robot.set_joint_limits(name, float(lo[i]), float(hi[i]))
                robot.set_velocity_limit(name, float(FR3_LIMITS.dq_max[i] * config.velocity_scale))

        solver = placo.KinematicsSolver(self.robot)
        solver.mask_fbase(True)
        for name in FINGER_JOINT_NAMES:
            if name in list(self.robot.joint_names()):
                solver.mask_dof(name)
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(True)
        solver.dt = config.step_dt
        self.solver = solver
        self.reset(HOME_Q)
        self.frame_task = solver.add_frame_task(self.tcp_frame, np.eye(4))
        self.frame_task.configure("tcp", "soft", config.position_cost**2, config.orientation_cost**2)
        posture = HOME_Q if config.posture is None else np.asarray(config.posture, dtype=np.float64)
        self.posture_task = solver.add_joints_task()
        self.posture_task.set_joints({n: float(v) for n, v in zip(self._joints, posture, strict=True)})
        self.posture_task.configure("posture", "soft", config.posture_cost**2)
        self.collision = None
        if self._pairs:
            self.collision = solver.add_avoid_self_collisions_constraint()
            self.collision.configure("obstacles", "hard", 1.0)
            self.collision.self_collisions_margin = config.collision_margin
            self.collision.self_collisions_trigger = config.collision_detection_distance

    def _load(self, text: str) -> placo.RobotWrapper:
        flags = 0 if self._pairs else placo.Flags.ignore_collisions
        try:
            with _quiet_stderr():
                robot = placo.RobotWrapper("", flags, text)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"placo cannot load the FR3 URDF: {exc}") from exc
        if self._pairs:
            with tempfile.NamedTemporaryFile("w", suffix=".json", delete=True) as fh:
                json.dump(self._pairs, fh)
                fh.flush()
                robot.load_collision_pairs(fh.name)
        return robot

    def _set(self, robot: placo.RobotWrapper, q: Array) -> None:
        for name, value in zip(self._joints, q, strict=True):
            robot.set_joint(name, float(value))
        robot.update_kinematics()

    # --- IKBackend ---------------------------------------------------------------------------
    def reset(self, q: Array) -> None:
        """Set the current configuration (7,) [rad]."""
        self._set(self.robot, np.asarray(q, dtype=np.float64))

    @property
    def q(self) -> Array:
        """(7,) [rad] the current arm configuration."""
        return np.array([self.robot.get_joint(n) for n in self._joints], dtype=np.float64)

    def solve(
        self, position: Array, rotation: Array, avoid_obstacles: bool = True, min_iterations: int = 0,
    ) -> IKStep:
        """Iterate towards the TCP pose (see :class:`~franka_icem.ik.base.IKBackend`).

        Raises:
            IKError: if placo's QP fails.
        """
        cfg = self.config
        target = np.eye(4)
        target[:3, :3] = rotation
        target[:3, 3] = position
        self.frame_task.T_world_frame = target
        tol_p = cfg.convergence * cfg.tolerance_pos
        tol_r = cfg.convergence * cfg.tolerance_rot
        pose = self.robot.get_T_world_frame(self.tcp_frame)
        pos = np.array(pose[:3, 3])
        pos_err = float(np.linalg.norm(pos - position))
        rot_err = orientation_error(pose[:3, :3], rotation)
        it = 0
        # a target already within the convergence band is not chased (see MinkBackend.solve)
        if self.collision is not None:
            self.collision.configure("obstacles", "hard" if avoid_obstacles else "soft",
                                     1.0 if avoid_obstacles else 0.0)
        while (pos_err > tol_p or rot_err > tol_r or it < min_iterations) and it < cfg.max_iterations:
            it += 1
            try:
                self.solver.solve(True)
            except RuntimeError as exc:
                raise IKError(f"placo found no IK step: {exc}") from exc
            self.robot.update_kinematics()
            pose = self.robot.get_T_world_frame(self.tcp_frame)
            pos = pose[:3, 3]
            pos_err = float(np.linalg.norm(pos - position))
            rot_err = orientation_error(pose[:3, :3], rotation)
        return IKStep(q=self.q, position=np.array(pos), position_error=pos_err,
                      orientation_error=rot_err, iterations=it)

    def tcp_pose(self, q: Array) -> tuple[Array, Array]:
        """TCP (position (3,) [m], rotation (3, 3)) at ``q`` (7,) [rad]."""
        self._set(self._fk, q)
        pose = np.array(self._fk.get_T_world_frame(self.tcp_frame))
        return pose[:3, 3].copy(), pose[:3, :3].copy()

    def obstacle_distance(self, q: Array) -> tuple[float, str]:
        """Smallest arm-obstacle distance [m] at ``q`` and the pair (``"link/obstacle"``)."""
        if not self._pairs:
            return float("inf"), ""
        self._set(self._fk, q)
        best, pair = float("inf"), ""
        geoms = self._fk.collision_model.geometryObjects
        for d in self._fk.distances():
            if d.min_distance < best:
                a = re.sub(r"_\d+$", "", geoms[d.objA].name)
                b = re.sub(r"_\d+$", "", geoms[d.objB].name).removeprefix(OBSTACLE_PREFIX)
                best, pair = float(d.min_distance), f"{a}/{b}"
        return best, pair
