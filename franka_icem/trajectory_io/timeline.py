"""Timeline: a trajectory as uniform 1 kHz rows from start to end, as a file holds it.

A :class:`~franka_icem.joint_trajectory.JointTrajectory` keeps its arm segments apart and puts the
gripper actions between them. The CSV, libfranka and ROS 2 formats instead lay everything on one
time axis: during a gripper action the arm holds the last configuration of the segment before it,
so the file has one row per millisecond from the first sample to the last. This module converts
between the two and keeps, for files from elsewhere, exactly what the file said (time stamps,
joint column names, NaN) so that the validator can report it instead of a reader hiding it.

Hold rows: between the last row of segment ``i`` (time ``T``) and the first row of segment
``i + 1`` (time ``T + d``) lie ``K = max(1, round(d / 1 ms) - 1)`` rows at the held
configuration with zero velocity and acceleration, where ``d`` is the gripper action's duration
(so the gap is ``max(2 ms, d)`` rounded to the millisecond). A trailing action (one after the last
segment) adds ``K`` rows at the end.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction, GripperEventRecord, gripper_events_from_metadata
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory, TrajectorySegment
from franka_icem.limits import ARM_JOINT_NAMES

__all__ = [
    "HOLD",
    "TIME_TOLERANCE",
    "Timeline",
    "estimate_derivatives",
    "hold_rows",
    "joint_number",
    "timeline_from_trajectory",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

HOLD = -1
"""Value of :attr:`Timeline.segment` in rows where the arm holds still during a gripper action."""

TIME_TOLERANCE = 1e-6
"""Largest deviation [s] of a time step from 1 ms that still counts as uniform."""

_JOINT_NAME = re.compile(r"^(?:(?:fr3|panda)_)?(?:joint_?|q_?)([1-7])$", re.IGNORECASE)


def joint_number(name: str) -> int | None:
    """The joint number 1..7 that a column or joint name refers to, or None.

    Accepts ``fr3_joint3``, ``panda_joint3``, ``joint3``, ``joint_3``, ``q3`` and ``q_3``
    (case-insensitive).
    """
    match = _JOINT_NAME.match(name.strip())
    return int(match.group(1)) if match else None


def hold_rows(duration: float) -> int:
    """Number of hold rows a gripper action of ``duration`` [s] takes in a timeline (>= 1)."""
    return max(1, round(duration / SAMPLE_PERIOD) - 1)


@dataclass(frozen=True)
class Timeline:
    """Rows of a trajectory file on one time axis.

    Attributes:
        t: (N,) [s] time stamps as written (not necessarily uniform or finite).
        q: (N, J) [rad] positions, columns in file order (J = 7 in a well-formed file).
        dq: (N, J) [rad/s] commanded velocities, or None when the source has none.
        ddq: (N, J) [rad/s^2] commanded accelerations, or None when the source has none.
        joint_names: (J,) names of the position columns as the source gives them.
        segment: (N,) [-] arm segment index of each row, :data:`HOLD` in gripper hold rows.
        gripper_actions: the gripper actions, in order.
        action_rows: (first, last) row of each action's hold block, inclusive.
        initial_gripper_width: finger opening [m] at the start.
        source: the file the rows came from, or ``"<memory>"``.
        fmt: the format it was read from (``"csv"``, ``"libfranka"``, ``"ros2"``, ``"json"``) or
            ``"memory"``.
        lines: (N,) [-] 1-based line number of each row in the source, or None.
        notes: what the reader assumed or ignored (e.g. "no time column").
        metadata: the provenance the source carried.
        action_start_times: [s] when the file says to start each gripper action, from its first
            row (the ``ros2`` format's ``start_time``; None for an action without one), or None
            when the format states no such time.
        segment_start_times: [s] when the file says each arm segment starts, from its first row
            (the ``json`` format's ``start_time``), or None when the format states none.
        gripper_events: the plan waypoint of each gripper event as the IK recorded it (read from
            ``metadata["ik"]["events"]``, not passed in), or None when the metadata records none.
    """

    t: Array
    q: Array
    dq: Array | None
    ddq: Array | None
    joint_names: tuple[str, ...]
    segment: IntArray
    gripper_actions: tuple[GripperAction, ...] = ()
    action_rows: tuple[tuple[int, int], ...] = ()
    initial_gripper_width: float = 0.08
    source: str = "<memory>"
    fmt: str = "memory"
    lines: IntArray | None = None
    notes: tuple[str, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)
    action_start_times: tuple[float | None, ...] | None = None
    segment_start_times: tuple[float | None, ...] | None = None
    gripper_events: tuple[GripperEventRecord, ...] | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gripper_events", gripper_events_from_metadata(self.metadata))
        t = np.asarray(self.t, dtype=np.float64)
        q = np.asarray(self.q, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] < 1:
            raise TrajectoryFormatError(f"{self.source}: positions must have shape (N, J), got {q.shape}")
        n, j = q.shape
        if t.shape != (n,):
            raise TrajectoryFormatError(f"{self.source}: {n} rows but {t.shape} time stamps")
        if len(self.joint_names) != j:
            raise TrajectoryFormatError(
                f"{self.source}: {j} position columns but {len(self.joint_names)} joint names"
            )
        for name in ("dq", "ddq"):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.asarray(arr, dtype=np.float64)
                if arr.shape != q.shape:
                    raise TrajectoryFormatError(
                        f"{self.source}: {name} has shape {arr.shape}, positions {q.shape}"
                    )
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)
        seg = np.asarray(self.segment, dtype=np.int64)
        if seg.shape != (n,):
            raise TrajectoryFormatError(f"{self.source}: segment index has shape {seg.shape}, need ({n},)")
        if len(self.action_rows) != len(self.gripper_actions):
            raise TrajectoryFormatError(
                f"{self.source}: {len(self.gripper_actions)} gripper actions but "
                f"{len(self.action_rows)} hold blocks"
            )
        for name, arr in (("t", t), ("q", q), ("segment", seg)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.lines is not None:
            lines = np.asarray(self.lines, dtype=np.int64)
            lines.setflags(write=False)
            object.__setattr__(self, "lines", lines)
        if self.action_start_times is not None and len(self.action_start_times) != len(self.gripper_actions):
            raise TrajectoryFormatError(
                f"{self.source}: {len(self.action_start_times)} gripper start times for "
                f"{len(self.gripper_actions)} gripper actions"
            )

    # --- structure ----------------------------------------------------------------------------
    @property
    def num_rows(self) -> int:
        """N."""
        return int(self.q.shape[0])

    @property
    def num_segments(self) -> int:
        """Number of arm segments."""
        arm = self.segment[self.segment != HOLD]
        return int(arm.max()) + 1 if arm.size else 0

    def segment_rows(self) -> list[tuple[int, int]]:
        """(first, last) row of every arm segment, inclusive, in order."""
        out = []
        for i in range(self.num_segments):
            rows = np.flatnonzero(self.segment == i)
            out.append((int(rows[0]), int(rows[-1])))
        return out

    def nominal_time(self) -> Array:
        """(N,) [s] the time the robot gives each row: row index times 1 ms from the first stamp.

        A controller indexes commands by its own 1 kHz clock, so this, not the written stamp, is
        when a row is executed. Falls back to 0 for the first row when its stamp is not finite.
        """
        t0 = float(self.t[0]) if np.isfinite(self.t[0]) else 0.0
        return t0 + np.arange(self.num_rows, dtype=np.float64) * SAMPLE_PERIOD

    def location(self, row: int) -> str:
        """``file:line`` (or ``file row k``) of a row, for messages."""
        if self.lines is not None:
            return f"{self.source}:{int(self.lines[row])}"
        return f"{self.source} row {row}"

    # --- conversion ---------------------------------------------------------------------------
    def to_trajectory(self) -> JointTrajectory:
        """The strict reading: a :class:`JointTrajectory`, or an error naming the first problem.

        Checks 7 joint columns named ``fr3_joint1..7`` (or an accepted alias) in order, finite
        numbers, uniform 1 ms time stamps and still hold rows. Missing velocities and
        accelerations are estimated by central finite differences of the positions
        (``metadata["derivatives"] = "estimated"``).

        Raises:
            TrajectoryFormatError: naming the file, line and column of the first problem.
        """
        numbers = [joint_number(n) for n in self.joint_names]
        if numbers != list(range(1, 8)):
            raise TrajectoryFormatError(
                f"{self.source}: joint columns must be {', '.join(ARM_JOINT_NAMES)} in this order, "
                f"got {', '.join(self.joint_names)}"
            )
        for name in ("t", "q", "dq", "ddq"):
            arr = getattr(self, name)
            if arr is None:
                continue
            bad = ~np.isfinite(arr)
            if np.any(bad):
                row = int(np.argmax(bad.reshape(self.num_rows, -1).any(axis=1)))
                col = "t" if name == "t" else self.joint_names[int(np.argmax(bad[row]))]
                raise TrajectoryFormatError(
                    f"{self.location(row)}: {name} of {col} is not a finite number"
                )
        if self.num_rows > 1:
            step = np.diff(self.t)
            off = np.abs(step - SAMPLE_PERIOD) > TIME_TOLERANCE
            if np.any(off):
                row = int(np.argmax(off)) + 1
                raise TrajectoryFormatError(
                    f"{self.location(row)}: time step {step[row - 1]:.6g} s, expected "
                    f"{SAMPLE_PERIOD} s (uniform 1 kHz)"
                )
        if self.dq is None or self.ddq is None:
            dq_est, ddq_est = estimate_derivatives(self.q, self.segment)
        dq = self.dq if self.dq is not None else dq_est
        ddq = self.ddq if self.ddq is not None else ddq_est
        segments = []
        for first, last in self.segment_rows():
            if np.any(self.segment[first : last + 1] != self.segment[first]):
                raise TrajectoryFormatError(
                    f"{self.location(first)}: rows of arm segment {int(self.segment[first])} "
                    "are not contiguous"
                )
            sl = slice(first, last + 1)
            segments.append(TrajectorySegment(q=self.q[sl], dq=dq[sl], ddq=ddq[sl]))
        for (first, last), action in zip(self.action_rows, self.gripper_actions, strict=True):
            held = self.q[first - 1] if first > 0 else self.q[first]
            moved = np.abs(self.q[first : last + 1] - held).max(axis=1) > 1e-9
            if np.any(moved):
                row = first + int(np.argmax(moved))
                raise TrajectoryFormatError(
                    f"{self.location(row)}: the arm moves during the gripper {action.kind} action "
                    "(hold rows must repeat the last configuration)"
                )
            need = hold_rows(action.duration)
            if last - first + 1 < need:
                raise TrajectoryFormatError(
                    f"{self.location(first)}: the gripper {action.kind} action of "
                    f"{action.duration:g} s has {last - first + 1} hold rows; it needs {need} "
                    "(the arm would move while the hand still works)"
                )
        self._check_stated_times()
        metadata = dict(self.metadata)
        if self.dq is None or self.ddq is None:
            metadata["derivatives"] = "estimated"
        return JointTrajectory(
            segments=tuple(segments),
            gripper_actions=self.gripper_actions,
            initial_gripper_width=self.initial_gripper_width,
            metadata=metadata,
        )


    def _check_stated_times(self) -> None:
        """The start times a file states (ros2 actions, json segments) agree with its rows."""
        t0 = float(self.t[0])
        if self.action_start_times is not None:
            for i, ((first, last), action, stated) in enumerate(
                zip(self.action_rows, self.gripper_actions, self.action_start_times, strict=True)
            ):
                rest = max(first - 1, 0)
                lo = float(self.t[rest]) - t0
                hi = lo + max(0.0, (last + 1 - rest) * SAMPLE_PERIOD - action.duration)
                if stated is None or not lo - TIME_TOLERANCE <= stated <= hi + TIME_TOLERANCE:
                    raise TrajectoryFormatError(
                        f"{self.source}: gripper_actions[{i}].start_time is {stated!r}; the arm rests "
                        f"for it from {lo:.3f} s, so it must lie in [{lo:.3f}, {hi:.3f}] s"
                    )
        if self.segment_start_times is not None:
            for s, ((first, _), stated) in enumerate(
                zip(self.segment_rows(), self.segment_start_times, strict=False)
            ):
                want = float(self.t[first]) - t0
                if stated is None or not abs(stated - want) <= TIME_TOLERANCE:
                    raise TrajectoryFormatError(
                        f"{self.source}: segments[{s}].start_time is {stated!r}; its first sample "
                        f"is at {want:.3f} s"
                    )


def estimate_derivatives(q: Array, segment: IntArray) -> tuple[Array, Array]:
    """Velocities and accelerations from positions, per arm segment.

    Central differences inside a segment, one-sided at its ends (so a segment that does not
    start or end at rest keeps a non-zero estimate there); zero in hold rows.

    Args:
        q: (N, 7) [rad] positions.
        segment: (N,) [-] segment index per row (:data:`HOLD` in hold rows).

    Returns:
        (dq (N, 7) [rad/s], ddq (N, 7) [rad/s^2]).
    """
    dq = np.zeros_like(q)
    ddq = np.zeros_like(q)
    for s in np.unique(segment[segment != HOLD]):
        rows = np.flatnonzero(segment == s)
        qs = q[rows[0] : rows[-1] + 1]
        if qs.shape[0] >= 2:
            dq[rows[0] : rows[-1] + 1] = np.gradient(qs, SAMPLE_PERIOD, axis=0)
        if qs.shape[0] >= 3:
            acc = np.empty_like(qs)
            acc[1:-1] = (qs[2:] - 2.0 * qs[1:-1] + qs[:-2]) / SAMPLE_PERIOD**2
            acc[0], acc[-1] = acc[1], acc[-2]
            ddq[rows[0] : rows[-1] + 1] = acc
    return dq, ddq


def timeline_from_trajectory(traj: JointTrajectory, source: str = "<memory>") -> Timeline:
    """Lay a trajectory on one 1 kHz time axis, with hold rows for the gripper actions.

    When ``traj.metadata["derivatives"] == "estimated"`` (it came from a positions-only file)
    the timeline carries no commanded velocities or accelerations.
    """
    qs: list[Array] = []
    dqs: list[Array] = []
    ddqs: list[Array] = []
    seg_idx: list[IntArray] = []
    action_rows: list[tuple[int, int]] = []
    row = 0
    for i, seg in enumerate(traj.segments):
        qs.append(seg.q)
        dqs.append(seg.dq)
        ddqs.append(seg.ddq)
        seg_idx.append(np.full(seg.num_samples, i, dtype=np.int64))
        row += seg.num_samples
        if i < len(traj.gripper_actions):
            k = hold_rows(traj.gripper_actions[i].duration)
            qs.append(np.repeat(seg.q[-1:], k, axis=0))
            dqs.append(np.zeros((k, 7)))
            ddqs.append(np.zeros((k, 7)))
            seg_idx.append(np.full(k, HOLD, dtype=np.int64))
            action_rows.append((row, row + k - 1))
            row += k
    q = np.concatenate(qs)
    estimated = traj.metadata.get("derivatives") == "estimated"
    return Timeline(
        t=np.arange(q.shape[0], dtype=np.float64) * SAMPLE_PERIOD,
        q=q,
        dq=None if estimated else np.concatenate(dqs),
        ddq=None if estimated else np.concatenate(ddqs),
        joint_names=ARM_JOINT_NAMES,
        segment=np.concatenate(seg_idx),
        gripper_actions=traj.gripper_actions,
        action_rows=tuple(action_rows),
        initial_gripper_width=traj.initial_gripper_width,
        source=source,
        metadata=dict(traj.metadata),
    )
