"""The replay's judge checks: each takes the :class:`ReplayContext` and returns a :class:`Judgement`.

They are shaped like the validator's checks (``franka_icem.validation.*_checks``: one function per
question over a shared context), and :data:`REPLAY_CHECKS` lists them in the order their reasons
and warnings appear in the report. A new criterion (robustness trials, a contact rule) is one more
function in that list. Where the question is the validator's (a value leaving its bounds), the
check uses the validator's own :func:`~franka_icem.validation.report.exceedances`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.replay.config import ReplayConfig
from franka_icem.replay.contacts import GraspWindow, classify_contacts
from franka_icem.replay.fr3_scene import FR3Scene
from franka_icem.replay.simulation import WIDTH_CHANGE, ReplaySimulation, closes
from franka_icem.tasks import Episode, StateBatch
from franka_icem.validation.report import Violation, exceedances

__all__ = [
    "REPLAY_CHECKS",
    "Judgement",
    "ReplayCheck",
    "ReplayContext",
    "follow_segments",
    "grasp_windows",
    "judge_contacts",
    "judge_gripper",
    "judge_joint_limits",
    "judge_plan_path",
    "judge_task",
    "judge_torques",
    "judge_tracking",
    "path_distances",
]

Array = NDArray[np.float64]

_MAX_REASON_CONTACTS = 5
"""Unplanned contact events spelled out in ``reasons`` (all are in ``unplanned_contacts``)."""


@dataclass(frozen=True)
class Judgement:
    """What one check found.

    Attributes:
        reasons: failures (the replay fails if any check gives one).
        warnings: findings that do not fail it.
        fields: measurements for the :class:`~franka_icem.replay.report.ReplayReport`, by field name.
    """

    reasons: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    fields: dict[str, Any] = field(default_factory=dict)


@dataclass
class ReplayContext:
    """What every check reads: the simulation, what was replayed, and derived series (built once)."""

    sim: ReplaySimulation
    traj: JointTrajectory
    plan: CartesianPlan
    scene: FR3Scene
    episode: Episode
    config: ReplayConfig

    @cached_property
    def tcp_ref(self) -> Array:
        """(N, 3) [m] the TCP of the commanded joints."""
        return np.asarray(self.scene.tcp_of(self.sim.q_ref))

    @cached_property
    def follow_segments(self) -> tuple[list[bool], str | None]:
        """Which segments follow the plan, and a note when that was guessed."""
        return follow_segments(self.traj, self.scene, self.plan, self.config.plan_tolerance)

    @cached_property
    def follow(self) -> NDArray[np.bool_]:
        """(N,) True on rows of segments that follow the plan."""
        n = self.sim.num_rows
        follow_seg, _ = self.follow_segments
        follow = np.zeros(n, dtype=bool)
        for s, (a, b) in enumerate(self.sim.segment_rows):
            if follow_seg[s] and a < n:
                follow[a:min(b + 1, n)] = True
        return follow


ReplayCheck = Callable[[ReplayContext], Judgement]
"""A judge check: the context in, what it found out."""


def follow_segments(traj: JointTrajectory, scene: FR3Scene, plan: CartesianPlan,
                    tolerance: float) -> tuple[list[bool], str | None]:
    """Which segments follow the plan's TCP path (the others are joint moves, e.g. from the start).

    Taken from the segments' ``kind`` when every segment has one (retimed here, or read from a
    file whose metadata records it); otherwise segment 0 counts as a move when its first sample's
    TCP is farther than ``tolerance`` from the plan's first waypoint, and every other segment
    follows.

    Returns:
        (per segment, a note when the heuristic was used).
    """
    n = len(traj.segments)
    kinds = [seg.kind for seg in traj.segments]
    if all(k is not None for k in kinds):
        return [k == "follow" for k in kinds], None
    start = scene.tcp_of(traj.segments[0].q[0])[0]
    first_is_move = bool(np.linalg.norm(start - plan.tcp[0]) > tolerance) and n > 1
    return [not (i == 0 and first_is_move) for i in range(n)], (
        "the trajectory does not say which segments follow the plan; "
        + ("segment 0 is taken as the move to the plan's start" if first_is_move else
           "all segments are compared with the plan"))


def path_distances(points: Array, path: Array, chunk: int = 2048) -> Array:
    """Distance of each point from a polyline.

    Args:
        points: (N, 3) [m].
        path: (M, 3) [m] polyline vertices (M >= 1).

    Returns:
        (N,) [m].
    """
    points = np.asarray(points, dtype=np.float64)
    path = np.asarray(path, dtype=np.float64)
    if path.shape[0] == 1:
        return np.asarray(np.linalg.norm(points - path[0], axis=1))
    a, b = path[:-1], path[1:]
    ab = b - a
    len2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    out = np.empty(points.shape[0])
    for s in range(0, points.shape[0], chunk):
        p = points[s:s + chunk, None, :]
        t = np.clip(np.einsum("nmj,mj->nm", p - a[None], ab) / len2, 0.0, 1.0)
        closest = a[None] + t[..., None] * ab[None]
        out[s:s + chunk] = np.min(np.linalg.norm(p - closest, axis=-1), axis=1)
    return out


def grasp_windows(traj: JointTrajectory, action_rows: tuple[tuple[int, int], ...],
                  seg_rows: list[tuple[int, int]], targets: list[int | None] | tuple[int | None, ...],
                  n_rows: int, widths_before: list[float] | tuple[float, ...]) -> list[GraspWindow]:
    """Where the fingers may touch the object of each grasp: from the end of the previous grasp's
    window (the trajectory's start for the first) to the retreat after the next opening.

    So the fingers may touch the object they go on to grasp on their way to it (a pad that brushes
    or rests on the block before the hand opens and closes around it), and the object they let go
    until they have retreated from it; any other object, and this one at any other time, is an
    unplanned contact. (The window used to start with the approach segment right before the
    closing action; a pad brushing the block the segment before, stack seed 4 at 1.1 N and
    shelf1 seed 0 at 2.2 N, counted as unplanned although it is the block being grasped.)

    Rows are simulation steps; a contact recorded at step ``k`` is the state after row ``k - 1``,
    so a window that covers rows ``a .. b`` spans steps ``a .. b + 1``.
    """
    windows: list[GraspWindow] = []
    actions = traj.gripper_actions
    previous_end = 0
    for i, target in enumerate(targets):
        if target is None:
            continue
        approach = seg_rows[i][0] if i < len(seg_rows) else action_rows[i][0]
        start_row = min(previous_end, approach)
        end_row = n_rows
        for j in range(i + 1, len(actions)):
            if actions[j].kind == "move" and actions[j].width > widths_before[j] + WIDTH_CHANGE:
                end_row = seg_rows[j + 1][1] + 1 if j + 1 < len(seg_rows) else n_rows
                break
            if closes(actions[j], widths_before[j]):
                end_row = action_rows[j][0] + 1
                break
        windows.append(GraspWindow(object_index=target, t_start=start_row * SAMPLE_PERIOD,
                                   t_end=end_row * SAMPLE_PERIOD, action_index=i))
        previous_end = end_row
    return windows


def judge_task(ctx: ReplayContext) -> Judgement:
    """The task's own success test on the final state."""
    sim, scene, episode = ctx.sim, ctx.scene, ctx.episode
    n, t = sim.num_rows, sim.t
    n_obj = scene.cfg.n_objects
    reasons: list[str] = []
    warnings: list[str] = []
    tcp_vel = np.gradient(sim.tcp, SAMPLE_PERIOD, axis=0) if n > 1 else np.zeros_like(sim.tcp)
    states = StateBatch(tcp=sim.tcp, finger_width=sim.finger_width, objects_pos=sim.objects_pos,
                        objects_quat=sim.objects_quat, objects_linvel=sim.objects_linvel, tcp_vel=tcp_vel)
    ok = np.asarray(scene.task.success(states, episode), dtype=bool)
    success = bool(ok[-1])
    first = int(np.argmax(ok)) if np.any(ok) else None
    threshold = float(scene.task.success_config.threshold)
    if n_obj:
        errors = np.linalg.norm(sim.objects_pos[-1] - episode.goals[:n_obj], axis=-1)
    else:
        errors = np.linalg.norm(sim.tcp[-1:] - episode.goals[:1], axis=-1)
    if not success:
        what = ", ".join(
            (f"object{j}" if n_obj else "TCP") + f" ends {1e3 * e:.1f} mm from its goal"
            for j, e in enumerate(errors))
        extra = "" if not np.all(errors <= threshold) else " (within the distance, but the task's other " \
                                                          "conditions, e.g. at rest and released, fail)"
        reasons.append(f"task not solved: {what} (threshold {1e3 * threshold:.0f} mm){extra}")
        if first is not None:
            warnings.append(f"the task's success test held at t = {t[first]:.3f} s but not at the end")
    return Judgement(tuple(reasons), tuple(warnings), {
        "success": success, "first_success_time": None if first is None else float(t[first]),
        "object_errors": errors,
        "object_final": sim.objects_pos[-1].copy() if n_obj else np.zeros((0, 3)),
        "success_threshold": threshold})


def judge_tracking(ctx: ReplayContext) -> Judgement:
    """The simulated joints and TCP against the commanded ones."""
    sim, config, t = ctx.sim, ctx.config, ctx.sim.t
    reasons: list[str] = []
    err_q = np.abs(sim.q - sim.q_ref)
    joint_max = err_q.max(axis=0)
    joint_rms = np.sqrt(np.mean(err_q**2, axis=0))
    j = int(np.argmax(joint_max / max(config.joint_tracking_tolerance, 1e-12)))
    if joint_max[j] > config.joint_tracking_tolerance:
        row = int(np.argmax(err_q[:, j]))
        reasons.append(f"joint tracking: {ARM_JOINT_NAMES[j]} is {1e3 * joint_max[j]:.2f} mrad off its "
                       f"command at t = {t[row]:.3f} s (tolerance "
                       f"{1e3 * config.joint_tracking_tolerance:.1f} mrad)")
    err_tcp = np.linalg.norm(sim.tcp - ctx.tcp_ref, axis=1)
    tcp_max = float(err_tcp.max())
    if tcp_max > config.tcp_tracking_tolerance:
        row = int(np.argmax(err_tcp))
        reasons.append(f"TCP tracking: the TCP is {1e3 * tcp_max:.2f} mm off the commanded TCP at t = "
                       f"{t[row]:.3f} s (tolerance {1e3 * config.tcp_tracking_tolerance:.1f} mm)")
    return Judgement(tuple(reasons), (), {
        "joint_tracking_max": joint_max, "joint_tracking_rms": joint_rms, "tcp_tracking_max": tcp_max,
        "tcp_tracking_rms": float(np.sqrt(np.mean(err_tcp**2)))})


def judge_plan_path(ctx: ReplayContext) -> Judgement:
    """The simulated TCP against the plan's path on the rows that follow it (warnings only)."""
    config, plan = ctx.config, ctx.plan
    warnings: list[str] = []
    _, note = ctx.follow_segments
    if note:
        warnings.append(note)
    follow = ctx.follow
    plan_dev = plan_cov = float("nan")
    if np.any(follow):
        dev = path_distances(ctx.sim.tcp[follow], plan.tcp)
        plan_dev = float(dev.max())
        path = ctx.sim.tcp[follow]
        cov = np.array([np.min(np.linalg.norm(path - p, axis=1)) for p in plan.tcp])
        plan_cov = float(cov.max())
        if max(plan_dev, plan_cov) > config.plan_tolerance:
            warnings.append(f"the TCP leaves the plan's path by up to {1e3 * plan_dev:.1f} mm and misses a "
                            f"plan waypoint by up to {1e3 * plan_cov:.1f} mm (tolerance "
                            f"{1e3 * config.plan_tolerance:.1f} mm)")
    return Judgement((), tuple(warnings), {"plan_deviation_max": plan_dev, "plan_coverage_max": plan_cov})


def _first_per_joint(violations: list[Violation]) -> dict[str, Violation]:
    """The first violation of each joint (``exceedances`` lists them joint by joint, in time)."""
    first: dict[str, Violation] = {}
    for v in violations:
        if v.joint is not None and v.joint not in first:
            first[v.joint] = v
    return first


def judge_torques(ctx: ReplayContext) -> Judgement:
    """Saturated joint torques: ``|tau|`` reaching ``torque_saturation * tau_max``."""
    sim, scene = ctx.sim, ctx.scene
    rows = np.arange(sim.num_rows, dtype=np.int64)
    abs_tau = np.abs(sim.tau)
    peak_tau = abs_tau.max(axis=0)
    # "reaches" the bound: |tau| >= bound is |tau| > the next float below it
    bound = np.nextafter(ctx.config.torque_saturation * scene.tau_max, -np.inf)
    found = exceedances("torque", abs_tau, None, bound, sim.t, rows, ARM_JOINT_NAMES, rel_slack=0.0)
    reasons = tuple(
        f"torque saturated: {name} reaches {peak_tau[jj]:.1f} Nm "
        f"({peak_tau[jj] / scene.tau_max[jj]:.0%} of {scene.tau_max[jj]:.0f} Nm), first at t = "
        f"{sim.t[v.sample]:.3f} s"
        for name, v in _first_per_joint(found).items()
        for jj in (ARM_JOINT_NAMES.index(name),))
    return Judgement(reasons, (), {"peak_torque": peak_tau, "tau_max": np.array(scene.tau_max)})


def judge_joint_limits(ctx: ReplayContext) -> Judgement:
    """Simulated joints beyond their range (less ``joint_limit_margin``)."""
    sim, scene = ctx.sim, ctx.scene
    margin = ctx.config.joint_limit_margin
    rows = np.arange(sim.num_rows, dtype=np.int64)
    found = exceedances("joint_limit", sim.q, scene.q_min + margin, scene.q_max - margin, sim.t, rows,
                        ARM_JOINT_NAMES, rel_slack=0.0)
    reasons = []
    for name, v in _first_per_joint(found).items():
        jj, row = ARM_JOINT_NAMES.index(name), v.sample
        reasons.append(f"joint limit: {name} = {sim.q[row, jj]:.4f} rad at t = {sim.t[row]:.3f} s "
                       f"reaches its range [{scene.q_min[jj]:.4f}, {scene.q_max[jj]:.4f}] rad"
                       + (f" less {margin:g} rad" if margin else ""))
    return Judgement(tuple(reasons))


def judge_gripper(ctx: ReplayContext) -> Judgement:
    """Failed grasps (errors) and hand calls that had not finished when their hold ended."""
    reasons: list[str] = []
    warnings: list[str] = []
    for o in ctx.sim.outcomes:
        if o.grasped is False:
            ga = o.action
            lo, hi = 1e3 * (ga.width - ga.epsilon_inner), 1e3 * (ga.width + ga.epsilon_outer)
            reasons.append(f"grasp failed: action {o.index} (grasp {1e3 * ga.width:.1f} mm, "
                           f"{ga.force:.0f} N) ends at {1e3 * o.final_width:.1f} mm, outside "
                           f"({lo:.1f}, {hi:.1f}) mm")
        if not o.settled:
            warnings.append(f"gripper action {o.index} ({o.action.kind}) had not finished when its "
                            f"{o.action.duration:.2f} s hold ended")
    return Judgement(tuple(reasons), tuple(warnings), {
        "gripper": ctx.sim.outcomes, "peak_gripper_force": float(np.abs(ctx.sim.gripper_force).max())})


def judge_contacts(ctx: ReplayContext) -> Judgement:
    """Unplanned robot contacts (:mod:`franka_icem.contact_rules`, outside the grasp windows)."""
    sim, config = ctx.sim, ctx.config
    n = sim.num_rows
    windows = grasp_windows(ctx.traj, sim.action_rows, sim.segment_rows, sim.targets, n, sim.widths_before)
    step_times: Array = np.arange(n + 1, dtype=np.float64) * SAMPLE_PERIOD
    events, _ = classify_contacts(sim.contacts, step_times, windows, ctx.scene.task.name, config)
    reasons = [f"unplanned contact ({e.kind}): {e.describe()}" for e in events[:_MAX_REASON_CONTACTS]]
    if len(events) > _MAX_REASON_CONTACTS:
        reasons.append(f"unplanned contact: {len(events) - _MAX_REASON_CONTACTS} more event(s)")
    return Judgement(tuple(reasons), (), {
        "unplanned_contacts": tuple(events[:config.max_contact_events]),
        "num_unplanned_contacts": len(events), "grasp_windows": tuple(windows)})


REPLAY_CHECKS: tuple[ReplayCheck, ...] = (
    judge_task,
    judge_tracking,
    judge_plan_path,
    judge_torques,
    judge_joint_limits,
    judge_gripper,
    judge_contacts,
)
"""The judge checks in report order."""
