"""What the model-based checks share: the robot model, TCP poses, gripper widths, grasp phases.

Grasp phases follow the gripper actions: a ``grasp`` picks the scene object the TCP is in (the
nearest object whose box, grown by ``GRASP_CAPTURE``, contains the TCP); from then on the object
moves rigidly with the TCP, its mass is a payload at the TCP and it is not an obstacle; the next
``move`` (opening) releases it where the TCP put it, and it is an obstacle again at that pose.

When the plan carries the twin's object poses (``CartesianPlan.objects``) and the trajectory's
metadata names the plan waypoint of each gripper action (``ik.events``), objects are placed where
the twin had them instead: at a grasp, where it was grasped; during each phase, where the twin had
every free object at the phase's end (a released object where it came to rest). An object the
twin moved by more than ``MOVING_OBJECT`` during a phase without holding it (pushed, or settling)
is no obstacle in that phase: where it was in between is not known.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.trajectory_io.timeline import HOLD, Timeline
from franka_icem.validation.config import ValidationConfig
from franka_icem.validation.obstacles import SceneBox
from franka_icem.validation.report import Violation
from franka_icem.validation.robot_model import ValidationModel, load_validation_model
from franka_icem.validation.scene import quat_to_matrix

__all__ = ["GRASP_CAPTURE", "CheckContext", "GraspPhase", "tcp_poses"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

MOVING_OBJECT = 0.01
"""How far [m] the twin must move a free object during a grasp phase for it to count as moving."""

TRACKED_OBJECT = 0.0005
"""How far [m] a free object must move during a grasp phase for its pose to be followed along
the phase (:attr:`GraspPhase.object_track`) instead of taken at the phase's end."""

GRASP_CAPTURE = 0.03
"""How far [m] outside an object's box the TCP may be for a grasp to pick that object."""


def tcp_poses(vm: ValidationModel, q: Array, widths: Array | None = None) -> tuple[Array, Array]:
    """TCP positions (N, 3) [m] and rotations (N, 3, 3) in the base frame, by pinocchio FK."""
    import pinocchio as pin

    full = vm.full_q(np.atleast_2d(q), 0.08 if widths is None else widths)
    pos = np.empty((full.shape[0], 3))
    rot = np.empty((full.shape[0], 3, 3))
    model, data, frame = vm.model, vm.data, vm.tcp_frame
    for k, qk in enumerate(full):
        pin.forwardKinematics(model, data, qk)
        placement = pin.updateFramePlacement(model, data, frame)
        pos[k] = placement.translation
        rot[k] = placement.rotation
    return pos, rot


def _pose_matrix(pose: Array) -> Array:
    """(4, 4) transform of a (7,) pose: position [m] and unit quaternion (w, x, y, z)."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = quat_to_matrix(pose[3:]), pose[:3]
    return T


@dataclass(frozen=True)
class GraspPhase:
    """Rows during which the same object (or none) is held.

    Attributes:
        first_row, last_row: inclusive row range.
        held: name of the held object, or None.
        payload: [kg] mass carried at the TCP.
        object_poses: (4, 4) pose of every scene object that is not held, by name.
        moving: objects the twin moved during the phase without holding them (pushed, or
            settling after a release): where they are between its ends is unknown, so they are
            no obstacle here (the FR3 replay checks that contact physically).
        object_track: where the twin nudged a free object during the phase by more than
            :data:`TRACKED_OBJECT` but no more than :data:`MOVING_OBJECT` (a held block set down
            against the tower; not the object let go of at the phase's start), consecutive row
            ranges ``(first_row, last_row, poses)`` with the poses those objects had at the plan
            waypoint the rows follow (rows matched to waypoints by arc length along the TCP
            path); ``object_poses`` holds the phase-end poses. Empty when nothing moved so or the
            plan carries no object poses.
    """

    first_row: int
    last_row: int
    held: str | None
    payload: float
    object_poses: dict[str, Array] = field(default_factory=dict)
    moving: frozenset[str] = frozenset()
    object_track: tuple[tuple[int, int, dict[str, Array]], ...] = ()


@dataclass
class CheckContext:
    """One validation run's shared state (built lazily, once)."""

    tl: Timeline
    cfg: ValidationConfig
    boxes: tuple[SceneBox, ...]
    notes: list[Violation] = field(default_factory=list)
    plan: CartesianPlan | None = None

    @cached_property
    def model(self) -> ValidationModel:
        """The pinocchio model (raises ModelError when unavailable)."""
        return load_validation_model(self.cfg.robot)

    @cached_property
    def widths(self) -> Array:
        """(N,) [m] commanded gripper opening per row (the new width during a gripper action)."""
        w = np.full(self.tl.num_rows, self.tl.initial_gripper_width)
        for (first, _), act in zip(self.tl.action_rows, self.tl.gripper_actions, strict=True):
            w[first:] = act.width
        return w

    @cached_property
    def tcp(self) -> tuple[Array, Array]:
        """TCP positions (N, 3) and rotations (N, 3, 3) of every row."""
        return tcp_poses(self.model, self.tl.q, self.widths)

    def _payload(self, obj: SceneBox | None) -> float:
        if self.cfg.payload_mass is not None:
            return self.cfg.payload_mass
        if obj is not None and obj.mass > 0:
            return obj.mass
        return self.cfg.default_payload_mass

    @cached_property
    def phases(self) -> list[GraspPhase]:
        """Grasp phases covering every row, in order."""
        objects = {b.name: b.transform() for b in self.boxes if b.kind == "object"}
        by_name = {b.name: b for b in self.boxes}
        pos, rot = self.tcp
        times = self.tl.nominal_time()
        phases: list[GraspPhase] = []
        held: str | None = None
        holding = False
        tcp_T_obj = np.eye(4)
        start = 0
        twin = self._twin_object_poses()
        since = twin[0] if twin is not None else None  # twin poses at the phase's start
        waypoints = self._twin_waypoints()
        since_wp = 0  # the plan waypoint of the phase's start
        released: str | None = None  # the object the hand let go of at the phase's start

        def moved(end: dict[str, Array] | None, holding_name: str | None) -> frozenset[str]:
            if end is None or since is None:
                return frozenset()
            return frozenset(n for n, T in end.items() if n != holding_name and n in since
                             and np.linalg.norm(T[:3, 3] - since[n][:3, 3]) > MOVING_OBJECT)

        for k, ((first, _), act) in enumerate(zip(self.tl.action_rows, self.tl.gripper_actions,
                                                  strict=True)):
            row = max(first - 1, 0)
            world_T_tcp = np.eye(4)
            world_T_tcp[:3, :3], world_T_tcp[:3, 3] = rot[row], pos[row]
            change = (act.kind == "grasp") or (act.kind == "move" and holding)
            if not change:
                continue
            if twin is not None:  # where the twin had the free objects when this action came
                objects.update({n: T for n, T in twin[k].items() if n != held})
            gone = moved(twin[k] if twin is not None else None, held)
            phases.append(GraspPhase(start, first - 1, held,
                                     self._payload(by_name.get(held) if held else None) if holding else 0.0,
                                     {n: T for n, T in objects.items() if n != held}, gone,
                                     self._track(start, first - 1, since_wp, waypoints[k] if waypoints else 0,
                                                 held, released, gone)))
            since = twin[k] if twin is not None else None
            since_wp = waypoints[k] if waypoints else 0
            released = held if act.kind != "grasp" else None  # let go at the next phase's start
            start = first
            if act.kind == "grasp":
                if twin is not None:
                    objects.update(twin[k])
                held = self._pick(objects, by_name, pos[row])
                holding = True
                if held is None and objects:
                    self.notes.append(Violation(
                        kind="grasp_without_object", joint=None, time=float(times[row]), value=0.0,
                        bound=GRASP_CAPTURE, severity="warning", sample=row,
                        detail="grasp with no scene object at the TCP; none is treated as held",
                    ))
                if held is not None:
                    tcp_T_obj = np.linalg.inv(world_T_tcp) @ objects[held]
                    # the closing fingers centre the object between them (the hand's y axis)
                    tcp_T_obj[1, 3] = 0.0
            else:
                if held is not None:
                    if twin is not None and held in twin[k]:  # where the twin set it down
                        objects[held] = twin[k][held]
                    else:
                        objects[held] = world_T_tcp @ tcp_T_obj
                held, holding = None, False
        end = twin[len(self.tl.gripper_actions)] if twin is not None else None
        if end is not None:
            objects.update({n: T for n, T in end.items() if n != held})
        gone = moved(end, held)
        last_wp = self.plan.num_steps if waypoints and self.plan is not None else 0
        phases.append(GraspPhase(start, self.tl.num_rows - 1, held,
                                 self._payload(by_name.get(held) if held else None) if holding else 0.0,
                                 {n: T for n, T in objects.items() if n != held}, gone,
                                 self._track(start, self.tl.num_rows - 1, since_wp, last_wp, held, released,
                                             gone)))
        return [p for p in phases if p.last_row >= p.first_row]

    def _track(self, first_row: int, last_row: int, wp_start: int, wp_end: int, held: str | None,
               released: str | None, gone: frozenset[str]) -> tuple[tuple[int, int, dict[str, Array]], ...]:
        """:attr:`GraspPhase.object_track` of the rows ``first_row..last_row`` that follow the plan
        waypoints ``wp_start..wp_end``. The object let go of at the phase's start is not
        followed: it settles from the fingers onto its support while they open (stack3 seed 0:
        1.2 mm down), and the phase-end pose is where it was set down."""
        plan = self.plan
        if (plan is None or plan.objects is None or last_row < first_row or wp_end <= wp_start
                or not self._twin_waypoints()):
            return ()
        names = [b.name for b in self.boxes if b.kind == "object"]
        objs = plan.objects[wp_start:wp_end + 1]  # (m, n, 7)
        span = np.max(np.linalg.norm(objs[:, :, :3] - objs[-1:, :, :3], axis=-1), axis=0)  # (n,)
        tracked = [i for i in range(objs.shape[1]) if f"object{i}" in names
                   and f"object{i}" not in (held, released) and f"object{i}" not in gone
                   and span[i] > TRACKED_OBJECT]
        if not tracked:
            return ()
        # each row follows the waypoint at the same fraction of the TCP path's arc length
        pos = self.tcp[0][first_row:last_row + 1]
        s_rows = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        wp_tcp = plan.tcp[wp_start:wp_end + 1]
        s_wp = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp_tcp, axis=0), axis=1))])
        if s_rows[-1] <= 1e-9 or s_wp[-1] <= 1e-9:
            wp_of_row = np.full(pos.shape[0], wp_end - wp_start)
        else:
            frac = np.interp(s_rows / s_rows[-1], s_wp / s_wp[-1], np.arange(s_wp.size))
            wp_of_row = np.rint(frac).astype(np.int64)
        out: list[tuple[int, int, dict[str, Array]]] = []
        first = 0
        for r in range(1, wp_of_row.size + 1):
            if r == wp_of_row.size or wp_of_row[r] != wp_of_row[first]:
                w = int(wp_of_row[first])
                out.append((first_row + first, first_row + r - 1,
                            {f"object{i}": _pose_matrix(objs[w, i]) for i in tracked}))
                first = r
        return tuple(out)

    def _twin_waypoints(self) -> list[int] | None:
        """The plan waypoint of each gripper action (action 0: waypoint 0), or None (see
        :meth:`_twin_object_poses`)."""
        plan = self.plan
        events = self.tl.gripper_events
        if plan is None or plan.objects is None or events is None:
            return None
        waypoints = [0] + [e.waypoint for e in events if e.waypoint > 0]
        if len(waypoints) != len(self.tl.gripper_actions) or max(waypoints) > plan.num_steps:
            return None
        return waypoints

    def _twin_object_poses(self) -> list[dict[str, Array]] | None:
        """Where the twin had each object at each gripper action and at the plan's end.

        Returns None unless the plan carries object poses and the trajectory names the plan
        waypoint of every gripper action (action 0 puts the hand in its starting state at
        waypoint 0; the others follow ``ik.events`` with waypoints > 0).
        """
        plan = self.plan
        if plan is None or plan.objects is None:
            return None
        events = self.tl.gripper_events
        if events is None:
            return None
        waypoints = [0] + [e.waypoint for e in events if e.waypoint > 0]
        if len(waypoints) != len(self.tl.gripper_actions) or max(waypoints) > plan.num_steps:
            return None
        names = [b.name for b in self.boxes if b.kind == "object"]
        if len(names) != plan.objects.shape[1]:
            return None
        out = []
        for w in [*waypoints, plan.num_steps]:
            out.append({f"object{i}": _pose_matrix(plan.objects[w, i])
                        for i in range(plan.objects.shape[1]) if f"object{i}" in names})
        return out

    @staticmethod
    def _pick(objects: dict[str, Array], by_name: dict[str, SceneBox], tcp: Array) -> str | None:
        best, best_d = None, np.inf
        for name, T in objects.items():
            local = T[:3, :3].T @ (tcp - T[:3, 3])
            outside = np.maximum(np.abs(local) - by_name[name].half_extents, 0.0)
            d = float(np.linalg.norm(outside))
            if d <= GRASP_CAPTURE and np.linalg.norm(local) < best_d:
                best, best_d = name, float(np.linalg.norm(local))
        return best

    def arm_rows(self) -> NDArray[np.bool_]:
        """(N,) True on arm-segment rows (False in gripper holds)."""
        return self.tl.segment != HOLD
