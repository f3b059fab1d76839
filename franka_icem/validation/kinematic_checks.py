"""Structure, numbers, timing, joint limits and rest: checks on the 1 kHz joint samples.

Derivatives come from the commanded positions by backward finite differences on the robot's
1 kHz clock, as the robot computes them (``v_k = (q_k - q_{k-1}) / 1 ms`` and so on), never from
the velocity and acceleration columns a generator wrote. Each arm segment is a motion of its own
for the robot: before its first sample the robot rests at that sample, after its last sample it
rests at that one. The derivatives across those two transitions (padding the segment with copies
of its end samples) are the *rest* checks; the ones inside the segment are the limit checks.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.limits import ARM_JOINT_NAMES, FR3Limits
from franka_icem.trajectory_io.timeline import HOLD, Timeline, joint_number
from franka_icem.validation.config import ValidationConfig
from franka_icem.validation.report import Violation, exceedances

__all__ = [
    "SegmentDerivatives",
    "check_commanded",
    "check_gripper_timing",
    "check_joint_limits",
    "check_rest_and_continuity",
    "check_structure",
    "position_dependent_velocity_bounds",
    "segment_derivatives",
]

Array = NDArray[np.float64]
DT = SAMPLE_PERIOD


@dataclass(frozen=True)
class SegmentDerivatives:
    """Backward finite differences of one arm segment, with rest before and after it.

    With the segment's samples ``q_0 .. q_{n-1}`` and ``q_k = q_0`` for ``k < 0``,
    ``q_k = q_{n-1}`` for ``k >= n``, row ``i`` of each array is sample ``k = i + offset``:

    Attributes:
        first_row: timeline row of sample 0.
        n: number of samples.
        v: (n + 5, 7) [rad/s] ``V(k) = (q_k - q_{k-1}) / dt`` for ``k = -2 .. n + 2``.
        a: (n + 4, 7) [rad/s^2] ``A(k) = (V(k) - V(k-1)) / dt`` for ``k = -1 .. n + 2``.
        j: (n + 3, 7) [rad/s^3] ``J(k) = (A(k) - A(k-1)) / dt`` for ``k = 0 .. n + 2``.
    """

    first_row: int
    n: int
    v: Array
    a: Array
    j: Array

    def velocity(self, k0: int, k1: int) -> Array:
        """V(k) for k in [k0, k1)."""
        return self.v[k0 + 2 : k1 + 2]

    def acceleration(self, k0: int, k1: int) -> Array:
        """A(k) for k in [k0, k1)."""
        return self.a[k0 + 1 : k1 + 1]

    def jerk(self, k0: int, k1: int) -> Array:
        """J(k) for k in [k0, k1)."""
        return self.j[k0:k1]


def segment_derivatives(q: Array, first_row: int = 0) -> SegmentDerivatives:
    """Finite differences of one segment's positions ``q`` (n, 7) [rad], padded with rest."""
    n = q.shape[0]
    padded = np.concatenate([np.repeat(q[:1], 3, axis=0), q, np.repeat(q[-1:], 3, axis=0)])
    v = np.diff(padded, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    return SegmentDerivatives(first_row=first_row, n=n, v=v, a=a, j=j)


def position_dependent_velocity_bounds(lim: FR3Limits, q: Array) -> tuple[Array, Array]:
    """Franka's position-dependent velocity limit at ``q`` (..., 7) [rad], per joint.

    ``upper = min(dq_max, max(0, sqrt(2 ddq_dec (q_max - q)) - dq_offset))`` and
    ``lower = max(-dq_max, min(0, dq_offset - sqrt(2 ddq_dec (q - q_min))))`` (the square roots of
    negative distances taken as 0). Written here from Franka's documentation rather than taken
    from :meth:`FR3Limits.velocity_bounds`, which the generator uses, so that an error in one is
    not hidden by the other (a test checks that both agree).
    """
    room_up = np.clip(lim.q_max - q, 0.0, None)
    room_down = np.clip(q - lim.q_min, 0.0, None)
    upper = np.clip(np.sqrt(2.0 * lim.ddq_dec * room_up) - lim.dq_offset, 0.0, lim.dq_max)
    lower = -np.clip(np.sqrt(2.0 * lim.ddq_dec * room_down) - lim.dq_offset, 0.0, lim.dq_max)
    return lower, upper


def _labels(tl: Timeline) -> tuple[str | None, ...]:
    return tuple(tl.joint_names)


def check_structure(tl: Timeline, cfg: ValidationConfig) -> list[Violation]:
    """Joint count and order, finite numbers and uniform 1 ms time stamps."""
    out: list[Violation] = []
    times = tl.nominal_time()
    rows = np.arange(tl.num_rows)
    j = tl.q.shape[1]
    if j != 7:
        out.append(Violation(
            kind="joint_count", joint=None, time=float(times[0]), value=float(j), bound=7.0,
            detail=f"{j} position columns ({', '.join(tl.joint_names)}); the FR3 has 7",
        ))
    else:
        for c, name in enumerate(tl.joint_names):
            num = joint_number(name)
            if num != c + 1:
                out.append(Violation(
                    kind="joint_order", joint=name, time=float(times[0]),
                    value=float(num if num is not None else -1), bound=float(c + 1),
                    detail=f"column {c + 1} is {name!r}, expected {ARM_JOINT_NAMES[c]!r}",
                ))
    labels = _labels(tl)
    for name, arr in (("position", tl.q), ("velocity", tl.dq), ("acceleration", tl.ddq)):
        if arr is None:
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            # value NaN/inf is outside any interval: report with a bound of 0 excess.
            flag = np.where(bad, 1.0, 0.0)
            for v in exceedances("non_finite", flag, None, 0.0, times, rows, labels,
                                 detail=f"{name} column is not a finite number"):
                col = labels.index(v.joint)
                out.append(replace(v, value=float(arr[v.sample, col]), bound=float("nan")))
    if not np.all(np.isfinite(tl.t)):
        bad = ~np.isfinite(tl.t)
        for v in exceedances("non_finite", bad.astype(float), None, 0.0, times, rows, (None,),
                             detail="time stamp is not a finite number"):
            out.append(replace(v, value=float(tl.t[v.sample]), bound=float("nan")))
    if tl.num_rows > 1:
        step = np.diff(tl.t)
        err = np.abs(step - DT)
        off = np.isfinite(err) & (err > cfg.time_tolerance)
        if off.any():
            out.extend(exceedances(
                "time_step", np.where(off, step, DT)[:, None], DT - cfg.time_tolerance,
                DT + cfg.time_tolerance, times[1:], rows[1:], (None,),
                detail=f"time step from the previous row, expected {DT} s", unit="s",
            ))
    return out


def check_joint_limits(tl: Timeline, cfg: ValidationConfig) -> list[Violation]:
    """Position on every row; velocity (constant and position-dependent), acceleration and jerk
    from finite differences inside every arm segment."""
    lim: FR3Limits = cfg.joint_limits
    times = tl.nominal_time()
    rows = np.arange(tl.num_rows)
    labels = _labels(tl)
    out = exceedances("position", tl.q, lim.q_min, lim.q_max, times, rows, labels, unit="rad")
    for s, (first, last) in enumerate(tl.segment_rows()):
        n = last - first + 1
        d = segment_derivatives(tl.q[first : last + 1], first)
        if n >= 2:
            sl = slice(first + 1, last + 1)
            v = d.velocity(1, n)
            over = exceedances("velocity", v, -lim.dq_max, lim.dq_max, times[sl], rows[sl], labels,
                               segment=s, unit="rad/s")
            out.extend(over)
            lo0, hi0 = position_dependent_velocity_bounds(lim, tl.q[first:last])
            lo1, hi1 = position_dependent_velocity_bounds(lim, tl.q[first + 1 : last + 1])
            lo, hi = np.maximum(lo0, lo1), np.minimum(hi0, hi1)
            # every sample against this bound too, also those over dq_max (they may lie within
            # the velocity check's slack and still break the tighter position-dependent bound)
            pd = exceedances(
                "position_dependent_velocity", v, lo, hi, times[sl], rows[sl],
                labels, segment=s, unit="rad/s",
                detail="limit min(dq_max, -dq_offset + sqrt(2 ddq_dec (q_max - q))) at q",
            )
            out.extend(pd)
        if n >= 3:
            sl = slice(first + 2, last + 1)
            out.extend(exceedances("acceleration", d.acceleration(2, n), -lim.ddq_max, lim.ddq_max,
                                   times[sl], rows[sl], labels, segment=s, unit="rad/s^2"))
        if n >= 4:
            sl = slice(first + 3, last + 1)
            out.extend(exceedances("jerk", d.jerk(3, n), -lim.dddq_max, lim.dddq_max,
                                   times[sl], rows[sl], labels, segment=s, unit="rad/s^3"))
    return out


def check_rest_and_continuity(tl: Timeline, cfg: ValidationConfig) -> list[Violation]:
    """Rest at both ends of every segment, the start configuration, continuity across gripper
    actions and stillness during them."""
    lim = cfg.joint_limits
    times = tl.nominal_time()
    labels = _labels(tl)
    out: list[Violation] = []
    seg_rows = tl.segment_rows()
    for s, (first, last) in enumerate(seg_rows):
        n = last - first + 1
        d = segment_derivatives(tl.q[first : last + 1], first)
        for kind, row, accs, jerks in (
            ("start_not_at_rest", first, d.acceleration(1, 2), d.jerk(1, 3)),
            ("end_not_at_rest", last, d.acceleration(n, n + 1), d.jerk(n, n + 2)),
        ):
            t = np.array([times[row]])
            r = np.array([row])
            what = "leaving rest" if kind.startswith("start") else "coming to rest"
            acc = accs[np.argmax(np.abs(accs), axis=0), np.arange(7)][None, :]
            jerk = jerks[np.argmax(np.abs(jerks), axis=0), np.arange(7)][None, :]
            out.extend(exceedances(kind, acc, -lim.ddq_max, lim.ddq_max, t, r, labels, segment=s,
                                   detail=f"acceleration {what} (finite differences)", unit="rad/s^2"))
            out.extend(exceedances(kind, jerk, -lim.dddq_max, lim.dddq_max, t, r, labels, segment=s,
                                   detail=f"jerk {what} (finite differences)", unit="rad/s^3"))
            for name, arr, tol, unit in (
                ("velocity", tl.dq, cfg.rest_velocity_tolerance, "rad/s"),
                ("acceleration", tl.ddq, cfg.rest_acceleration_tolerance, "rad/s^2"),
            ):
                if arr is not None:
                    out.extend(exceedances(kind, arr[row][None, :], -tol, tol, t, r, labels, segment=s,
                                           detail=f"commanded {name}", unit=unit))
        if s > 0:
            prev = seg_rows[s - 1][1]
            jump = tl.q[first] - tl.q[prev]
            tol = cfg.continuity_tolerance
            out.extend(exceedances(
                "segment_discontinuity", jump[None, :], -tol, tol, times[first : first + 1],
                np.array([first]), labels, segment=s,
                detail=f"jump from the end of segment {s - 1}", unit="rad",
            ))
    if cfg.start_q is not None:
        dev = tl.q[0] - cfg.start_q
        tol = cfg.start_tolerance
        out.extend(exceedances("start_configuration", dev[None, :], -tol, tol, times[:1], np.array([0]),
                               labels, segment=0, detail="first sample minus start_q", unit="rad"))
    for (first, last), action in zip(tl.action_rows, tl.gripper_actions, strict=True):
        if first == 0:
            continue
        held = tl.q[first - 1]
        sl = slice(first, last + 1)
        rows = np.arange(first, last + 1)
        tol = cfg.continuity_tolerance
        out.extend(exceedances("hold_motion", tl.q[sl] - held, -tol, tol, times[sl], rows, labels,
                               detail=f"position change during the gripper {action.kind}", unit="rad"))
        for name, arr, tol2 in (("velocity", tl.dq, cfg.rest_velocity_tolerance),
                                ("acceleration", tl.ddq, cfg.rest_acceleration_tolerance)):
            if arr is not None:
                out.extend(exceedances("hold_motion", arr[sl], -tol2, tol2, times[sl], rows, labels,
                                       detail=f"commanded {name} during the gripper {action.kind}"))
    return out


def check_gripper_timing(tl: Timeline, cfg: ValidationConfig) -> list[Violation]:
    """The arm waits for every gripper action, and the times the file states agree with its rows.

    A gripper action of duration ``d`` needs the arm to rest from the last row of the segment
    before it to the first row of the segment after it, ``max(2 ms, d)`` rounded to the
    millisecond (docs/formats.md): fewer hold rows would let a consumer that streams the file move
    the arm while the hand still closes (``gripper_hold_too_short``). A ``start_time`` the file
    gives for an action (ros2) must lie where the arm rests and leave the action its duration
    before the arm moves again (``gripper_start_time``); a segment's stated ``start_time`` (json)
    must be the time of its first row (``segment_start_time``). Times are on the robot's 1 kHz
    clock from the first row.
    """
    times = tl.nominal_time()
    t0 = float(times[0])
    tol = cfg.time_tolerance
    out: list[Violation] = []
    for i, ((first, last), act) in enumerate(zip(tl.action_rows, tl.gripper_actions, strict=True)):
        rest = max(first - 1, 0)
        gap = (last + 1 - rest) * DT  # from the last arm row before to the first arm row after
        required = max(2 * DT, round(act.duration / DT) * DT)
        if gap < required - tol:
            out.append(Violation(
                kind="gripper_hold_too_short", joint=None, time=float(times[first]), value=gap,
                bound=required, sample=first, end_time=float(times[last]), count=last - first + 1,
                detail=(f"gripper action {i} ({act.kind}, duration {act.duration:g} s) has "
                        f"{last - first + 1} hold rows: the arm moves again {gap:.3f} s after it "
                        f"stopped [s]"),
            ))
        stated = None if tl.action_start_times is None else tl.action_start_times[i]
        if tl.action_start_times is not None:
            lo = float(times[rest]) - t0
            hi = lo + max(0.0, gap - act.duration)
            bad = stated is None or not np.isfinite(stated) or not lo - tol <= stated <= hi + tol
            if bad:
                value = float("nan") if stated is None else float(stated)
                bound = lo if stated is None or not np.isfinite(stated) or stated < lo else hi
                out.append(Violation(
                    kind="gripper_start_time", joint=None, time=float(times[rest]), value=value,
                    bound=bound, sample=rest,
                    detail=(f"gripper action {i} ({act.kind}) start_time "
                            f"{'missing' if stated is None else f'{stated:g} s'}; the arm rests "
                            f"from {lo:.3f} s and moves again at {lo + gap:.3f} s, so a "
                            f"{act.duration:g} s action must start in [{lo:.3f}, {hi:.3f}] s [s]"),
                ))
    if tl.segment_start_times is not None:
        for s, ((first, _), stated) in enumerate(zip(tl.segment_rows(), tl.segment_start_times,
                                                       strict=False)):
            want = float(times[first]) - t0
            if stated is None or not np.isfinite(stated) or abs(stated - want) > tol:
                out.append(Violation(
                    kind="segment_start_time", joint=None, time=float(times[first]),
                    value=float("nan") if stated is None else float(stated), bound=want, sample=first,
                    segment=s, detail=f"segment {s} start_time; its first row is at {want:.3f} s [s]",
                ))
    return out


def check_commanded(tl: Timeline, cfg: ValidationConfig) -> list[Violation]:
    """Commanded velocity/acceleration columns: within the limits and consistent with the
    positions (central differences inside each segment)."""
    if tl.dq is None and tl.ddq is None:
        return []
    lim = cfg.joint_limits
    times = tl.nominal_time()
    rows = np.arange(tl.num_rows)
    labels = _labels(tl)
    arm = tl.segment != HOLD
    out: list[Violation] = []
    if tl.dq is not None:
        out.extend(exceedances("commanded_velocity", np.where(arm[:, None], tl.dq, 0.0),
                               -lim.dq_max, lim.dq_max, times, rows, labels, unit="rad/s"))
    if tl.ddq is not None:
        out.extend(exceedances("commanded_acceleration", np.where(arm[:, None], tl.ddq, 0.0),
                               -lim.ddq_max, lim.ddq_max, times, rows, labels, unit="rad/s^2"))
    for s, (first, last) in enumerate(tl.segment_rows()):
        if last - first < 2:
            continue
        q = tl.q[first : last + 1]
        sl = slice(first + 1, last)
        if tl.dq is not None:
            central = (q[2:] - q[:-2]) / (2 * DT)
            tol = cfg.velocity_consistency_tolerance
            out.extend(exceedances("velocity_mismatch", tl.dq[sl] - central, -tol, tol, times[sl],
                                   rows[sl], labels, segment=s,
                                   detail="commanded velocity minus central difference", unit="rad/s"))
        if tl.ddq is not None:
            central2 = (q[2:] - 2 * q[1:-1] + q[:-2]) / DT**2
            tol = cfg.acceleration_consistency_tolerance
            out.extend(exceedances("acceleration_mismatch", tl.ddq[sl] - central2, -tol, tol,
                                   times[sl], rows[sl], labels, segment=s,
                                   detail="commanded acceleration minus central difference",
                                   unit="rad/s^2"))
    return out
