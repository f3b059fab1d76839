"""Sample-level limit checks of a 1 kHz joint trajectory.

This checker is the time parameterisation's own acceptance test (the product's validator is a
separate, independent stage). It looks at the samples the robot receives:

* positions against ``[q_min, q_max]``;
* velocity, acceleration and jerk as backward finite differences of the commanded positions, the
  way the robot sees a joint-position command stream, with the arm at rest before the first and
  after the last sample (so a segment that does not start or end at rest fails here);
* the same quantities as carried in ``dq`` / ``ddq``, and the position-dependent velocity limit
  ``lower(q) <= dq <= upper(q)`` at every sample;
* that ``dq`` and ``ddq`` are consistent with the positions;
* that every segment starts and ends with zero velocity and acceleration, and that consecutive
  segments join without a jump.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory
from franka_icem.limits import ARM_JOINT_NAMES, FR3Limits

__all__ = ["LimitViolation", "SampleCheck", "check_samples", "check_trajectory"]

Array = NDArray[np.float64]

REST_TOLERANCE = 1e-9
"""Largest |dq| [rad/s] and |ddq| [rad/s^2] accepted at the first and last sample."""
JOIN_TOLERANCE = 1e-9
"""Largest joint jump [rad] between the end of one segment and the start of the next."""
VELOCITY_CONSISTENCY = 0.01
"""Largest |dq - central difference of q| [rad/s]."""
ACCELERATION_CONSISTENCY = 2.0
"""Largest |ddq - central second difference of q| [rad/s^2] (a jerk switch inside one 1 ms step
alone makes the difference differ by up to ``jerk * 1 ms / 6``)."""
LIMIT_SLACK = 1e-9
"""Relative slack on every limit, for rounding."""


@dataclass(frozen=True)
class LimitViolation:
    """The worst sample of one kind of violation in one segment and joint.

    Attributes:
        quantity: what was exceeded (``"position"``, ``"velocity"``, ``"velocity_fd"``,
            ``"position_dependent_velocity"``, ``"acceleration"``, ``"acceleration_fd"``,
            ``"jerk_fd"``, ``"rest_start"``, ``"rest_end"``, ``"join"``, ``"consistency"``,
            ``"not_finite"``).
        segment: segment index.
        sample: sample index inside the segment (time = sample * 1 ms).
        joint: joint index 0..6.
        value: the offending value (rad, rad/s, rad/s^2 or rad/s^3).
        limit: the bound it exceeded, same unit.
        count: how many samples of this segment and joint violate it.
    """

    quantity: str
    segment: int
    sample: int
    joint: int
    value: float
    limit: float
    count: int = 1

    def __str__(self) -> str:
        return (
            f"segment {self.segment} sample {self.sample} (t = {self.sample * SAMPLE_PERIOD:.3f} s) "
            f"{ARM_JOINT_NAMES[self.joint]}: {self.quantity} {self.value:.6g} outside limit "
            f"{self.limit:.6g} ({self.count} samples)"
        )


@dataclass(frozen=True)
class SampleCheck:
    """Result of a sample-level check.

    Attributes:
        violations: the worst sample of every violated (quantity, segment, joint).
        peak_ratio: largest |value| / limit over all samples, per quantity (``"velocity"``
            includes the position-dependent limit; 1.0 means at the limit).
        num_samples: samples checked.
    """

    violations: tuple[LimitViolation, ...] = ()
    peak_ratio: dict[str, float] = field(default_factory=dict)
    num_samples: int = 0

    @property
    def passed(self) -> bool:
        """True when nothing was violated."""
        return not self.violations

    def summary(self) -> str:
        """One line per violation (or ``"passed"``)."""
        if self.passed:
            return "passed"
        return "\n".join(str(v) for v in self.violations)


def _collect(
    out: list[LimitViolation], quantity: str, segment: int, excess: Array, value: Array,
    limit: Array, offset: int = 0,
) -> None:
    """Add the worst sample per joint where ``excess > 0`` (shapes (N, 7))."""
    bad = excess > 0
    if not np.any(bad):
        return
    for j in np.flatnonzero(bad.any(axis=0)):
        k = int(np.argmax(np.where(bad[:, j], excess[:, j], -np.inf)))
        out.append(LimitViolation(
            quantity=quantity, segment=segment, sample=k + offset, joint=int(j),
            value=float(value[k, j]), limit=float(limit[k, j]), count=int(bad[:, j].sum()),
        ))


def _ratio(value: Array, limit: Array) -> float:
    if value.size == 0:
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(value) / np.abs(limit)
    r = np.where(np.abs(value) <= 0.0, 0.0, r)
    return float(np.max(r))


def check_samples(
    q: Array, dq: Array, ddq: Array, limits: FR3Limits, *, segment: int = 0,
) -> SampleCheck:
    """Check one rest-to-rest segment sampled every 1 ms.

    Args:
        q: (N, 7) [rad] commanded positions.
        dq: (N, 7) [rad/s] commanded velocities.
        ddq: (N, 7) [rad/s^2] commanded accelerations.
        limits: the limits to hold (typically ``RetimeConfig().envelope()`` or ``FR3_LIMITS``).
        segment: index used in the reported violations.

    Returns:
        The violations and peak limit ratios.
    """
    q = np.asarray(q, dtype=np.float64)
    dq = np.asarray(dq, dtype=np.float64)
    ddq = np.asarray(ddq, dtype=np.float64)
    out: list[LimitViolation] = []
    n = q.shape[0]
    for arr in (q, dq, ddq):
        if not np.all(np.isfinite(arr)):
            k, j = np.argwhere(~np.isfinite(arr))[0]
            out.append(LimitViolation("not_finite", segment, int(k), int(j), float(arr[k, j]), 0.0))
            return SampleCheck(violations=tuple(out), num_samples=n)
    dt = SAMPLE_PERIOD
    s = 1.0 + LIMIT_SLACK

    def full(v: Array) -> Array:
        return np.broadcast_to(v, q.shape)

    # positions
    _collect(out, "position", segment, np.maximum(q - limits.q_max, limits.q_min - q) - LIMIT_SLACK,
             q, np.where(q > limits.q_max, full(limits.q_max), full(limits.q_min)))

    # velocity as carried, against the position-dependent limit (which includes dq_max)
    lo, up = limits.velocity_bounds(q)
    _collect(out, "position_dependent_velocity", segment,
             np.maximum(dq - up * s, lo * s - dq) - LIMIT_SLACK, dq, np.where(dq > up, up, lo))
    # finite differences with the arm at rest before and after
    padded = np.concatenate([np.repeat(q[:1], 3, axis=0), q, np.repeat(q[-1:], 3, axis=0)])
    v_fd = np.diff(padded, axis=0) / dt            # v_fd[i] between padded[i] and padded[i+1]
    a_fd = np.diff(padded, 2, axis=0) / dt**2
    j_fd = np.diff(padded, 3, axis=0) / dt**3
    # velocity into sample k (k = 0..N-1 plus the hold after) is v_fd[k + 2]; bound at both ends
    pad_q = padded[1:]                             # positions after each fd velocity step
    prev_q = padded[:-1]
    lo1, up1 = limits.velocity_bounds(pad_q)
    lo0, up0 = limits.velocity_bounds(prev_q)
    up_fd, lo_fd = np.minimum(up0, up1), np.maximum(lo0, lo1)
    _collect(out, "velocity_fd", segment, np.maximum(v_fd - up_fd * s, lo_fd * s - v_fd) - LIMIT_SLACK,
             v_fd, np.where(v_fd > up_fd, up_fd, lo_fd), offset=-2)
    amax = np.broadcast_to(limits.ddq_max, a_fd.shape)
    _collect(out, "acceleration_fd", segment, np.abs(a_fd) - amax * s - LIMIT_SLACK, a_fd, amax,
             offset=-2)
    jmax = np.broadcast_to(limits.dddq_max, j_fd.shape)
    _collect(out, "jerk_fd", segment, np.abs(j_fd) - jmax * s - LIMIT_SLACK, j_fd, jmax, offset=-2)
    amax_s = full(limits.ddq_max)
    _collect(out, "acceleration", segment, np.abs(ddq) - amax_s * s - LIMIT_SLACK, ddq, amax_s)

    # consistency of dq / ddq with q (central differences, interior samples)
    if n >= 3:
        v_c = (q[2:] - q[:-2]) / (2 * dt)
        a_c = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt**2
        lim_v = np.full_like(v_c, VELOCITY_CONSISTENCY)
        lim_a = np.full_like(a_c, ACCELERATION_CONSISTENCY)
        _collect(out, "consistency", segment, np.abs(dq[1:-1] - v_c) - lim_v, dq[1:-1] - v_c, lim_v,
                 offset=1)
        _collect(out, "consistency", segment, np.abs(ddq[1:-1] - a_c) - lim_a, ddq[1:-1] - a_c,
                 lim_a, offset=1)

    # rest at both ends
    for quantity, k in (("rest_start", 0), ("rest_end", n - 1)):
        for arr in (dq, ddq):
            tol = np.full((1, 7), REST_TOLERANCE)
            _collect(out, quantity, segment, np.abs(arr[k:k + 1]) - tol, arr[k:k + 1], tol, offset=k)

    peak = {
        "velocity": max(_ratio(np.maximum(dq, 0), up), _ratio(np.minimum(dq, 0), lo),
                        _ratio(np.maximum(v_fd, 0), up_fd), _ratio(np.minimum(v_fd, 0), lo_fd)),
        "acceleration": max(_ratio(ddq, full(limits.ddq_max)), _ratio(a_fd, amax)),
        "jerk": _ratio(j_fd, jmax),
    }
    return SampleCheck(violations=tuple(out), peak_ratio=peak, num_samples=n)


def check_trajectory(traj: JointTrajectory, limits: FR3Limits) -> SampleCheck:
    """Check every segment of ``traj`` with :func:`check_samples`, and that segments join.

    Args:
        traj: the trajectory.
        limits: the limits every sample must hold.

    Returns:
        All violations, with peak ratios over the whole trajectory.
    """
    out: list[LimitViolation] = []
    peak: dict[str, float] = {}
    total = 0
    for i, seg in enumerate(traj.segments):
        res = check_samples(seg.q, seg.dq, seg.ddq, limits, segment=i)
        out.extend(res.violations)
        total += res.num_samples
        for key, val in res.peak_ratio.items():
            peak[key] = max(peak.get(key, 0.0), val)
        if i > 0:
            jump = np.abs(seg.q[0] - traj.segments[i - 1].q[-1])
            tol = np.full((1, 7), JOIN_TOLERANCE)
            _collect(out, "join", i, jump[None, :] - tol, jump[None, :], tol)
    return SampleCheck(violations=tuple(out), peak_ratio=peak, num_samples=total)

