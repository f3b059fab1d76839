"""ReplayReport: what happened when a trajectory was played on the FR3 in the FR3 scene."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.gripper import GripperAction
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.replay.contacts import ContactEvent, GraspWindow

__all__ = ["GripperOutcome", "ReplayRecording", "ReplayReport"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class ReplayRecording:
    """The simulated time series, one row per 1 ms step (for plots and video).

    Attributes:
        t: (N,) [s] time of each row (state before the row's command is applied).
        segment: (N,) [-] arm segment of each row, -1 while the arm holds (gripper action or the
            final settle).
        q, dq: (N, 7) [rad], [rad/s] simulated joint positions and velocities.
        q_ref, dq_ref, ddq_ref: (N, 7) commanded positions, velocities, accelerations.
        tau: (N, 7) [Nm] joint torques (servo plus gravity compensation).
        tcp: (N, 3) [m] simulated TCP; tcp_ref: (N, 3) [m] TCP of ``q_ref``.
        finger_width: (N,) [m]; gripper_force: (N,) [N] width-servo force.
        objects_pos: (N, n_obj, 3) [m] object centres.
        qpos: (N, nq) full ``qpos`` (empty (N, 0) when not recorded).
        plan_tcp: (T + 1, 3) [m] the plan's TCP path.
        goals: (n_goal, 3) [m] the episode's goals.
        follow: (N,) [-] True on rows of segments that follow the plan.
        tau_max: (7,) [Nm] torque limits of the model.
    """

    t: Array
    segment: IntArray
    q: Array
    dq: Array
    q_ref: Array
    dq_ref: Array
    ddq_ref: Array
    tau: Array
    tcp: Array
    tcp_ref: Array
    finger_width: Array
    gripper_force: Array
    objects_pos: Array
    qpos: Array
    plan_tcp: Array
    goals: Array
    follow: NDArray[np.bool_]
    tau_max: Array

    @property
    def num_rows(self) -> int:
        """N."""
        return int(self.t.shape[0])


@dataclass(frozen=True)
class GripperOutcome:
    """How one gripper action went.

    Attributes:
        index: action index.
        action: the Franka Hand call.
        t_start, t_end: [s] the hold in which it ran.
        final_width: [m] finger opening at the end of the hold.
        grasped: for a grasp, whether ``width - epsilon_inner < final_width < width +
            epsilon_outer`` (libfranka's success test); None for a move.
        settled: whether the call had finished by the end of the hold: a move within 1 mm of its
            width (or stopped against something), a grasp blocked and squeezing with 95 % of its
            force.
        target_object: the object the fingers close on (closing actions), else None.
    """

    index: int
    action: GripperAction
    t_start: float
    t_end: float
    final_width: float
    grasped: bool | None
    settled: bool
    target_object: int | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy."""
        return {
            "index": self.index, "action": self.action.to_dict(), "t_start": self.t_start,
            "t_end": self.t_end, "final_width": self.final_width, "grasped": self.grasped,
            "settled": self.settled, "target_object": self.target_object,
        }


@dataclass(frozen=True)
class ReplayReport:
    """Verdict and measurements of one replay. ``passed`` is True only when the task's own success
    test holds at the end and nothing unsafe happened; ``reasons`` says why not.

    Attributes:
        passed: the verdict.
        reasons: failure reasons (empty when passed); the first word names the kind:
            ``task not solved``, ``unplanned contact``, ``joint tracking``, ``TCP tracking``,
            ``torque saturated``, ``joint limit``, ``grasp failed``, ``simulation``.
        warnings: findings that do not fail the replay (e.g. TCP off the plan's path).
        task: task name.
        success: the task's success test at the end.
        first_success_time: [s] first time the success test held, or None.
        object_errors: (n_obj,) [m] final distance of each object from its goal (for ``reach``:
            one entry, the TCP's distance from the goal).
        object_final: (n_obj, 3) [m] final object centres.
        success_threshold: [m] the task's distance threshold.
        joint_tracking_max: (7,) [rad] largest |q_sim - q_ref| per joint.
        joint_tracking_rms: (7,) [rad] RMS of q_sim - q_ref per joint.
        tcp_tracking_max: [m] largest distance of the simulated TCP from the commanded TCP.
        tcp_tracking_rms: [m] its RMS.
        plan_deviation_max: [m] largest distance of the simulated TCP from the plan's TCP path
            (rows that follow the plan); nan when no row does.
        plan_coverage_max: [m] largest distance of a plan waypoint from the simulated TCP path.
        peak_torque: (7,) [Nm] largest |tau| per joint; tau_max: (7,) [Nm] the model's limits.
        peak_gripper_force: [N] largest width-servo force.
        unplanned_contacts: the unplanned contact events (at most ``max_contact_events``).
        num_unplanned_contacts: total count of unplanned contact events.
        gripper: outcome of every gripper action.
        grasp_windows: when the fingers were allowed to touch which object.
        duration: [s] simulated time (trajectory plus holds plus settle).
        wall_time: [s] computation time of the replay.
        config: the ReplayConfig as a dict.
        source: provenance (trajectory file, plan file and hash, twin file).
        timing: the trajectory's timing against its plan's
            (:func:`~franka_icem.timing.retime.timing_summary`), or None when unknown.
        recording: the time series (not part of :meth:`to_dict`).
    """

    passed: bool
    reasons: tuple[str, ...]
    warnings: tuple[str, ...]
    task: str
    success: bool
    first_success_time: float | None
    object_errors: Array
    object_final: Array
    success_threshold: float
    joint_tracking_max: Array
    joint_tracking_rms: Array
    tcp_tracking_max: float
    tcp_tracking_rms: float
    plan_deviation_max: float
    plan_coverage_max: float
    peak_torque: Array
    tau_max: Array
    peak_gripper_force: float
    unplanned_contacts: tuple[ContactEvent, ...]
    num_unplanned_contacts: int
    gripper: tuple[GripperOutcome, ...]
    grasp_windows: tuple[GraspWindow, ...]
    duration: float
    wall_time: float
    config: dict[str, Any] = field(default_factory=dict)
    source: dict[str, Any] = field(default_factory=dict)
    timing: dict[str, Any] | None = None
    recording: ReplayRecording | None = field(default=None, repr=False, compare=False)

    def summary(self) -> str:
        """A few lines for logs and the CLI."""
        lines = [f"replay of {self.task}: {'PASSED' if self.passed else 'FAILED'}"]
        lines += [f"  - {r}" for r in self.reasons]
        err = ", ".join(f"{1e3 * e:.1f} mm" for e in self.object_errors)
        lines.append(f"  task success: {self.success}; goal errors: {err} (threshold "
                     f"{1e3 * self.success_threshold:.0f} mm)")
        lines.append(f"  tracking: joints max {1e3 * float(np.max(self.joint_tracking_max)):.2f} mrad, "
                     f"TCP max {1e3 * self.tcp_tracking_max:.2f} mm, plan deviation max "
                     f"{1e3 * self.plan_deviation_max:.1f} mm")
        ratio = self.peak_torque / self.tau_max
        j = int(np.argmax(ratio))
        lines.append(f"  peak torque {ratio[j]:.0%} of the limit ({ARM_JOINT_NAMES[j]}, "
                     f"{self.peak_torque[j]:.1f} Nm); gripper {self.peak_gripper_force:.1f} N; "
                     f"{self.num_unplanned_contacts} unplanned contact(s)")
        if self.timing is not None and self.timing.get("ratio") is not None:
            scales = ", ".join(f"{x:.2f}" for x in self.timing["segments"])
            tm = self.timing
            lines.append(f"  timing: {tm['timing']}; arm motion {tm['arm_duration']:.2f} s for the twin's "
                         f"{tm['plan_duration']:.2f} s ({tm['ratio']:.2f} x; per segment {scales})")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy (without the recording)."""
        return {
            "passed": self.passed,
            "reasons": list(self.reasons),
            "warnings": list(self.warnings),
            "task": self.task,
            "success": self.success,
            "first_success_time": self.first_success_time,
            "object_errors": self.object_errors.tolist(),
            "object_final": self.object_final.tolist(),
            "success_threshold": self.success_threshold,
            "joint_tracking_max": dict(zip(ARM_JOINT_NAMES, self.joint_tracking_max.tolist(), strict=True)),
            "joint_tracking_rms": dict(zip(ARM_JOINT_NAMES, self.joint_tracking_rms.tolist(), strict=True)),
            "tcp_tracking_max": self.tcp_tracking_max,
            "tcp_tracking_rms": self.tcp_tracking_rms,
            "plan_deviation_max": _finite_or_none(self.plan_deviation_max),
            "plan_coverage_max": _finite_or_none(self.plan_coverage_max),
            "peak_torque": dict(zip(ARM_JOINT_NAMES, self.peak_torque.tolist(), strict=True)),
            "tau_max": dict(zip(ARM_JOINT_NAMES, self.tau_max.tolist(), strict=True)),
            "peak_gripper_force": self.peak_gripper_force,
            "unplanned_contacts": [e.to_dict() for e in self.unplanned_contacts],
            "num_unplanned_contacts": self.num_unplanned_contacts,
            "gripper": [g.to_dict() for g in self.gripper],
            "grasp_windows": [
                {"object_index": w.object_index, "t_start": w.t_start, "t_end": w.t_end,
                 "action_index": w.action_index} for w in self.grasp_windows],
            "duration": self.duration,
            "wall_time": self.wall_time,
            "config": self.config,
            "source": self.source,
            "timing": self.timing,
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None
