"""Violation and ValidationReport: what the validator found, readable and machine-readable."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "KINDS",
    "CheckResult",
    "Severity",
    "ValidationReport",
    "Violation",
    "exceedances",
    "runs",
]

Severity = Literal["error", "warning"]

KINDS: dict[str, str] = {
    # structure and numbers
    "joint_count": "the file does not hold 7 joint position columns",
    "joint_order": "joint columns are not fr3_joint1..7 in this order",
    "non_finite": "NaN or infinite number",
    "time_step": "time stamps are not uniformly 1 ms apart",
    # joint kinematics (finite differences of the commanded positions, as the robot sees them)
    "position": "joint position outside the limits",
    "velocity": "joint velocity over the limit",
    "position_dependent_velocity": "joint velocity outside the position-dependent limit",
    "acceleration": "joint acceleration over the limit",
    "jerk": "joint jerk over the limit",
    "start_not_at_rest": "an arm segment does not start at rest (dq = ddq = 0)",
    "end_not_at_rest": "an arm segment does not end at rest (dq = ddq = 0)",
    "start_configuration": "the first sample differs from the robot's start configuration",
    "segment_discontinuity": "a segment does not start where the previous one ended",
    "hold_motion": "the arm moves while a gripper action runs",
    "gripper_hold_too_short": "the arm moves again before a gripper action's duration has passed",
    "gripper_start_time": "a gripper action's stated start time is not while the arm rests for it",
    "segment_start_time": "an arm segment's stated start time is not the time of its first row",
    "commanded_velocity": "commanded velocity column over the limit",
    "commanded_acceleration": "commanded acceleration column over the limit",
    "velocity_mismatch": "commanded velocity disagrees with the positions' finite difference",
    "acceleration_mismatch": "commanded acceleration disagrees with the positions' finite difference",
    # dynamics
    "torque": "joint torque (RNEA, with the held object) over the limit",
    "torque_rate": "joint torque rate over the recommended limit",
    # collisions
    "self_collision": "two links of the robot collide or come too close",
    "obstacle_collision": "the robot collides with or comes too close to the scene",
    # Cartesian
    "tcp_velocity": "TCP translational velocity over the limit",
    "tcp_acceleration": "TCP translational acceleration over the limit",
    "tcp_jerk": "TCP translational jerk over the limit",
    "tcp_angular_velocity": "TCP rotational velocity over the limit",
    "tcp_angular_acceleration": "TCP rotational acceleration over the limit",
    "tcp_angular_jerk": "TCP rotational jerk over the limit",
    "elbow_velocity": "elbow velocity over the limit",
    "elbow_acceleration": "elbow acceleration over the limit",
    "elbow_jerk": "elbow jerk over the limit",
    # plan
    "plan_deviation": "the TCP leaves the plan's path by more than the tolerance",
    "plan_point_missed": "a plan point is not reached within the tolerance",
    "plan_gripper_mismatch": "gripper actions differ from the plan's gripper commands",
    "grasp_without_object": "a grasp where no scene object is at the TCP",
    # the gate itself
    "check_unavailable": "a check could not run (missing model or scene)",
    "reader_note": "the reader assumed or ignored something",
}
"""Every violation kind with a one-line description."""


@dataclass(frozen=True)
class Violation:
    """One violated limit over a run of consecutive samples.

    Attributes:
        kind: one of :data:`KINDS`.
        joint: joint name (``fr3_jointN``), link or link pair, or None when not per joint.
        time: [s] time of the first offending sample on the robot's 1 kHz clock.
        value: the worst value in the run (signed where a sign matters), in the unit of the
            limit.
        bound: the limit that value breaks (the side that is broken).
        severity: ``"error"`` fails the trajectory; ``"warning"`` does not.
        sample: row index of the first offending sample in the timeline.
        segment: arm segment index, or None.
        end_time: [s] time of the last offending sample of the run.
        worst_time: [s] time of the worst sample.
        count: number of offending samples in the run.
        detail: a human-readable explanation.
    """

    kind: str
    joint: str | None
    time: float
    value: float
    bound: float
    severity: Severity = "error"
    sample: int = 0
    segment: int | None = None
    end_time: float | None = None
    worst_time: float | None = None
    count: int = 1
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (non-finite numbers as strings)."""

        def num(x: float | None) -> float | str | None:
            if x is None:
                return None
            return float(x) if np.isfinite(x) else str(float(x))

        return {
            "kind": self.kind,
            "joint": self.joint,
            "time": num(self.time),
            "value": num(self.value),
            "bound": num(self.bound),
            "severity": self.severity,
            "sample": self.sample,
            "segment": self.segment,
            "end_time": num(self.end_time),
            "worst_time": num(self.worst_time),
            "count": self.count,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class CheckResult:
    """How one check family went.

    Attributes:
        name: family name (see :data:`franka_icem.validation.config.CHECK_FAMILIES`).
        status: ``"passed"``, ``"failed"`` or ``"skipped"``.
        detail: why it was skipped, or what it covered.
        seconds: wall time [s].
    """

    name: str
    status: Literal["passed", "failed", "skipped"]
    detail: str = ""
    seconds: float = 0.0


@dataclass(frozen=True)
class ValidationReport:
    """The validator's verdict on one trajectory.

    Attributes:
        violations: errors, sorted by time.
        warnings: findings that do not fail the trajectory.
        checks: one entry per check family.
        source: the validated file, or ``"<memory>"``.
        num_samples: rows validated.
        duration: [s] from the first to the last row.
        suppressed: per kind, errors not listed because of ``max_violations_per_check``.
        suppressed_warnings: the same for warnings.
        config: the configuration used (:meth:`ValidationConfig.to_dict`).
    """

    violations: tuple[Violation, ...]
    warnings: tuple[Violation, ...]
    checks: tuple[CheckResult, ...]
    source: str = "<memory>"
    num_samples: int = 0
    duration: float = 0.0
    suppressed: dict[str, int] = field(default_factory=dict)
    suppressed_warnings: dict[str, int] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True when no error was found (warnings allowed)."""
        return not self.violations

    def kinds(self) -> set[str]:
        """The kinds of error found."""
        return {v.kind for v in self.violations}

    def of_kind(self, kind: str) -> list[Violation]:
        """The errors and warnings of one kind."""
        return [v for v in (*self.violations, *self.warnings) if v.kind == kind]

    def counts(self) -> dict[str, int]:
        """Error runs per kind, suppressed ones included."""
        c = Counter(v.kind for v in self.violations)
        for k, n in self.suppressed.items():
            c[k] += n
        return dict(sorted(c.items()))

    def summary(self) -> str:
        """A few lines of plain text: verdict, counts per kind, the first violations."""
        head = "PASSED" if self.passed else "FAILED"
        lines = [
            f"{head}: {self.source}, {self.num_samples} samples, {self.duration:.3f} s; "
            f"{sum(self.counts().values())} violation(s), {len(self.warnings)} warning(s)"
        ]
        for c in self.checks:
            extra = f" ({c.detail})" if c.detail else ""
            lines.append(f"  {c.name:15s} {c.status}{extra}")
        for kind, n in self.counts().items():
            lines.append(f"  {kind}: {n}")
        for v in self.violations[:10]:
            lines.append(
                f"  t={v.time:.3f}s {v.kind} {v.joint or ''}: {v.value:.6g} vs {v.bound:.6g} {v.detail}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the ``--json`` output)."""
        return {
            "passed": self.passed,
            "source": self.source,
            "num_samples": self.num_samples,
            "duration": self.duration,
            "counts": self.counts(),
            "checks": [
                {"name": c.name, "status": c.status, "detail": c.detail, "seconds": c.seconds}
                for c in self.checks
            ],
            "violations": [v.to_dict() for v in self.violations],
            "warnings": [v.to_dict() for v in self.warnings],
            "suppressed": dict(self.suppressed),
            "suppressed_warnings": dict(self.suppressed_warnings),
            "config": self.config,
        }

    def summary_dict(self) -> dict[str, Any]:
        """The short form for manifests: verdict, counts, checks, first violations."""
        return {
            "passed": self.passed,
            "num_samples": self.num_samples,
            "duration": self.duration,
            "counts": self.counts(),
            "num_warnings": len(self.warnings),
            "checks": {c.name: c.status for c in self.checks},
            "first_violations": [v.to_dict() for v in self.violations[:20]],
        }


def runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) indices, inclusive, of the runs of True in a 1-D mask."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    d = np.diff(np.concatenate(([0], m.view(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def exceedances(
    kind: str,
    value: NDArray[np.float64],
    lower: NDArray[np.float64] | float | None,
    upper: NDArray[np.float64] | float | None,
    times: NDArray[np.float64],
    rows: NDArray[np.int64],
    labels: tuple[str | None, ...],
    *,
    segment: int | None = None,
    severity: Severity = "error",
    detail: str = "",
    unit: str = "",
    rel_slack: float = 1e-6,
) -> list[Violation]:
    """Violations where ``value`` leaves ``[lower, upper]``, one per run of samples per column.

    Args:
        kind: violation kind.
        value: (N, C) values per sample and column (or (N,) for one column).
        lower: lower bound, broadcastable to ``value``, or None for no lower bound.
        upper: upper bound, broadcastable to ``value``, or None.
        times: (N,) [s] time of each sample.
        rows: (N,) timeline row of each sample.
        labels: (C,) joint / link label of each column.
        segment: arm segment index for the violations.
        severity: ``"error"`` or ``"warning"``.
        detail: text appended to each violation.
        unit: unit appended to the detail.
        rel_slack: floating-point slack: a value counts as outside only when it exceeds the
            bound by more than ``rel_slack * |bound|`` (1e-6 of the bound by default, far below
            any margin; it keeps a trajectory that sits exactly on a limit from failing on
            rounding noise of its finite differences).
    """
    v = np.asarray(value, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    lo = np.broadcast_to(-np.inf if lower is None else lower, v.shape)
    hi = np.broadcast_to(np.inf if upper is None else upper, v.shape)
    over = v - hi
    under = lo - v
    excess = np.maximum(over, under)
    slack = rel_slack * np.maximum(np.abs(np.where(over >= under, hi, lo)), 0.0)
    slack = np.where(np.isfinite(slack), slack, 0.0)
    bad = excess > slack
    out: list[Violation] = []
    bad_cols = np.flatnonzero(bad.any(axis=0))
    for c in bad_cols.tolist():
        for a, b in runs(bad[:, c]):
            w = a + int(np.argmax(excess[a : b + 1, c]))
            bound = hi[w, c] if over[w, c] >= under[w, c] else lo[w, c]
            text = detail
            if unit:
                text = f"{detail} [{unit}]".strip()
            out.append(
                Violation(
                    kind=kind,
                    joint=labels[c],
                    time=float(times[a]),
                    value=float(v[w, c]),
                    bound=float(bound),
                    severity=severity,
                    sample=int(rows[a]),
                    segment=segment,
                    end_time=float(times[b]),
                    worst_time=float(times[w]),
                    count=b - a + 1,
                    detail=text,
                )
            )
    return out
