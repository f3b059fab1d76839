"""Robot contacts during a replay: recorded every step, classified afterwards, merged into events.

Every MuJoCo contact that involves the robot (arm links, hand housing, fingers) is recorded with
its time, geoms, penetration and normal force. Once the replay is over and the grasp windows are
known (:func:`grasp_windows`), each record is classified:

- arm link or hand housing with the table, floor or shelf: unplanned, unless the pair is in
  ``ReplayConfig.allowed_contacts`` (by default only the base ``fr3_link0`` on the table/floor);
- arm link or hand housing with an object: unplanned (in a pushing task the hand may push the
  task's objects);
- robot with itself (a pair the model does not exclude): unplanned;
- a finger with the table, floor or shelf: unplanned when
  ``ReplayConfig.finger_static_contact_unsafe``;
- a finger with an object: planned only while that object is the target of a grasp window (from
  the approach before the closing action to the retreat after the opening action), or at any time
  in a pushing task.

Unplanned records of the same geom pair closer than :data:`MERGE_GAP` in time form one
:class:`ContactEvent`.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.replay.config import ReplayConfig
from franka_icem.replay.fr3_scene import FR3Scene, GeomRole

__all__ = ["MERGE_GAP", "ContactEvent", "ContactRecorder", "GraspWindow", "classify_contacts"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

MERGE_GAP = 0.005
"""[s] records of one geom pair closer in time than this belong to one event."""

_ROBOT = (int(GeomRole.ARM), int(GeomRole.FINGER))


@dataclass(frozen=True)
class GraspWindow:
    """A time span in which the fingers may touch one object.

    Attributes:
        object_index: the object (``object<k>``).
        t_start, t_end: [s] span.
        action_index: the closing gripper action that defines it.
    """

    object_index: int
    t_start: float
    t_end: float
    action_index: int


@dataclass(frozen=True)
class ContactEvent:
    """One unplanned contact: a geom pair in touch over a time span.

    Attributes:
        kind: ``arm-static``, ``arm-object``, ``finger-static``, ``finger-object`` or ``self``.
        robot_body, robot_geom: the robot part.
        other_body, other_geom: what it touched.
        t_start, t_end: [s] first and last step in contact.
        max_penetration: [m] deepest penetration (MuJoCo's negative contact distance).
        max_force: [N] largest normal force.
    """

    kind: str
    robot_body: str
    robot_geom: str
    other_body: str
    other_geom: str
    t_start: float
    t_end: float
    max_penetration: float
    max_force: float

    def describe(self) -> str:
        """One line for reports."""
        return (f"{self.robot_body} ({self.robot_geom}) touches {self.other_geom} at t = "
                f"{self.t_start:.3f} s for {1e3 * (self.t_end - self.t_start + SAMPLE_PERIOD):.0f} ms, "
                f"{1e3 * self.max_penetration:.1f} mm deep, {self.max_force:.1f} N")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


class ContactRecorder:
    """Collects the robot's contacts step by step (numpy over ``data.contact``; cheap when none).

    Args:
        scene: the FR3 scene (geom roles).
    """

    def __init__(self, scene: FR3Scene) -> None:
        self.scene = scene
        self._step: list[int] = []
        self._g1: list[int] = []
        self._g2: list[int] = []
        self._pen: list[float] = []
        self._force: list[float] = []
        self._f6 = np.zeros(6)

    def record(self, model: mujoco.MjModel, data: mujoco.MjData, step: int) -> bool:
        """Record this step's robot contacts.

        Returns:
            Whether a finger touches anything that is not the robot (for the grasp model).
        """
        n = int(data.ncon)
        if n == 0:
            return False
        geom = np.asarray(data.contact.geom[:n], dtype=np.int64)
        role = self.scene.geom_role[geom]
        robot = np.isin(role, _ROBOT)
        involved = np.flatnonzero(robot.any(axis=1))
        finger_blocked = False
        for i in involved:
            r1, r2 = bool(robot[i, 0]), bool(robot[i, 1])
            # robot part first
            g_r, g_o = (int(geom[i, 0]), int(geom[i, 1])) if r1 else (int(geom[i, 1]), int(geom[i, 0]))
            mujoco.mj_contactForce(model, data, int(i), self._f6)
            self._step.append(step)
            self._g1.append(g_r)
            self._g2.append(g_o)
            self._pen.append(max(0.0, -float(data.contact.dist[i])))
            self._force.append(abs(float(self._f6[0])))
            if not (r1 and r2) and self.scene.geom_role[g_r] == GeomRole.FINGER:
                finger_blocked = True
        return finger_blocked

    def arrays(self) -> tuple[IntArray, IntArray, IntArray, Array, Array]:
        """(step, robot geom, other geom, penetration [m], normal force [N]) of every record."""
        return (np.asarray(self._step, dtype=np.int64), np.asarray(self._g1, dtype=np.int64),
                np.asarray(self._g2, dtype=np.int64), np.asarray(self._pen, dtype=np.float64),
                np.asarray(self._force, dtype=np.float64))


def _kind(role_robot: int, role_other: int) -> str:
    part = "finger" if role_robot == GeomRole.FINGER else "arm"
    if role_other in _ROBOT:
        return "self"
    if role_other == GeomRole.OBJECT:
        return f"{part}-object"
    return f"{part}-static"


def classify_contacts(
    recorder: ContactRecorder,
    times: Array,
    windows: list[GraspWindow],
    task_name: str,
    config: ReplayConfig,
) -> tuple[list[ContactEvent], int]:
    """Turn the recorded robot contacts into unplanned contact events.

    Args:
        recorder: the contacts of the replay.
        times: (N,) [s] time of each simulation step index.
        windows: where the fingers may touch which object.
        task_name: the task (pushing tasks may touch their objects).
        config: allow-list and thresholds.

    Returns:
        (events in order of their start, number of planned contact records that were dropped).
    """
    scene = recorder.scene
    step, g_r, g_o, pen, force = recorder.arrays()
    if step.size == 0:
        return [], 0
    t = times[step]
    relevant = (force > config.min_contact_force) | (pen > config.min_penetration)
    role_r = scene.geom_role[g_r]
    role_o = scene.geom_role[g_o]
    obj = scene.geom_object[g_o]
    pushing = task_name in config.pushing_tasks
    planned = np.zeros(step.size, dtype=bool)
    # allow-listed pairs (robot body, other geom or body)
    pairs: dict[tuple[int, int], bool] = {}
    for k in range(step.size):
        key = (int(g_r[k]), int(g_o[k]))
        if key not in pairs:
            rb = scene.geom_body_label[key[0]]
            names = (scene.geom_label[key[1]], scene.geom_body_label[key[1]])
            pairs[key] = any(fnmatch.fnmatchcase(rb, a) and any(fnmatch.fnmatchcase(n, b) for n in names)
                             for a, b in config.allowed_contacts)
        planned[k] = pairs[key]
    finger = role_r == GeomRole.FINGER
    hand = np.array([scene.geom_body_label[g] == "fr3_hand" for g in g_r], dtype=bool)
    on_object = role_o == GeomRole.OBJECT
    on_static = role_o == GeomRole.STATIC
    if pushing:
        planned |= (finger | hand) & on_object
    else:
        for w in windows:
            inside = (t >= w.t_start - 1e-9) & (t <= w.t_end + 1e-9)
            planned |= finger & on_object & (obj == w.object_index) & inside
    if not config.finger_static_contact_unsafe:
        planned |= finger & on_static
    unplanned = relevant & ~planned
    dropped = int(np.count_nonzero(relevant & planned))
    events: list[ContactEvent] = []
    open_events: dict[tuple[int, int], dict[str, Any]] = {}
    for k in np.flatnonzero(unplanned):
        key = (int(g_r[k]), int(g_o[k]))
        cur = open_events.get(key)
        if cur is not None and t[k] - cur["t_end"] <= MERGE_GAP + 1e-9:
            cur["t_end"] = float(t[k])
            cur["max_penetration"] = max(cur["max_penetration"], float(pen[k]))
            cur["max_force"] = max(cur["max_force"], float(force[k]))
            continue
        if cur is not None:
            events.append(_event(scene, key, cur))
        open_events[key] = {"t_start": float(t[k]), "t_end": float(t[k]),
                            "max_penetration": float(pen[k]), "max_force": float(force[k]),
                            "kind": _kind(int(role_r[k]), int(role_o[k]))}
    for key, cur in open_events.items():
        events.append(_event(scene, key, cur))
    events.sort(key=lambda e: (e.t_start, e.robot_geom, e.other_geom))
    return events, dropped


def _event(scene: FR3Scene, key: tuple[int, int], cur: dict[str, Any]) -> ContactEvent:
    return ContactEvent(
        kind=cur["kind"],
        robot_body=scene.geom_body_label[key[0]],
        robot_geom=scene.geom_label[key[0]],
        other_body=scene.geom_body_label[key[1]],
        other_geom=scene.geom_label[key[1]],
        t_start=cur["t_start"],
        t_end=cur["t_end"],
        max_penetration=cur["max_penetration"],
        max_force=cur["max_force"],
    )
