"""plan_to_joint_path: CartesianPlan -> JointPath by continuous differential IK.

Steps:

1. The plan's gripper commands are turned into events (a change of the command's sign). The TCP
   path is cut at every event: the arm comes to rest at the waypoint where the command changes,
   the Franka Hand acts (``move`` to open, ``grasp`` or ``move`` to close), and the next segment
   starts there.
2. The robot starts at ``start_q`` (default: the ``home`` keyframe). The IK drives that
   configuration to the plan's first TCP pose; the path's first segment is the straight
   joint-space move from ``start_q`` to the configuration found, checked against the obstacles,
   followed by a gripper action that puts the hand in the plan's starting state.
3. Each follow segment is densified (targets at most ``densify_step`` apart) and tracked by the
   backend from the previous configuration, so the path is continuous by construction and never
   depends on a global IK solution per waypoint. A target whose joint step exceeds
   ``max_joint_step``, or whose joint-space midpoint misses the Cartesian midpoint by more than
   ``interpolation_tolerance``, is refined by halving the Cartesian step.
4. Every target must be reached within the tolerances, inside the joint limits and clear of the
   obstacles; otherwise :class:`~franka_icem.ik.base.TrackingError` names the waypoint, its
   target and the error. The per-waypoint :class:`~franka_icem.ik.base.TrackingReport` goes into
   the path's metadata (``metadata["ik"]["tracking"]``).
"""

from __future__ import annotations

import itertools
import logging
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.errors import ConfigError, IKError
from franka_icem.gripper import HAND_MAX_WIDTH, GripperAction, GripperEventRecord
from franka_icem.ik.base import IKBackend, IKStep, TrackingError, TrackingReport, orientation_error
from franka_icem.ik.config import HandActionConfig, IKConfig
from franka_icem.ik.obstacles import BoxObstacle, default_obstacles
from franka_icem.joint_path import JointPath, PathSegment
from franka_icem.limits import ARM_JOINT_NAMES, FR3_LIMITS, HOME_Q
from franka_icem.robot.fr3_description import MAX_WRIST_REACH, SHOULDER, TCP_TO_FLANGE_FRAME

__all__ = [
    "MAX_WRIST_REACH",
    "GripperEvent",
    "gripper_events",
    "make_backend",
    "plan_to_joint_path",
]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

_START_ROUNDS = 200
"""Solver calls (each up to ``max_iterations`` iterations) allowed to reach the first pose."""
_POSTURE_SETTLED = 1e-4
"""[rad] largest joint change of one solver call at the first pose once the posture has settled."""
_LINE_STEP = 0.02
"""[rad] largest joint step between the collision-checked samples of the start move."""
_LIMIT_SLACK = 1e-6
"""[rad] rounding allowed on the IK joint limits."""


@dataclass(frozen=True)
class GripperEvent:
    """A change of the gripper command.

    Attributes:
        waypoint: plan waypoint (row of ``tcp``) where the arm stops for it; the command of step
            ``waypoint`` is the first with the new state.
        close: True for closing, False for opening.
        width: [m] the target width of the resulting hand action.
        action: the Franka Hand call.
    """

    waypoint: int
    close: bool
    width: float
    action: GripperAction

    def record(self) -> GripperEventRecord:
        """What a joint path's metadata records of the event (``metadata["ik"]["events"]``)."""
        return GripperEventRecord(waypoint=self.waypoint, close=self.close, width=self.width)


def make_backend(config: IKConfig, obstacles: Sequence[BoxObstacle]) -> IKBackend:
    """The backend named by ``config.backend`` on the project's FR3 model."""
    if config.backend == "mink":
        from franka_icem.ik.mink_backend import MinkBackend

        return MinkBackend(config, obstacles)
    if config.backend == "placo":
        from franka_icem.ik.placo_backend import PlacoBackend

        return PlacoBackend(config, obstacles)
    raise ConfigError(f"IK backend must be 'mink' or 'placo', got {config.backend!r}")


# --- gripper events ------------------------------------------------------------------------------
def _hand_action(close: bool, width_from: float, width: float, cfg: HandActionConfig) -> GripperAction:
    width = float(np.clip(width, 0.0, HAND_MAX_WIDTH))
    duration = abs(width - width_from) / cfg.speed + cfg.settle_time
    if close and width > cfg.epsilon_inner:
        return GripperAction(kind="grasp", width=width, speed=cfg.speed, force=cfg.grasp_force,
                             epsilon_inner=cfg.epsilon_inner, epsilon_outer=cfg.epsilon_outer,
                             duration=duration)
    return GripperAction(kind="move", width=width if not close else 0.0, speed=cfg.speed,
                         duration=duration)


def _held_width(width: Array, commands: NDArray[np.bool_], start: int, until: int, hold: int) -> float:
    """The finger width the twin held over the closed interval ``[start, until)`` of commands.

    The median of the widths of the states whose last ``hold`` commands all closed, so neither
    the closing itself nor a flicker of the command inside the interval (the fingers spring
    open and close again: 70 mm, then 10 mm) counts; an empty hand that flickers is still an
    empty hand, not a 10 mm grasp. Without such a state, the median from ``hold`` steps after
    ``start`` on.
    """
    settled = [s for s in range(start + hold, until + 1) if np.all(commands[s - hold:s])]
    if settled:
        return float(np.median(width[settled]))
    return float(np.median(width[min(start + hold, until):until + 1]))


def gripper_events(plan: CartesianPlan, cfg: HandActionConfig) -> tuple[bool, list[GripperEvent]]:
    """The plan's gripper events.

    The hand starts closed when the twin's initial finger opening is below half the stroke,
    open otherwise. A command (> 0 open, <= 0 close) that differs from the current state and
    holds for ``cfg.min_hold_steps`` steps within the plan is an event at the waypoint
    where it starts. A closing
    event grasps at the width the twin's fingers held over the closed interval once they had
    closed (see :func:`_held_width`; a ``move`` to 0 when that is within ``epsilon_inner`` of
    closed); an opening event moves to ``open_width``.

    Returns:
        (initially closed, events in order).
    """
    width = plan.gripper_width
    closed = bool(width[0] < 0.5 * HAND_MAX_WIDTH)
    initially_closed = closed
    commands = plan.gripper <= 0.0
    n = plan.num_steps
    changes: list[tuple[int, bool]] = []
    t = 0
    while t < n:
        if commands[t] != closed:
            end = t + cfg.min_hold_steps
            # held long enough inside the plan: a change in the last steps moved nothing yet
            if end <= n and np.all(commands[t:end] == commands[t]):
                closed = bool(commands[t])
                changes.append((t, closed))
        t += 1
    events: list[GripperEvent] = []
    current = float(width[0])
    for i, (wp, close) in enumerate(changes):
        until = changes[i + 1][0] if i + 1 < len(changes) else n
        target = _held_width(width, commands, wp, until, cfg.min_hold_steps) if close else cfg.open_width
        action = _hand_action(close, current, target, cfg)
        events.append(GripperEvent(waypoint=wp, close=close, width=action.width, action=action))
        current = action.width
    return initially_closed, events


# --- tracking ------------------------------------------------------------------------------------
def _check_reach(plan: CartesianPlan) -> None:
    wrist = plan.tcp + np.array([0.0, 0.0, TCP_TO_FLANGE_FRAME])
    dist = np.linalg.norm(wrist - SHOULDER, axis=1)
    bad = np.flatnonzero(dist > MAX_WRIST_REACH + 1e-3)
    if bad.size:
        k = int(bad[0])
        raise TrackingError(
            f"plan waypoint {k}: target {np.round(plan.tcp[k], 4).tolist()} m is outside the FR3's "
            f"reachable workspace with the TCP pointing down (its wrist would be {dist[k]:.3f} m "
            f"from the shoulder, at most {MAX_WRIST_REACH:.3f} m is reachable; "
            f"{bad.size} waypoints are out of reach)",
            waypoint=k,
        )


def _limit_violation(q: Array, lo: Array, hi: Array) -> str | None:
    bad = np.flatnonzero((q < lo - _LIMIT_SLACK) | (q > hi + _LIMIT_SLACK))
    if not bad.size:
        return None
    j = int(bad[0])
    return (f"{ARM_JOINT_NAMES[j]} = {q[j]:.4f} rad leaves the IK's joint range "
            f"[{lo[j]:.4f}, {hi[j]:.4f}] rad")


def _near_limits(q: Array, lo: Array, hi: Array, margin: float = 0.02) -> str:
    near = [f"{ARM_JOINT_NAMES[j]} at {q[j]:.3f} rad (range [{lo[j]:.3f}, {hi[j]:.3f}])"
            for j in range(7) if q[j] - lo[j] < margin or hi[j] - q[j] < margin]
    return ("; at its joint limit: " + ", ".join(near)) if near else ""


_HELD_BACK_SLACK = 2e-3
"""[m] beyond its margin, the arm still counts as held back by the obstacle constraint."""


def _held_back(backend: IKBackend, q: Array, config: IKConfig) -> bool:
    """The obstacle constraint is active at ``q`` (the arm within 2 mm of its margin)."""
    return backend.obstacle_distance(q)[0] <= config.collision_margin + _HELD_BACK_SLACK


def _near_obstacle(backend: IKBackend, q: Array, config: IKConfig) -> str:
    dist, pair = backend.obstacle_distance(q)
    if dist <= config.collision_margin + _HELD_BACK_SLACK:
        return f"; held back by the obstacle constraint ({pair} {dist * 1e3:.1f} mm apart)"
    return ""


def _where(plan_index: float) -> tuple[int, str]:
    i = int(np.floor(plan_index + 1e-9))
    frac = plan_index - i
    if frac < 1e-9:
        return i, f"plan waypoint {i}"
    return i + 1, f"plan waypoint {i + 1} (densified target {frac:.2f} of the way from waypoint {i})"


@dataclass
class _Tracked:
    q: list[Array]
    target: list[Array]
    index: list[float]
    pos_err: list[float]
    rot_err: list[float]
    held: list[bool]

    def append(self, step: IKStep, target: Array, index: float, held: bool) -> None:
        """One tracked target: its solution, the target, its plan index and its errors."""
        self.q.append(step.q)
        self.target.append(target)
        self.index.append(index)
        self.pos_err.append(step.position_error)
        self.rot_err.append(step.orientation_error)
        self.held.append(held)


def _track_segment(
    backend: IKBackend, plan: CartesianPlan, first: int, last: int, rotation: Array,
    config: IKConfig, bounds: tuple[Array, Array],
) -> _Tracked:
    """Track plan waypoints ``first..last`` (the backend stands at waypoint ``first``).

    Each plan segment is densified into targets ``config.densify_step`` apart; a target whose
    solution jumps too far from the previous one gets a target halfway inserted before it
    (down to ``config.min_densify_step``)."""
    tcp = plan.tcp
    lo, hi = bounds
    q_prev = backend.q
    p_prev = tcp[first].copy()
    out = _Tracked([q_prev.copy()], [p_prev.copy()], [float(first)], [], [], [False])
    pos0, rot0 = backend.tcp_pose(q_prev)
    pos_prev = pos0
    out.pos_err.append(float(np.linalg.norm(pos0 - p_prev)))
    out.rot_err.append(orientation_error(rot0, rotation))
    for i in range(first, last):
        a, b = tcp[i], tcp[i + 1]
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / config.densify_step - 1e-9)))
        pending: deque[float] = deque(i + k / n for k in range(1, n + 1))
        idx_prev = float(i)
        while pending:
            idx = pending[0]
            p = a + (b - a) * (idx - i)
            wp, where = _where(idx)
            step, held = _solve_target(backend, p, rotation, config, bounds, wp, where)
            jump, mid_err, too_far = _joint_step(backend, step, q_prev, pos_prev, config)
            if too_far and np.linalg.norm(p - p_prev) > 2 * config.min_densify_step:
                backend.reset(q_prev)
                pending.appendleft(0.5 * (idx + idx_prev))
                continue
            if too_far:
                raise _step_too_far(p, jump, mid_err, config, wp, where)
            violation = _limit_violation(step.q, lo, hi)
            if violation is not None:
                raise TrackingError(f"{where}: {violation}", waypoint=wp)
            out.append(step, p, idx, held)
            q_prev, p_prev, pos_prev, idx_prev = step.q, p, step.position, idx
            pending.popleft()
    return out


def _solve_target(
    backend: IKBackend, p: Array, rotation: Array, config: IKConfig, bounds: tuple[Array, Array],
    wp: int, where: str,
) -> tuple[IKStep, bool]:
    """(the IK step to target ``p``, whether the obstacle constraint held it back within
    ``config.obstacle_tolerance_pos``); a miss beyond the tolerances is a :class:`TrackingError`."""
    lo, hi = bounds
    try:
        step = backend.solve(p, rotation)
    except IKError as exc:
        raise TrackingError(f"{where}: target {np.round(p, 4).tolist()} m: {exc}",
                            waypoint=wp) from exc
    held = False
    if (step.position_error > config.tolerance_pos
            and step.position_error <= config.obstacle_tolerance_pos
            and step.orientation_error <= config.tolerance_rot
            and _held_back(backend, step.q, config)):
        held = True  # clearance wins over tracking; reported per waypoint
    elif step.position_error > config.tolerance_pos or step.orientation_error > config.tolerance_rot:
        raise TrackingError(
            f"{where}: target {np.round(p, 4).tolist()} m missed by "
            f"{step.position_error * 1e3:.2f} mm and "
            f"{np.rad2deg(step.orientation_error):.2f} deg after {step.iterations} "
            f"iterations (tolerance {config.tolerance_pos * 1e3:g} mm, "
            f"{config.tolerance_rot_deg:g} deg){_near_limits(step.q, lo, hi)}"
            f"{_near_obstacle(backend, step.q, config)}",
            waypoint=wp,
        )
    return step, held


def _joint_step(
    backend: IKBackend, step: IKStep, q_prev: Array, pos_prev: Array, config: IKConfig,
) -> tuple[Array, float, bool]:
    """(the joint jump from ``q_prev``, how far the joint-space midpoint's TCP misses the
    straight TCP path [m], whether the jump is too far: over ``max_joint_step`` or
    ``interpolation_tolerance``)."""
    jump = np.abs(step.q - q_prev)
    mid_pos, _ = backend.tcp_pose(0.5 * (step.q + q_prev))
    mid_err = float(np.linalg.norm(mid_pos - 0.5 * (step.position + pos_prev)))
    too_far = float(np.max(jump)) > config.max_joint_step or mid_err > config.interpolation_tolerance
    return jump, mid_err, too_far


def _step_too_far(p: Array, jump: Array, mid_err: float, config: IKConfig, wp: int,
                  where: str) -> TrackingError:
    """The error for a joint step that stays too far even with the densest targets."""
    j = int(np.argmax(jump))
    return TrackingError(
        f"{where}: target {np.round(p, 4).tolist()} m needs a joint step of "
        f"{jump[j]:.3f} rad in {ARM_JOINT_NAMES[j]} (max_joint_step "
        f"{config.max_joint_step} rad; the joint-space midpoint misses the TCP path by "
        f"{mid_err * 1e3:.2f} mm, max {config.interpolation_tolerance * 1e3:g} mm) even "
        f"with targets {config.min_densify_step * 1e3:.2f} mm apart: the arm passes a "
        "singular configuration or flips its wrist",
        waypoint=wp,
    )


def _reach_first_pose(backend: IKBackend, target: Array, rotation: Array, config: IKConfig) -> Array:
    """The configuration at the plan's first pose, with the posture task settled too.

    These iterations are not executed (the start move is a straight joint-space move to their
    result), so they run without the obstacle constraint, and they go on until the null space has
    settled: otherwise the first follow segment would spend its first waypoints swinging joints
    1, 3, 5 and 7 towards the posture at up to 3 rad/s while the TCP barely moves, which the plan's
    timing cannot carry.
    """
    q_prev = backend.q
    for _ in range(_START_ROUNDS):
        try:
            step = backend.solve(target, rotation, avoid_obstacles=False,
                                 min_iterations=config.max_iterations)
        except IKError as exc:
            raise TrackingError(f"plan waypoint 0: target {np.round(target, 4).tolist()} m: {exc}",
                                waypoint=0) from exc
        settled = float(np.max(np.abs(step.q - q_prev))) < _POSTURE_SETTLED
        q_prev = step.q
        if settled:  # converged, null space too
            break
    if step.position_error > config.tolerance_pos or step.orientation_error > config.tolerance_rot:
        lo, hi = config.joint_bounds()
        raise TrackingError(
            f"plan waypoint 0: the first pose, target {np.round(target, 4).tolist()} m, cannot be "
            f"reached from the start configuration: missed by {step.position_error * 1e3:.2f} mm "
            f"and {np.rad2deg(step.orientation_error):.2f} deg{_near_limits(step.q, lo, hi)}",
            waypoint=0,
        )
    dist, pair = backend.obstacle_distance(step.q)
    if dist < config.collision_margin:
        raise TrackingError(
            f"plan waypoint 0: at the first pose, target {np.round(target, 4).tolist()} m, the arm "
            f"is {dist * 1e3:.1f} mm from an obstacle ({pair}; minimum "
            f"{config.collision_margin * 1e3:g} mm)",
            waypoint=0,
        )
    return step.q


def _start_move(backend: IKBackend, start_q: Array, q_first: Array) -> Array:
    """Waypoints of the straight joint-space move, checked against the obstacles (no contact)."""
    n = max(2, int(np.ceil(np.max(np.abs(q_first - start_q)) / _LINE_STEP)) + 1)
    line = np.linspace(start_q, q_first, n)
    for k, q in enumerate(line):
        dist, pair = backend.obstacle_distance(q)
        if dist < 0.0:
            raise IKError(
                f"the start move from start_q to the plan's first pose hits an obstacle ({pair}, "
                f"{-dist * 1e3:.1f} mm deep) at {k / (n - 1):.0%} of the way; start from another "
                "configuration"
            )
    return np.asarray(line)


def _check_start_q(start_q: Array | Sequence[float] | None) -> Array:
    q = HOME_Q.copy() if start_q is None else np.asarray(start_q, dtype=np.float64)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise ConfigError(f"start_q must be 7 finite joint angles [rad], got {np.asarray(start_q).tolist()}")
    bad = np.flatnonzero((q < FR3_LIMITS.q_min) | (q > FR3_LIMITS.q_max))
    if bad.size:
        j = int(bad[0])
        raise ConfigError(
            f"start_q: {ARM_JOINT_NAMES[j]} = {q[j]:.4f} rad lies outside the FR3's range "
            f"[{FR3_LIMITS.q_min[j]:.4f}, {FR3_LIMITS.q_max[j]:.4f}] rad"
        )
    return q


def _path_segments(plan: CartesianPlan, move: Array, tracked: list[_Tracked]) -> list[PathSegment]:
    """The ``"move"`` from the start to the plan's first pose, then one ``"follow"`` per stretch."""
    nan3 = np.full(3, np.nan)
    move_target = np.vstack([np.repeat(nan3[None, :], move.shape[0] - 1, axis=0), plan.tcp[0]])
    segments = [PathSegment(q=move, kind="move", tcp_target=move_target,
                            plan_index=np.zeros(move.shape[0]))]
    for tr in tracked:
        segments.append(PathSegment(q=np.asarray(tr.q), kind="follow", tcp_target=np.asarray(tr.target),
                                    plan_index=np.asarray(tr.index)))
    return segments


def _gripper_actions(plan: CartesianPlan, config: IKConfig, initially_closed: bool,
                     events: list[GripperEvent]) -> list[GripperAction]:
    """Action 0 puts the hand in the plan's starting state; one more per event after waypoint 0."""
    first_event = events[0] if events and events[0].waypoint == 0 else None
    if first_event is not None:
        initial_action = first_event.action
    else:
        w0 = float(plan.gripper_width[0])
        width = w0 if initially_closed else config.gripper.open_width
        initial_action = _hand_action(initially_closed, w0, width, config.gripper)
    actions = [initial_action] + [e.action for e in events if e.waypoint > 0]
    if plan.num_steps == 0:
        actions = []
    return actions


def _tracking_report(plan: CartesianPlan, config: IKConfig, backend: IKBackend, q_first: Array,
                     tracked: list[_Tracked]) -> TrackingReport:
    """The report per plan waypoint (each appears once as a target; cut waypoints twice)."""
    q_all = np.concatenate([np.asarray(tr.q) for tr in tracked]) if tracked else q_first[None, :]
    idx_all = np.concatenate([np.asarray(tr.index) for tr in tracked]) if tracked else np.zeros(1)
    pe_all = np.concatenate([np.asarray(tr.pos_err) for tr in tracked]) if tracked else np.zeros(1)
    re_all = np.concatenate([np.asarray(tr.rot_err) for tr in tracked]) if tracked else np.zeros(1)
    held_all = (np.concatenate([np.asarray(tr.held, dtype=bool) for tr in tracked]) if tracked
                else np.zeros(1, dtype=bool))
    exact = np.abs(idx_all - np.round(idx_all)) < 1e-9
    order = np.round(idx_all[exact]).astype(int)
    _, first_occ = np.unique(order, return_index=True)
    sel = np.flatnonzero(exact)[first_occ]
    reached = np.array([backend.tcp_pose(q)[0] for q in q_all[sel]])
    min_dist, min_pair = float("inf"), ""
    for q in q_all[sel]:
        dist, pair = backend.obstacle_distance(q)
        if dist < min_dist:
            min_dist, min_pair = dist, pair
    violations: list[str] = []
    if min_dist < 0.0:
        violations.append(f"arm penetrates an obstacle ({min_pair}) by {-min_dist * 1e3:.1f} mm")
    report = TrackingReport(
        plan_index=idx_all[sel], target=plan.tcp[order[first_occ]], reached=reached,
        position_error=pe_all[sel], orientation_error=re_all[sel],
        tolerance_pos=config.tolerance_pos, tolerance_rot=config.tolerance_rot,
        max_densified_position_error=float(np.max(pe_all)),
        max_densified_orientation_error=float(np.max(re_all)),
        min_obstacle_distance=min_dist, held_back=held_all[sel],
        obstacle_tolerance_pos=config.obstacle_tolerance_pos, violations=tuple(violations),
    )
    return report


def plan_to_joint_path(
    plan: CartesianPlan,
    config: IKConfig | None = None,
    start_q: Array | Sequence[float] | None = None,
    obstacles: Sequence[BoxObstacle] | None = None,
    backend: IKBackend | None = None,
) -> JointPath:
    """Convert a plan into a continuous joint path cut at its gripper events.

    Args:
        plan: the Cartesian plan (TCP positions in the FR3 base frame).
        config: IK settings (default ``IKConfig()``).
        start_q: (7,) [rad] where the robot stands (default: the ``home`` keyframe, HOME_Q).
        obstacles: boxes to keep the arm away from (default: a table whose top is at z = 0;
            pass ``()`` for none).
        backend: a ready backend (default: built from ``config.backend`` and ``obstacles``).

    Returns:
        The joint path: segment 0 is the ``"move"`` from ``start_q`` to the plan's first pose,
        then one ``"follow"`` segment per stretch between gripper events; gripper action i runs
        after segment i (the first one puts the hand in the plan's starting state). Metadata:
        ``plan_sha256``, ``task``, ``ik`` (backend, config, start_q, obstacles, events, tracking
        report, wall time).

    Raises:
        TrackingError: (an :class:`~franka_icem.errors.IKError`) naming the plan waypoint, its
            target and the error, when a waypoint is out of reach, missed by more than the
            tolerance, would leave the joint limits or needs a joint jump.
        IKError: when the start move would hit an obstacle.
        ConfigError: on a bad ``start_q``.
    """
    wall = time.perf_counter()
    config = config or IKConfig()
    obstacles = default_obstacles() if obstacles is None else tuple(obstacles)
    q_start = _check_start_q(start_q)
    _check_reach(plan)
    rotation = config.target_rotation()
    bounds = config.joint_bounds()
    if backend is None:
        backend = make_backend(config, obstacles)
    initially_closed, events = gripper_events(plan, config.gripper)

    backend.reset(q_start)
    q_first = _reach_first_pose(backend, plan.tcp[0], rotation, config)
    violation = _limit_violation(q_first, *bounds)
    if violation is not None:
        raise TrackingError(f"plan waypoint 0: {violation}", waypoint=0)
    move = _start_move(backend, q_start, q_first)
    backend.reset(q_first)

    cuts = [e.waypoint for e in events if e.waypoint > 0]
    bounds_idx = [0, *cuts, plan.num_steps]
    tracked: list[_Tracked] = []
    for first, last in itertools.pairwise(bounds_idx):
        if last > first:
            tracked.append(_track_segment(backend, plan, first, last, rotation, config, bounds))

    segments = _path_segments(plan, move, tracked)
    actions = _gripper_actions(plan, config, initially_closed, events)
    report = _tracking_report(plan, config, backend, q_first, tracked)
    held_sel = report.held_back
    if held_sel is not None and np.any(held_sel):
        logger.info("the obstacle constraint held the TCP back at %d waypoint(s), by at most %.1f mm",
                    int(np.sum(held_sel)), 1e3 * float(np.max(report.position_error[held_sel])))
    if not report.passed:
        raise TrackingError("the joint path does not follow the plan: " + "; ".join(report.violations),
                            report=report)
    metadata: dict[str, Any] = {
        "plan_sha256": plan.sha256(),
        "task": plan.task,
        "ik": {
            "backend": backend.name,
            "config": config.to_dict(),
            "start_q": q_start.tolist(),
            "obstacles": [o.to_dict() for o in obstacles],
            "events": [e.record().to_dict() for e in events],
            "tracking": report.to_dict(),
            "wall_time_s": time.perf_counter() - wall,
        },
    }
    logger.info("IK (%s): %d waypoints, %d segments, max error %.2f mm / %.3f deg in %.2f s",
                backend.name, plan.tcp.shape[0], len(segments), report.max_position_error * 1e3,
                np.rad2deg(report.max_orientation_error), metadata["ik"]["wall_time_s"])
    return JointPath(segments=tuple(segments), gripper_actions=tuple(actions),
                     initial_gripper_width=float(np.clip(plan.gripper_width[0], 0.0, HAND_MAX_WIDTH)),
                     metadata=metadata, plan_dt=float(plan.dt))
