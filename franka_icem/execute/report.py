"""What ``execute`` did: per-segment tracking, duration stretch, every hand call's outcome."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.limits import ARM_JOINT_NAMES

__all__ = ["ExecutionReport", "ExecutionStatus", "HandResult", "SegmentResult"]

Array = NDArray[np.float64]

ExecutionStatus = Literal["completed", "dry_run", "hand_failed", "interrupted", "control_error"]


@dataclass(frozen=True)
class SegmentResult:
    """One arm segment as executed.

    Attributes:
        index: segment index in the file.
        file_duration: [s] the segment's duration in the file, divided by the speed factor.
        executed_duration: [s] robot time from the first command to the end of the segment's
            motion (the last sample reached; settling not included).
        tracking_max, tracking_rms: (7,) [rad] measured minus file position over the segment.
        command_max: (7,) [rad] largest difference between the robot's desired position
            (``q_d``, what the motion generator commanded) and the file.
        final_error: (7,) [rad] measured minus the segment's last sample once settled.
        settle_time: [s] after the end of the motion until the arm was at rest there.
        settled: whether it came to rest within the tolerance before the timeout.
        completed: False when the run stopped during this segment.
    """

    index: int
    file_duration: float
    executed_duration: float
    tracking_max: Array
    tracking_rms: Array
    command_max: Array
    final_error: Array
    settle_time: float
    settled: bool
    completed: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index, "file_duration": self.file_duration,
            "executed_duration": self.executed_duration,
            "tracking_max": self.tracking_max.tolist(), "tracking_rms": self.tracking_rms.tolist(),
            "command_max": self.command_max.tolist(), "final_error": self.final_error.tolist(),
            "settle_time": self.settle_time, "settled": self.settled, "completed": self.completed,
        }


@dataclass(frozen=True)
class HandResult:
    """One Franka Hand call between segments.

    Attributes:
        index: gripper action index in the file.
        after_segment: the segment it follows.
        kind: ``"move"`` or ``"grasp"``.
        width, speed, force, epsilon_inner, epsilon_outer: the call's parameters (from the file).
        ok: what the hand answered (a grasp is ok when the fingers stop within the epsilons).
        measured_width: [m] finger opening after the call.
        is_grasped: the hand's grasp flag after the call.
        duration: [s] how long the call took; expected_duration: [s] what the file allows.
        message: why it failed (empty when ok).
    """

    index: int
    after_segment: int
    kind: str
    width: float
    speed: float
    force: float
    epsilon_inner: float
    epsilon_outer: float
    ok: bool
    measured_width: float
    is_grasped: bool
    duration: float
    expected_duration: float
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ExecutionReport:
    """The outcome of one ``execute`` run.

    Attributes:
        file: the trajectory file.
        host: the robot.
        config: the :class:`~franka_icem.execute.config.ExecuteConfig` as a dictionary.
        status: ``completed``, ``dry_run`` (nothing moved), ``hand_failed`` (a hand call failed;
            the arm is at rest after the segment before it), ``interrupted`` (Ctrl-C; stopped with
            a stop motion), ``control_error`` (the robot aborted a motion, e.g. a reflex).
        message: one line saying what happened and where.
        start_offset: [rad] largest joint difference to the trajectory's start before the run.
        moved_to_start: whether a joint motion to the start ran first.
        segments: the arm segments that ran (the last one may be incomplete).
        hand: the hand calls that ran.
        overrides: problems ``--force`` let through (also in the log).
        warnings: anything else worth knowing.
        file_arm_duration: [s] the file's arm segments, divided by the speed factor.
        file_duration: [s] the file's whole timeline (gripper holds included), divided by the speed
            factor.
        executed_arm_duration: [s] sum of the segments' executed durations.
        executed_duration: [s] robot time from the first segment's start to the end of the run.
        at_rest: whether the arm was at rest when the run ended (``final_speed`` below 0.02 rad/s).
        final_speed: [rad/s] the largest joint displacement over about 20 ms at the end of the run,
            divided by that time.
        log_path: where the CSV log was written (None when not asked for).
    """

    file: Path
    host: str
    config: dict[str, Any]
    status: ExecutionStatus
    message: str
    start_offset: float
    moved_to_start: bool
    segments: tuple[SegmentResult, ...] = ()
    hand: tuple[HandResult, ...] = ()
    overrides: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    file_arm_duration: float = 0.0
    file_duration: float = 0.0
    executed_arm_duration: float = 0.0
    executed_duration: float = 0.0
    at_rest: bool = True
    final_speed: float = 0.0
    log_path: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Completed with every segment settled at its last sample."""
        return self.status == "completed" and all(s.settled and s.completed for s in self.segments)

    @property
    def tracking_max(self) -> Array:
        """(7,) [rad] largest tracking error of each joint over all segments."""
        if not self.segments:
            return np.zeros(7)
        return np.max(np.stack([s.tracking_max for s in self.segments]), axis=0)

    @property
    def tracking_rms(self) -> Array:
        """(7,) [rad] RMS tracking error of each joint, weighted by segment duration."""
        if not self.segments:
            return np.zeros(7)
        w = np.array([max(s.executed_duration, 1e-9) for s in self.segments])
        ms = np.stack([s.tracking_rms**2 for s in self.segments])
        return np.sqrt((w[:, None] * ms).sum(axis=0) / w.sum())

    @property
    def final_error_max(self) -> Array:
        """(7,) [rad] largest absolute settled error of each joint over all segment ends."""
        if not self.segments:
            return np.zeros(7)
        return np.max(np.abs(np.stack([s.final_error for s in self.segments])), axis=0)

    @property
    def arm_duration_stretch(self) -> float:
        """Executed arm time over the file's arm time (at the speed factor); 1.0 is exact."""
        done = [s for s in self.segments if s.completed]
        if not done:
            return float("nan")
        return sum(s.executed_duration for s in done) / max(sum(s.file_duration for s in done), 1e-9)

    @property
    def duration_stretch(self) -> float:
        """Executed run time (arm, settling and hand calls) over the file's timeline duration."""
        if self.status != "completed" or self.file_duration <= 0:
            return float("nan")
        return self.executed_duration / self.file_duration

    def summary_lines(self) -> list[str]:
        """The plain-text report (what the CLI prints, without colours)."""
        lines = [f"execute {self.file} on {self.host}: {self.status.upper()}: {self.message}"]
        for o in self.overrides:
            lines.append(f"  OVERRIDE (--force): {o}")
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        if not self.segments:
            return lines
        lines.append(f"  segments: {len(self.segments)}; arm {self.executed_arm_duration:.3f} s executed vs "
                     f"{sum(s.file_duration for s in self.segments):.3f} s in the file "
                     f"(stretch {self.arm_duration_stretch:.3f}); whole run {self.executed_duration:.3f} s "
                     f"vs {self.file_duration:.3f} s (stretch {self.duration_stretch:.3f})")
        lines.append("  joint        track max [mrad]  track rms [mrad]  final max [mrad]")
        tm, tr, fe = self.tracking_max, self.tracking_rms, self.final_error_max
        for j, name in enumerate(ARM_JOINT_NAMES):
            lines.append(f"  {name:<12} {1e3 * tm[j]:16.2f}  {1e3 * tr[j]:16.2f}  {1e3 * fe[j]:16.2f}")
        for h in self.hand:
            what = f"{h.kind}(width={1e3 * h.width:.1f} mm, speed={h.speed:.3f} m/s"
            if h.kind == "grasp":
                what += (f", force={h.force:.0f} N, eps=-{1e3 * h.epsilon_inner:.1f}/"
                         f"+{1e3 * h.epsilon_outer:.1f} mm")
            what += ")"
            verdict = "ok" if h.ok else f"FAILED: {h.message}"
            lines.append(f"  hand {h.index} after segment {h.after_segment}: {what} -> {verdict}; "
                         f"width {1e3 * h.measured_width:.1f} mm, {h.duration:.2f} s")
        return lines

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": str(self.file), "host": self.host, "config": self.config, "status": self.status,
            "message": self.message, "passed": self.passed, "start_offset": self.start_offset,
            "moved_to_start": self.moved_to_start,
            "segments": [s.to_dict() for s in self.segments], "hand": [h.to_dict() for h in self.hand],
            "overrides": list(self.overrides), "warnings": list(self.warnings),
            "file_arm_duration": self.file_arm_duration, "file_duration": self.file_duration,
            "executed_arm_duration": self.executed_arm_duration,
            "executed_duration": self.executed_duration,
            "arm_duration_stretch": self.arm_duration_stretch, "duration_stretch": self.duration_stretch,
            "tracking_max": self.tracking_max.tolist(), "tracking_rms": self.tracking_rms.tolist(),
            "final_error_max": self.final_error_max.tolist(), "at_rest": self.at_rest,
            "final_speed": self.final_speed,
            "log_path": None if self.log_path is None else str(self.log_path), "extra": self.extra,
        }
