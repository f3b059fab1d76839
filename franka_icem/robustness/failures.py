"""What went wrong in a failed robustness trial: the replay report's reasons, grouped by kind.

The replay judge (:mod:`franka_icem.replay.judges`) names each failure by its first words; this
module maps them onto the kinds a user asks about, and adds one the judge does not name: an
object that was grasped but left the fingers before the hand opened (``dropped``).
"""

from __future__ import annotations

import numpy as np

from franka_icem.replay.report import ReplayReport

__all__ = ["DROP_DISTANCE", "FAILURE_KINDS", "dropped_objects", "failure_kinds"]

FAILURE_KINDS: dict[str, str] = {
    "unstable": "the simulation went unstable",
    "missed": "a grasp closed outside the object's width (object missed)",
    "dropped": "a grasped object left the fingers before the hand opened",
    "contact": "unplanned contact (arm, housing or fingers against the table, shelf or an object)",
    "torque": "a joint torque saturated",
    "joint_limit": "a joint reached its range limit",
    "tracking": "the arm left its command by more than the tracking tolerance",
    "off_goal": "an object (or the TCP) ended off its goal, nothing else failed",
}
"""Failure kinds in order of priority: a trial's primary kind is the first it shows."""

_REASON_KINDS: tuple[tuple[str, str], ...] = (
    ("simulation", "unstable"),
    ("grasp failed", "missed"),
    ("unplanned contact", "contact"),
    ("torque saturated", "torque"),
    ("joint limit", "joint_limit"),
    ("joint tracking", "tracking"),
    ("TCP tracking", "tracking"),
)

DROP_DISTANCE = 0.02
"""[m] a grasped object whose distance to the TCP grows by more than this before the next hand
call has left the fingers."""


def dropped_objects(report: ReplayReport) -> tuple[int, ...]:
    """Objects that a successful grasp held and that left the fingers before the next hand call.

    Needs the report's recording (TCP and object positions per row).
    """
    rec = report.recording
    if rec is None or rec.objects_pos.size == 0:
        return ()
    out: list[int] = []
    calls = sorted(report.gripper, key=lambda o: o.index)
    for k, o in enumerate(calls):
        if not o.grasped or o.target_object is None:
            continue
        t_next = calls[k + 1].t_start if k + 1 < len(calls) else rec.t[-1] + 1.0
        rows = np.flatnonzero((rec.t >= o.t_end) & (rec.t < t_next))
        if rows.size == 0:
            continue
        d = np.linalg.norm(rec.objects_pos[rows, o.target_object] - rec.tcp[rows], axis=1)
        if float(np.max(d - d[0])) > DROP_DISTANCE:
            out.append(o.target_object)
    return tuple(sorted(set(out)))


def failure_kinds(report: ReplayReport) -> tuple[str, ...]:
    """The failure kinds a replay shows, in :data:`FAILURE_KINDS` order (empty when it passed)."""
    if report.passed:
        return ()
    found = set()
    for reason in report.reasons:
        for prefix, kind in _REASON_KINDS:
            if reason.startswith(prefix):
                found.add(kind)
    if not report.success:
        if dropped_objects(report):
            found.add("dropped")
        if not found & {"unstable", "missed", "dropped"}:
            found.add("off_goal")
    return tuple(k for k in FAILURE_KINDS if k in found)
