"""retime: JointPath -> JointTrajectory, sampled at 1 kHz inside every FR3 limit.

Per arm segment:

* ``"move"`` segments (state-to-state, e.g. from the robot's start configuration to the plan's
  first pose) are planned by ruckig from rest to rest along the straight joint-space line, with
  velocity, acceleration and jerk limits;
* ``"follow"`` segments are timed by toppra along the spline through their waypoints (velocity
  including the position-dependent limit, and acceleration), then jerk-limited at 1 kHz by a
  sliding time average (:mod:`franka_icem.timing.jerk_filter`), which also brings velocity and
  acceleration to zero at both ends. With ``RetimeConfig.timing = "plan"`` (default) toppra
  keeps the plan's own timing and only slows down where a limit binds
  (:func:`~franka_icem.timing.toppra_segment.plan_timed_reference`, through the plan's
  waypoints at its control steps); with ``"optimal"`` it runs the path alone as fast as the
  scaled limits allow.

Every segment is then checked sample by sample (:func:`franka_icem.timing.check.check_samples`)
against the envelope, and a follow segment's samples must stay within ``max_path_deviation`` of
toppra's path. A segment that fails is retimed with smaller planning limits, up to
``max_attempts`` times, before :class:`~franka_icem.errors.TimeParameterizationError` is raised.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TimeParameterizationError
from franka_icem.joint_path import JointPath, PathSegment
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory, TrajectorySegment
from franka_icem.limits import ARM_JOINT_NAMES, FR3Limits
from franka_icem.timing.check import SampleCheck, check_samples, check_trajectory
from franka_icem.timing.config import RetimeConfig
from franka_icem.timing.jerk_filter import moving_average, path_deviation
from franka_icem.timing.ruckig_move import ruckig_move
from franka_icem.timing.toppra_segment import plan_timed_reference, toppra_reference

__all__ = ["SegmentTiming", "plan_waypoints", "retime", "retime_segment", "timing_summary"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

_JOIN_TOLERANCE = 1e-9
"""Largest jump [rad] allowed between the end of one path segment and the start of the next."""


@dataclass(frozen=True)
class SegmentTiming:
    """How one segment was timed (stored in the trajectory's metadata).

    Attributes:
        index: segment index.
        kind: ``"move"`` or ``"follow"``.
        num_waypoints: waypoints of the path segment.
        num_samples: 1 kHz samples of the result.
        duration: [s] (num_samples - 1) * 1 ms.
        attempts: attempts used (1 = the configured scales worked).
        speed_scale: planning speed scale of the successful attempt.
        accel_scale: planning acceleration scale of the successful attempt.
        max_path_deviation: [rad] largest joint-space distance of a sample from the reference
            path (0 for moves, which are straight by construction).
        peak_ratio: largest |value| / envelope limit per quantity (velocity, acceleration, jerk).
        wall_time: [s] computation time.
        timing: ``"plan"`` (the plan's own timing, slowed where a limit binds), ``"optimal"``
            or ``"move"`` (a ruckig state-to-state move).
        plan_duration: [s] how long the twin took for this stretch of the plan (None for
            moves and ``"optimal"`` segments without plan timing).
        time_scale: ``duration / plan_duration`` (None without a plan duration): 1 is the
            twin's timing; above it, how much the limits, or ``plan_speed``, slowed it.
    """

    index: int
    kind: str
    num_waypoints: int
    num_samples: int
    duration: float
    attempts: int
    speed_scale: float
    accel_scale: float
    max_path_deviation: float
    peak_ratio: dict[str, float]
    wall_time: float
    timing: str = "optimal"
    plan_duration: float | None = None
    time_scale: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain copy for metadata."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


def _check_inside(seg: PathSegment, limits: FR3Limits, index: int) -> None:
    below = seg.q < limits.q_min
    above = seg.q > limits.q_max
    if np.any(below | above):
        k, j = np.argwhere(below | above)[0]
        raise TimeParameterizationError(
            f"segment {index} waypoint {k}: {ARM_JOINT_NAMES[j]} = {seg.q[k, j]:.5f} rad lies "
            f"outside the retiming envelope [{limits.q_min[j]:.5f}, {limits.q_max[j]:.5f}] rad"
        )


def _check_straight(seg: PathSegment, tolerance: float, index: int) -> None:
    a, b = seg.q[0], seg.q[-1]
    ab = b - a
    denom = float(ab @ ab)
    if denom == 0.0:
        dist = np.linalg.norm(seg.q - a, axis=1)
    else:
        t = np.clip((seg.q - a) @ ab / denom, 0.0, 1.0)
        dist = np.linalg.norm(seg.q - a - t[:, None] * ab, axis=1)
    worst = int(np.argmax(dist))
    if dist[worst] > tolerance:
        raise TimeParameterizationError(
            f"segment {index} is a 'move' but its waypoint {worst} lies {dist[worst]:.3g} rad off the "
            f"straight joint-space line between its ends (tolerance {tolerance:g} rad); ruckig moves "
            "along that line, so give such a path kind 'follow'"
        )


def plan_waypoints(seg: PathSegment, plan_dt: float) -> tuple[Array, Array]:
    """The waypoints of a follow segment at the plan's control steps and their plan times.

    Returns:
        (q (K, 7) [rad], t (K,) [s]) at the integer plan indices of the segment (its first and
        last waypoint always among them), t relative to the segment's start.
    """
    idx = np.asarray(seg.plan_index, dtype=np.float64)
    whole = np.abs(idx - np.round(idx)) < 1e-9
    whole[0] = whole[-1] = True
    keep = np.flatnonzero(whole)
    times = (idx[keep] - idx[0]) * plan_dt
    distinct = np.concatenate([[True], np.diff(times) > 1e-9])
    return np.asarray(seg.q[keep][distinct]), times[distinct]


def _attempt(
    seg: PathSegment, config: RetimeConfig, env: FR3Limits, speed: float, accel: float, index: int,
    plan_dt: float | None,
) -> tuple[Array, Array, Array, float, SampleCheck]:
    jerk = env.dddq_max * config.jerk_scale
    if seg.kind == "move":
        q, dq, ddq = ruckig_move(
            seg.q[0], seg.q[-1], max_velocity=env.dq_max * speed,
            max_acceleration=env.ddq_max * accel, max_jerk=jerk,
        )
        deviation = 0.0
    else:
        if plan_dt is not None:
            q_wp, t_wp = plan_waypoints(seg, plan_dt)
            ref = plan_timed_reference(
                q_wp, t_wp, env, speed_scale=speed, accel_scale=accel, plan_speed=config.plan_speed,
                grid_period=config.plan_grid_period, min_gridpoints=config.min_gridpoints,
                max_gridpoints=config.max_gridpoints,
            )
        else:
            ref = toppra_reference(
                seg.q, env, speed_scale=speed, accel_scale=accel, grid_step=config.grid_step,
                min_gridpoints=config.min_gridpoints, max_gridpoints=config.max_gridpoints,
            )
        ref_q, _, _ = ref.sample()
        q, dq, ddq, width = moving_average(ref, max_jerk=jerk, max_window=config.max_window)
        window = round(width / SAMPLE_PERIOD) + 2  # the average lags the reference by W / 2
        deviation = float(np.max(path_deviation(q, ref_q, window)))
    return q, dq, ddq, deviation, check_samples(q, dq, ddq, env, segment=index)


def retime_segment(
    seg: PathSegment, config: RetimeConfig | None = None, *, index: int = 0,
    plan_dt: float | None = None,
) -> tuple[TrajectorySegment, SegmentTiming]:
    """Time one path segment from rest to rest at 1 kHz.

    Args:
        seg: the path segment.
        config: retiming settings (defaults to ``RetimeConfig()``).
        index: segment index, for messages.
        plan_dt: [s] control period of the plan the path follows; with ``config.timing ==
            "plan"`` a follow segment keeps that timing (None: ``"optimal"`` timing).

    Returns:
        The sampled segment and how it was timed.

    Raises:
        TimeParameterizationError: if the waypoints leave the envelope's position limits, a
            ``"move"`` is not straight, or no attempt holds every limit and the path tolerance.
    """
    config = config or RetimeConfig()
    env = config.envelope()
    _check_inside(seg, env, index)
    if seg.kind == "move":
        _check_straight(seg, config.straight_tolerance, index)
    by_plan = seg.kind == "follow" and config.timing == "plan" and plan_dt is not None
    if by_plan:
        speed, accel = config.plan_speed_scale, config.plan_accel_scale
    else:
        speed, accel = config.speed_scale, config.accel_scale
    plan_duration = (float(seg.plan_index[-1] - seg.plan_index[0]) * plan_dt
                     if seg.kind == "follow" and plan_dt is not None else None)
    start = time.perf_counter()
    problems: list[str] = []
    for attempt in range(1, config.max_attempts + 1):
        q, dq, ddq, deviation, check = _attempt(seg, config, env, speed, accel, index,
                                                plan_dt if by_plan else None)
        if check.passed and deviation <= config.max_path_deviation:
            duration = (q.shape[0] - 1) * SAMPLE_PERIOD
            timing = SegmentTiming(
                index=index, kind=seg.kind, num_waypoints=int(seg.q.shape[0]),
                num_samples=int(q.shape[0]), duration=duration,
                attempts=attempt, speed_scale=speed, accel_scale=accel,
                max_path_deviation=deviation, peak_ratio=dict(check.peak_ratio),
                wall_time=time.perf_counter() - start,
                timing="move" if seg.kind == "move" else ("plan" if by_plan else "optimal"),
                plan_duration=plan_duration,
                time_scale=(duration / plan_duration if plan_duration else None),
            )
            return TrajectorySegment(q=q, dq=dq, ddq=ddq, kind=seg.kind), timing
        problem = check.summary() if not check.passed else (
            f"samples leave the path by {deviation:.3g} rad (max_path_deviation "
            f"{config.max_path_deviation:g} rad)"
        )
        problems.append(f"attempt {attempt} (speed_scale {speed:.3g}, accel_scale {accel:.3g}): {problem}")
        logger.info("segment %d: %s; retrying slower", index, problems[-1])
        speed *= config.attempt_shrink
        accel *= config.attempt_shrink
    raise TimeParameterizationError(
        f"segment {index} ({seg.kind}, {seg.q.shape[0]} waypoints) could not be timed within the "
        f"limits in {config.max_attempts} attempts:\n" + "\n".join(problems)
    )


def retime(path: JointPath, config: RetimeConfig | None = None) -> JointTrajectory:
    """Time-parameterise a joint path at 1 kHz inside every FR3 limit.

    Args:
        path: the untimed path (segments join exactly; each starts and ends at rest).
        config: retiming settings (defaults to ``RetimeConfig()``).

    Returns:
        The trajectory: one 1 kHz segment per path segment, each from rest to rest, with the
        path's gripper actions between them. Its metadata holds the path's metadata plus
        ``"retime"`` (settings, envelope and per-segment :class:`SegmentTiming`).

    Raises:
        TimeParameterizationError: if segments do not join, or a segment cannot be timed.
    """
    config = config or RetimeConfig()
    env = config.envelope()
    for i in range(1, len(path.segments)):
        jump = float(np.max(np.abs(path.segments[i].q[0] - path.segments[i - 1].q[-1])))
        if jump > _JOIN_TOLERANCE:
            raise TimeParameterizationError(
                f"path segment {i} starts {jump:.3g} rad away from where segment {i - 1} ends"
            )
    segments: list[TrajectorySegment] = []
    timings: list[SegmentTiming] = []
    for i, seg in enumerate(path.segments):
        out, timing = retime_segment(seg, config, index=i, plan_dt=path.plan_dt)
        if segments:  # join exactly: the path's ends are the same configuration
            q = out.q.copy()
            q[0] = segments[-1].q[-1]
            out = TrajectorySegment(q=q, dq=out.dq, ddq=out.ddq, kind=out.kind)
        segments.append(out)
        timings.append(timing)
    metadata = dict(path.metadata)
    metadata["retime"] = {
        "config": config.to_dict(),
        "envelope": env.to_dict(),
        "segments": [t.to_dict() for t in timings],
    }
    traj = JointTrajectory(
        segments=tuple(segments),
        gripper_actions=path.gripper_actions,
        initial_gripper_width=path.initial_gripper_width,
        metadata=metadata,
    )
    final = check_trajectory(traj, env)
    if not final.passed:  # each segment passed on its own; only a join can fail here
        raise TimeParameterizationError(f"retimed trajectory violates limits:\n{final.summary()}")
    return traj


def timing_summary(metadata: dict[str, Any]) -> dict[str, Any] | None:
    """How a trajectory's arm motion compares with its plan's timing, from its metadata.

    Args:
        metadata: a trajectory's metadata (``metadata["retime"]["segments"]`` as :func:`retime`
            writes it; survives every export format that keeps metadata).

    Returns:
        ``{"timing", "segments": [time_scale per follow segment], "arm_duration",
        "plan_duration", "ratio"}`` ([s]; ``ratio`` = arm / plan duration over the follow
        segments, 1 = the twin's own timing), or None without retiming metadata or plan timing.
    """
    segments = (metadata.get("retime") or {}).get("segments") or []
    follow = [s for s in segments if s.get("kind") == "follow"]
    timed = [s for s in follow if s.get("plan_duration")]
    if not timed:
        return None
    arm = float(sum(s["duration"] for s in timed))
    plan = float(sum(s["plan_duration"] for s in timed))
    modes = sorted({str(s.get("timing", "optimal")) for s in follow})
    return {
        "timing": modes[0] if len(modes) == 1 else "+".join(modes),
        "segments": [float(s["time_scale"]) for s in timed],
        "arm_duration": arm,
        "plan_duration": plan,
        "ratio": arm / plan if plan > 0.0 else None,
    }
