"""``execute``: run a validated trajectory file on an FR3 through franky.

The run, in order:

1. pre-flight (:mod:`~franka_icem.execute.preflight`): the file must be the ``validated`` export
   its manifest describes (``force`` overrides, recorded in the log and report);
2. connect, read the joint state; when the arm is not at the trajectory's start, move there with
   a slow joint motion only if ``assume_yes`` or ``confirm`` says so, else refuse;
3. ``dry_run`` stops here: nothing has moved;
4. each arm segment as a motion (:mod:`~franka_icem.execute.franky_link`), settled at its last
   sample, then the hand call that follows it with the file's width, speed, force and epsilons. A
   failed hand call ends the run with the arm at rest after its segment; Ctrl-C ends it with a
   stop motion; a control exception (reflex) ends it with that exception's message.

Everything the robot reported goes into an :class:`~franka_icem.execute.log.ExecutionLog`
(written as CSV when asked) and the :class:`~franka_icem.execute.report.ExecutionReport`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ExecutionRefused
from franka_icem.execute.config import ExecuteConfig
from franka_icem.execute.franky_link import FrankyLink, MotionRecord, ctrl_c_latch
from franka_icem.execute.log import ExecutionLog, SampleBlock
from franka_icem.execute.preflight import (
    PreflightResult,
    StartOffset,
    check_trajectory_file,
    start_offset,
)
from franka_icem.execute.reference import segment_reference
from franka_icem.execute.report import ExecutionReport, ExecutionStatus, HandResult, SegmentResult
from franka_icem.io_utils import sha256_file
from franka_icem.joint_trajectory import TrajectorySegment
from franka_icem.versions import software_versions

__all__ = ["execute_trajectory"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

HAND_WIDTH_WARNING = 0.005
"""[m] warn when the hand's opening differs this much from the file's initial width."""
MOVING_VELOCITY = 0.05
"""[rad/s] a robot faster than this on any joint is moving: refuse to start."""
REST_VELOCITY = 0.02
"""[rad/s] the arm is at rest at the end of a run when no joint moved more than this times the
time of :data:`REST_SAMPLES` readings 2 ms apart."""
REST_SAMPLES = 10


def _blocks(rec: MotionRecord, segment: int, t0: float, phase: str) -> list[SampleBlock]:
    """Split a motion's rows into its phases (motion, settle, stop)."""
    n = rec.t.size
    cuts = [(0, min(rec.end_index + 1, rec.stop_index, n), phase),
            (min(rec.end_index + 1, rec.stop_index, n), min(rec.stop_index, n), "settle"),
            (min(rec.stop_index, n), n, "stop")]
    out = []
    for a, b, name in cuts:
        if b > a:
            out.append(SampleBlock(phase=name, segment=segment, t=rec.t[a:b] - t0, q_ref=rec.q_ref[a:b],
                                   q_cmd=rec.q_cmd[a:b], q=rec.q[a:b], dq=rec.dq[a:b]))
    return out


def _last_rel(rec: MotionRecord) -> float:
    """[s] the motion's last commanded time (0 when it never ran)."""
    finite = rec.rel[np.isfinite(rec.rel)]
    return float(finite[-1]) if finite.size else 0.0


def _segment_result(index: int, rec: MotionRecord, file_duration: float, q_end: Array) -> SegmentResult:
    m = min(rec.end_index + 1, rec.stop_index, rec.t.size)
    err = rec.q[:m] - rec.q_ref[:m]
    cmd = rec.q_cmd[:m] - rec.q_ref[:m]
    if m:
        tmax, trms = np.max(np.abs(err), axis=0), np.sqrt(np.mean(err**2, axis=0))
        cmax = np.nanmax(np.abs(cmd), axis=0) if np.any(np.isfinite(cmd)) else np.zeros(7)
    else:
        tmax = trms = cmax = np.zeros(7)
    completed = not rec.interrupted and rec.error is None and rec.end_index < rec.t.size
    reached = float(rec.rel[rec.end_index]) if rec.end_index < rec.t.size else _last_rel(rec)
    settle = rec.settle_time if np.isfinite(rec.settle_time) else 0.0
    return SegmentResult(
        index=index, file_duration=file_duration, executed_duration=reached + settle,
        tracking_max=tmax, tracking_rms=trms, command_max=cmax, final_error=rec.final_q - q_end,
        settle_time=settle, settled=rec.settled, completed=completed,
    )


def _log_header(log: ExecutionLog, pre: PreflightResult, cfg: ExecuteConfig) -> None:
    log.add_header("franka-icem execution log", "franka-icem/execution-log/1")
    log.add_header("file", str(pre.path))
    log.add_header("file_sha256", sha256_file(pre.path))
    log.add_header("manifest_status", None if pre.manifest is None else pre.manifest.get("status"))
    log.add_header("config", cfg.to_dict())
    log.add_header("software", software_versions())
    for o in pre.overrides:
        log.add_header("OVERRIDE (--force)", o)


@dataclass
class _Session:
    """One connected run: what every step reads and adds to, and :meth:`finish` reports."""

    cfg: ExecuteConfig
    pre: PreflightResult
    link: FrankyLink
    log: ExecutionLog
    log_path: str | Path | None
    say: Callable[[str], None]
    t_run0: float
    offset: StartOffset
    common: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    moved: bool = False
    segments: list[SegmentResult] = field(default_factory=list)
    hand: list[HandResult] = field(default_factory=list)
    t_first: float | None = None

    def finish(self, status: ExecutionStatus, message: str) -> ExecutionReport:
        """The report of the run so far (the arm's rest measured now); the log written if asked."""
        link, log = self.link, self.log
        # the arm's mean speed over about 20 ms from its displacement, not one velocity reading
        # (franky-sim's idle servo chatters on joint 7 at +-0.08 rad/s with a 0.1 mrad amplitude)
        t_a, samples = time.monotonic(), []
        for _ in range(REST_SAMPLES):
            samples.append(link.joint_state()[0])
            time.sleep(0.002)
        span = np.ptp(np.stack(samples), axis=0)
        speed = float(np.max(span) / max(time.monotonic() - t_a, 1e-3))
        t_end = link.time()
        log.add_note(t_end - self.t_run0, f"{status}: {message}")
        report = ExecutionReport(
            status=status, message=message, moved_to_start=self.moved, segments=tuple(self.segments),
            hand=tuple(self.hand), warnings=tuple(self.warnings),
            executed_arm_duration=sum(s.executed_duration for s in self.segments),
            executed_duration=0.0 if self.t_first is None else t_end - self.t_first,
            at_rest=speed < REST_VELOCITY, final_speed=speed,
            log_path=None if self.log_path is None else Path(self.log_path),
            extra={"franky": link.versions(), "log_samples": log.num_samples}, **self.common,
        )
        if self.log_path is not None:
            log.write(self.log_path)
        return report


def execute_trajectory(
    path: str | Path,
    config: ExecuteConfig,
    confirm: Callable[[str], bool] | None = None,
    log_path: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> ExecutionReport:
    """Run a validated trajectory file on the FR3 at ``config.host``.

    The steps: pre-flight, connect (:func:`_connect`), move to the start
    (:func:`_move_to_start`), check the hand (:func:`_check_hand_width`), then each segment and
    the hand call after it (:func:`_run_segment`, :func:`_run_hand_call`). Every step that ends
    the run early returns the report of :meth:`_Session.finish`.

    Args:
        path: the exported trajectory (csv, libfranka, ros2 or json, with its manifest).
        config: how to run it.
        confirm: asked before moving to the trajectory's start when the robot is elsewhere;
            None refuses unless ``config.assume_yes``.
        log_path: write the CSV log there (also when the run fails or is interrupted).
        progress: called with a line before each motion and hand call.

    Returns:
        The report (its ``status`` says whether the run completed).

    Raises:
        ExecutionRefused: a pre-flight check failed (nothing moved).
        RobotUnavailable: franky is missing or the robot cannot be reached.
    """
    cfg = config

    def say(text: str) -> None:
        logger.info(text)
        if progress is not None:
            progress(text)

    pre = check_trajectory_file(path, force=cfg.force)
    with ctrl_c_latch():  # a Ctrl-C is seen by the polling loops even if franky consumed it
        return _execute(pre, cfg, confirm, log_path, say)


def _execute(pre: PreflightResult, cfg: ExecuteConfig, confirm: Callable[[str], bool] | None,
             log_path: str | Path | None, say: Callable[[str], None]) -> ExecutionReport:
    """:func:`execute_trajectory` after the pre-flight checks."""
    run = _connect(pre, cfg, log_path, say)
    stopped = _move_to_start(run, confirm)
    if stopped is not None:
        return stopped
    _check_hand_width(run)
    traj = pre.trajectory
    if cfg.dry_run:
        return run.finish("dry_run", f"connected to {cfg.host}; {len(traj.segments)} segment(s) and "
                          f"{len(traj.gripper_actions)} hand call(s) checked; nothing moved")
    run.t_first = run.link.time()
    for i, seg in enumerate(traj.segments):
        stopped = _run_segment(run, i, seg)
        if stopped is None and i < len(traj.gripper_actions):
            stopped = _run_hand_call(run, i)
        if stopped is not None:
            return stopped
    worst = max((float(np.max(np.abs(s.final_error))) for s in run.segments), default=0.0)
    return run.finish("completed", f"{len(run.segments)} segment(s) and {len(run.hand)} hand call(s); "
                      f"largest segment-end error {1e3 * worst:.2f} mrad")


def _connect(pre: PreflightResult, cfg: ExecuteConfig, log_path: str | Path | None,
             say: Callable[[str], None]) -> _Session:
    """Start the log, connect, refuse a moving robot and measure how far it is from the start."""
    traj = pre.trajectory
    log = ExecutionLog()
    _log_header(log, pre, cfg)
    link = FrankyLink(cfg.host, with_hand=bool(traj.gripper_actions))
    f = cfg.speed_factor
    q0, dq0 = link.joint_state()
    if np.max(np.abs(dq0)) > MOVING_VELOCITY:
        raise ExecutionRefused(f"the robot is moving (joint speed {np.max(np.abs(dq0)):.3f} rad/s); "
                               "wait until it is at rest")
    offset = start_offset(q0, traj.start_q)
    t_run0 = link.time()
    common = dict(file=pre.path, host=cfg.host, config=cfg.to_dict(), start_offset=offset.max_abs,
                  overrides=pre.overrides,
                  file_arm_duration=sum(s.duration for s in traj.segments) / f,
                  file_duration=traj.duration / f)
    return _Session(cfg=cfg, pre=pre, link=link, log=log, log_path=log_path, say=say, t_run0=t_run0,
                    offset=offset, common=common)


def _move_to_start(run: _Session, confirm: Callable[[str], bool] | None) -> ExecutionReport | None:
    """When the arm is not at the start: move there if allowed (a dry run only warns), else
    refuse. The report when the move was interrupted or aborted, else None."""
    cfg, traj, offset = run.cfg, run.pre.trajectory, run.offset
    if offset.max_abs <= cfg.start_tolerance:
        return None
    question = (f"The robot is not at the trajectory's start: {offset.describe()}. "
                f"Move there with a slow joint motion (speed {cfg.approach_speed:.2f})?")
    if cfg.dry_run:
        run.warnings.append(f"not at the start ({offset.describe()}); a run would move there first "
                            "after confirmation")
        return None
    if not (cfg.assume_yes or (confirm is not None and confirm(question))):
        raise ExecutionRefused(f"the robot is not at the trajectory's start: {offset.describe()}; "
                               "pass --yes to move there with a slow joint motion first")
    run.say(f"moving to the trajectory's start ({offset.describe()})")
    rec = run.link.move_to(traj.start_q, cfg.approach_speed, cfg.start_tolerance / 2,
                           cfg.settle_velocity, cfg.settle_timeout + 5.0)
    for b in _blocks(rec, -1, run.t_run0, "approach"):
        run.log.add_block(b)
    run.moved = True
    if rec.interrupted:
        return run.finish("interrupted", "Ctrl-C during the move to the start; stopped with a stop motion")
    if rec.error is not None:
        return run.finish("control_error", f"the move to the start was aborted: {rec.error}")
    offset_after = start_offset(rec.final_q, traj.start_q)
    if offset_after.max_abs > cfg.start_tolerance:
        raise ExecutionRefused(f"after the move to the start, {offset_after.describe()}")
    return None


def _check_hand_width(run: _Session) -> None:
    """Warn when the hand's opening is not the file's initial width."""
    traj = run.pre.trajectory
    width = run.link.hand_width()
    if (traj.gripper_actions and np.isfinite(width)
            and abs(width - traj.initial_gripper_width) > HAND_WIDTH_WARNING):
        run.warnings.append(f"the hand is open {1e3 * width:.1f} mm, the file starts at "
                            f"{1e3 * traj.initial_gripper_width:.1f} mm")


def _run_segment(run: _Session, i: int, seg: TrajectorySegment) -> ExecutionReport | None:
    """Segment ``i`` as one motion, logged and scored. The report when it was interrupted or the
    robot aborted it, else None (a segment that did not settle only warns)."""
    cfg, link = run.cfg, run.link
    ref = segment_reference(seg, cfg.speed_factor)
    run.say(f"segment {i}/{len(run.pre.trajectory.segments)}: {ref.duration:.3f} s ({cfg.motion})")
    if cfg.motion == "stream":
        rec = link.stream_segment(ref, np.asarray(cfg.stiffness), cfg.settle_tolerance,
                                  cfg.settle_velocity, cfg.settle_timeout)
    else:
        rec = link.waypoint_segment(ref, cfg.waypoint_step, cfg.settle_tolerance, cfg.settle_velocity,
                                    cfg.settle_timeout)
    for b in _blocks(rec, i, run.t_run0, "segment"):
        run.log.add_block(b)
    result = _segment_result(i, rec, ref.duration, seg.q[-1])
    run.segments.append(result)
    where = (f"segment {i} at t = {_last_rel(rec):.3f} s "
             f"of {ref.duration:.3f} s")
    if rec.interrupted:
        return run.finish("interrupted", f"Ctrl-C during {where}; the arm was stopped with a stop motion")
    if rec.error is not None:
        return run.finish("control_error", f"the robot aborted {where}: {rec.error}")
    if not rec.settled:
        run.warnings.append(f"segment {i} did not settle within {cfg.settle_tolerance * 1e3:.1f} mrad in "
                            f"{cfg.settle_timeout:.1f} s (final error "
                            f"{1e3 * np.max(np.abs(result.final_error)):.2f} mrad)")
    return None


def _run_hand_call(run: _Session, i: int) -> ExecutionReport | None:
    """The hand call after segment ``i``, logged. The report when it was interrupted or failed
    (the arm at rest after its segment), else None."""
    cfg, link = run.cfg, run.link
    f = cfg.speed_factor
    action = run.pre.trajectory.gripper_actions[i]
    run.say(f"hand call {i}: {action.kind} to {1e3 * action.width:.1f} mm")
    t_call = link.time()
    call = link.hand_call(action, action.duration / f + cfg.hand_timeout)
    h = HandResult(index=i, after_segment=i, kind=action.kind, width=action.width, speed=action.speed,
                   force=action.force, epsilon_inner=action.epsilon_inner,
                   epsilon_outer=action.epsilon_outer, ok=call.ok, measured_width=call.width,
                   is_grasped=call.is_grasped, duration=call.duration,
                   expected_duration=action.duration / f, message=call.message)
    run.hand.append(h)
    run.log.add_hand(t_call - run.t_run0, h)
    if call.interrupted:
        return run.finish("interrupted", f"Ctrl-C during hand call {i} ({action.kind}) after segment {i}; "
                          "the hand was stopped, the arm is at rest")
    if not call.ok:
        return run.finish("hand_failed", f"hand call {i} ({action.kind}) after segment {i} failed: "
                          f"{call.message}; stopped with the arm at rest at the end of segment {i}")
    return None
