"""replay_trajectory: play a 1 kHz JointTrajectory on the FR3 in the FR3 scene of its twin.

The trajectory is laid on the same 1 kHz timeline the exporters write
(:func:`franka_icem.trajectory_io.timeline_from_trajectory`: during each gripper action the arm
holds the last sample of the segment before it). Row ``k`` is commanded during simulation step
``k`` (one 1 ms MuJoCo step per row) through the arm's position servos as
``ctrl = q_ref + (kv + damping) / kp * dq_ref`` (velocity feed-forward, so the servo does not lag;
see docs/replay.md). At the first hold row of gripper action ``i`` the simulated Franka Hand starts
that call (:class:`~franka_icem.replay.hand.HandModel`). After the last row the arm holds still for
``ReplayConfig.settle_time`` and the task's own success test is applied to the final state.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan, check_same_plan
from franka_icem.errors import ConfigError
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.replay.config import ReplayConfig
from franka_icem.replay.contacts import ContactRecorder, GraspWindow, classify_contacts
from franka_icem.replay.fr3_scene import FR3Scene, episode_from_dict
from franka_icem.replay.hand import HandModel
from franka_icem.replay.report import GripperOutcome, ReplayRecording, ReplayReport
from franka_icem.scene.config import TwinConfig
from franka_icem.tasks import Episode, StateBatch
from franka_icem.timing.retime import timing_summary
from franka_icem.trajectory_io.timeline import HOLD, estimate_derivatives, timeline_from_trajectory

__all__ = ["episode_from_plan", "follow_segments", "path_distances", "replay_file", "replay_trajectory"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_WIDTH_CHANGE = 1e-3
"""[m] a move that changes the commanded opening by more than this opens or closes the hand."""
_SETTLED_SPEED = 1e-3
"""[m/s] finger speed below which a gripper action counts as finished."""
_SQUEEZE_FRACTION = 0.95
"""A grasp has finished once the width servo pushes with this fraction of the grasp force."""
_MAX_REASON_CONTACTS = 5
"""Unplanned contact events spelled out in ``reasons`` (all are in ``unplanned_contacts``)."""


def episode_from_plan(plan: CartesianPlan) -> Episode:
    """The episode a plan was made in (``plan.metadata["episode"]``).

    Raises:
        ConfigError: when the plan does not record its episode.
    """
    data = plan.metadata.get("episode")
    if data is None:
        raise ConfigError("the plan's metadata has no 'episode' (object starts and goals); replay needs "
                          "a plan written by 'franka-icem plan'")
    return episode_from_dict(data)


def follow_segments(traj: JointTrajectory, scene: FR3Scene, plan: CartesianPlan,
                    tolerance: float) -> tuple[list[bool], str | None]:
    """Which segments follow the plan's TCP path (the others are joint moves, e.g. from the start).

    Taken from the retiming metadata (``metadata["retime"]["segments"][i]["kind"]``) when present;
    otherwise segment 0 counts as a move when its first sample's TCP is farther than ``tolerance``
    from the plan's first waypoint, and every other segment follows.

    Returns:
        (per segment, a note when the heuristic was used).
    """
    n = len(traj.segments)
    retime = traj.metadata.get("retime")
    timing = retime.get("segments") if isinstance(retime, dict) else None
    if (isinstance(timing, list) and len(timing) == n
            and all(isinstance(s, dict) and "kind" in s for s in timing)):
        return [s["kind"] == "follow" for s in timing], None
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


def _check_inputs(traj: JointTrajectory, plan: CartesianPlan, twin: TwinConfig, episode: Episode) -> None:
    if plan.task != twin.task:
        raise ConfigError(f"the plan is for task {plan.task!r} but the twin describes {twin.task!r}")
    if episode.task != twin.task:
        raise ConfigError(f"the plan's episode is for task {episode.task!r} but the twin describes "
                          f"{twin.task!r}")
    check_same_plan(traj.metadata.get("plan_sha256"), plan, "this plan")


def _grasp_windows(traj: JointTrajectory, action_rows: tuple[tuple[int, int], ...],
                   seg_rows: list[tuple[int, int]], targets: list[int | None], n_rows: int,
                   widths_before: list[float]) -> list[GraspWindow]:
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
            if actions[j].kind == "move" and actions[j].width > widths_before[j] + _WIDTH_CHANGE:
                end_row = seg_rows[j + 1][1] + 1 if j + 1 < len(seg_rows) else n_rows
                break
            if _closes(actions[j], widths_before[j]):
                end_row = action_rows[j][0] + 1
                break
        windows.append(GraspWindow(object_index=target, t_start=start_row * SAMPLE_PERIOD,
                                   t_end=end_row * SAMPLE_PERIOD, action_index=i))
        previous_end = end_row
    return windows


def _closes(action: Any, width_before: float) -> bool:
    return bool(action.kind == "grasp" or action.width < width_before - _WIDTH_CHANGE)


def replay_trajectory(
    traj: JointTrajectory,
    plan: CartesianPlan,
    twin: TwinConfig,
    config: ReplayConfig | None = None,
    *,
    episode: Episode | None = None,
    scene: FR3Scene | None = None,
    source: dict[str, Any] | None = None,
) -> ReplayReport:
    """Play ``traj`` on the FR3 in the FR3 scene of ``twin`` and judge the outcome.

    Args:
        traj: the 1 kHz trajectory (from any exported format).
        plan: the plan it was made from: task, episode (object starts, goals) and TCP path.
        twin: the twin description the plan was made in (the FR3 scene is built from it).
        config: replay settings (default ``ReplayConfig()``).
        episode: the episode to replay in (default: the plan's ``metadata["episode"]``).
        scene: a ready :class:`FR3Scene` of ``twin`` (built when None; reuse it across replays).
        source: provenance stored in the report (file paths, hashes).

    Returns:
        The report; ``report.passed`` only when the task's success test holds at the end and
        nothing unsafe happened.

    Raises:
        ConfigError: when plan, twin, episode and trajectory do not belong together, or the start
            configuration is outside the joint ranges.
    """
    wall = time.perf_counter()
    config = config or ReplayConfig()
    episode = episode or episode_from_plan(plan)
    _check_inputs(traj, plan, twin, episode)
    scene = scene or FR3Scene(twin)
    if scene.cfg != twin:
        raise ConfigError("the FR3 scene passed was built from another twin description")
    m = scene.model
    data = scene.new_data()
    scene.reset(data, traj.start_q, traj.initial_gripper_width, episode)

    tl = timeline_from_trajectory(traj)
    dq_tl, ddq_tl = tl.dq, tl.ddq
    if dq_tl is None or ddq_tl is None:
        dq_tl, ddq_tl = estimate_derivatives(tl.q, tl.segment)
    n_rows = tl.num_rows
    n_settle = round(config.settle_time / SAMPLE_PERIOD)
    n = n_rows + n_settle
    q_ref = np.vstack([tl.q, np.repeat(tl.q[-1:], n_settle, axis=0)])
    dq_ref = np.vstack([dq_tl, np.zeros((n_settle, 7))])
    ddq_ref = np.vstack([ddq_tl, np.zeros((n_settle, 7))])
    segment = np.concatenate([tl.segment, np.full(n_settle, HOLD, dtype=np.int64)])
    ff = scene.velocity_feedforward if config.feedforward == "velocity" else np.zeros(7)
    ctrl_ref = q_ref + ff * dq_ref
    seg_rows = tl.segment_rows()
    action_start = {first: i for i, (first, _) in enumerate(tl.action_rows)}
    action_end = {last: i for i, (_, last) in enumerate(tl.action_rows)}

    nq = m.nq
    n_obj = scene.cfg.n_objects
    rec_q = np.empty((n, 7))
    rec_dq = np.empty((n, 7))
    rec_tau = np.empty((n, 7))
    rec_tcp = np.empty((n, 3))
    rec_width = np.empty(n)
    rec_grip = np.empty(n)
    rec_obj = np.empty((n, n_obj, 3))
    rec_quat = np.empty((n, n_obj, 4))
    rec_linvel = np.empty((n, n_obj, 3))
    rec_qpos = np.empty((n, nq)) if config.record_qpos else np.empty((n, 0))
    contacts = ContactRecorder(scene)
    hand = HandModel(scene, m, data, config.hand_force, ramp=config.gripper_ramp)
    outcomes: list[GripperOutcome] = []
    targets: list[int | None] = []
    widths_before: list[float] = []
    action_t0: dict[int, float] = {}
    reasons: list[str] = []
    warnings: list[str] = []
    arm_q, arm_v, arm_c = scene.arm_qpos_idx, scene.arm_dof_idx, scene.arm_ctrl_idx
    obj_p, obj_v = scene.object_qpos_idx, scene.object_dof_idx
    finger_q, g_ctrl, tcp_site = scene.finger_qpos_idx, scene.gripper_ctrl_idx, scene.tcp_site
    blocked = False
    last_width = traj.initial_gripper_width
    steps_done = n
    try:
        for k in range(n):
            qpos = data.qpos
            rec_q[k] = qpos[arm_q]
            rec_dq[k] = data.qvel[arm_v]
            rec_tcp[k] = data.site_xpos[tcp_site]
            rec_width[k] = qpos[finger_q[0]] + qpos[finger_q[1]]
            if n_obj:
                rec_obj[k] = qpos[obj_p[:, :3]]
                rec_quat[k] = qpos[obj_p[:, 3:]]
                rec_linvel[k] = data.qvel[obj_v[:, :3]]
            if config.record_qpos:
                rec_qpos[k] = qpos
            i = action_start.get(k)
            if i is not None:
                act = traj.gripper_actions[i]
                widths_before.append(last_width)
                last_width = act.width
                targets.append(_grasp_target(scene, data, config.grasp_target_radius)
                               if _closes(act, widths_before[-1]) else None)
                hand.start(act)
                action_t0[i] = k * SAMPLE_PERIOD
            hand.step(blocked)
            data.ctrl[arm_c] = ctrl_ref[k]
            mujoco.mj_step(m, data)
            rec_tau[k] = data.qfrc_actuator[arm_v]
            rec_grip[k] = data.actuator_force[g_ctrl]
            blocked = contacts.record(m, data, k + 1)
            if not np.all(np.isfinite(data.qpos)) or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
                reasons.append(f"simulation: unstable at t = {(k + 1) * SAMPLE_PERIOD:.3f} s (MuJoCo "
                               "reports bad accelerations); the replay stopped")
                steps_done = k + 1
                break
            i = action_end.get(k)
            if i is not None:
                outcomes.append(_outcome(i, traj, data, scene, hand, action_t0[i], (k + 1) * SAMPLE_PERIOD,
                                         targets[i]))
    finally:
        hand.restore()
    if steps_done < n:  # keep what was simulated
        sl = slice(0, steps_done)
        rec_q, rec_dq, rec_tau, rec_tcp, rec_width, rec_grip = (a[sl] for a in (
            rec_q, rec_dq, rec_tau, rec_tcp, rec_width, rec_grip))
        rec_obj, rec_quat, rec_linvel, rec_qpos = rec_obj[sl], rec_quat[sl], rec_linvel[sl], rec_qpos[sl]
        q_ref, dq_ref, ddq_ref, segment = q_ref[sl], dq_ref[sl], ddq_ref[sl], segment[sl]
        n = steps_done
    t: Array = np.arange(n, dtype=np.float64) * SAMPLE_PERIOD

    # --- task success --------------------------------------------------------------------------
    tcp_vel = np.gradient(rec_tcp, SAMPLE_PERIOD, axis=0) if n > 1 else np.zeros_like(rec_tcp)
    states = StateBatch(tcp=rec_tcp, finger_width=rec_width, objects_pos=rec_obj, objects_quat=rec_quat,
                        objects_linvel=rec_linvel, tcp_vel=tcp_vel)
    ok = np.asarray(scene.task.success(states, episode), dtype=bool)
    success = bool(ok[-1])
    first = int(np.argmax(ok)) if np.any(ok) else None
    threshold = float(scene.task.success_config.threshold)
    if n_obj:
        errors = np.linalg.norm(rec_obj[-1] - episode.goals[:n_obj], axis=-1)
    else:
        errors = np.linalg.norm(rec_tcp[-1:] - episode.goals[:1], axis=-1)
    if not success:
        what = ", ".join(
            (f"object{j}" if n_obj else "TCP") + f" ends {1e3 * e:.1f} mm from its goal"
            for j, e in enumerate(errors))
        extra = "" if not np.all(errors <= threshold) else " (within the distance, but the task's other " \
                                                          "conditions, e.g. at rest and released, fail)"
        reasons.append(f"task not solved: {what} (threshold {1e3 * threshold:.0f} mm){extra}")
        if first is not None:
            warnings.append(f"the task's success test held at t = {t[first]:.3f} s but not at the end")

    # --- tracking ------------------------------------------------------------------------------
    err_q = np.abs(rec_q - q_ref)
    joint_max = err_q.max(axis=0)
    joint_rms = np.sqrt(np.mean(err_q**2, axis=0))
    j = int(np.argmax(joint_max / max(config.joint_tracking_tolerance, 1e-12)))
    if joint_max[j] > config.joint_tracking_tolerance:
        row = int(np.argmax(err_q[:, j]))
        reasons.append(f"joint tracking: {ARM_JOINT_NAMES[j]} is {1e3 * joint_max[j]:.2f} mrad off its "
                       f"command at t = {t[row]:.3f} s (tolerance "
                       f"{1e3 * config.joint_tracking_tolerance:.1f} mrad)")
    tcp_ref = scene.tcp_of(q_ref)
    err_tcp = np.linalg.norm(rec_tcp - tcp_ref, axis=1)
    tcp_max = float(err_tcp.max())
    if tcp_max > config.tcp_tracking_tolerance:
        row = int(np.argmax(err_tcp))
        reasons.append(f"TCP tracking: the TCP is {1e3 * tcp_max:.2f} mm off the commanded TCP at t = "
                       f"{t[row]:.3f} s (tolerance {1e3 * config.tcp_tracking_tolerance:.1f} mm)")
    follow_seg, note = follow_segments(traj, scene, plan, config.plan_tolerance)
    if note:
        warnings.append(note)
    follow = np.zeros(n, dtype=bool)
    for s, (a, b) in enumerate(seg_rows):
        if follow_seg[s] and a < n:
            follow[a:min(b + 1, n)] = True
    plan_dev = plan_cov = float("nan")
    if np.any(follow):
        dev = path_distances(rec_tcp[follow], plan.tcp)
        plan_dev = float(dev.max())
        path = rec_tcp[follow]
        cov = np.array([np.min(np.linalg.norm(path - p, axis=1)) for p in plan.tcp])
        plan_cov = float(cov.max())
        if max(plan_dev, plan_cov) > config.plan_tolerance:
            warnings.append(f"the TCP leaves the plan's path by up to {1e3 * plan_dev:.1f} mm and misses a "
                            f"plan waypoint by up to {1e3 * plan_cov:.1f} mm (tolerance "
                            f"{1e3 * config.plan_tolerance:.1f} mm)")

    # --- torques and joint limits --------------------------------------------------------------
    peak_tau = np.abs(rec_tau).max(axis=0)
    sat = np.abs(rec_tau) >= config.torque_saturation * scene.tau_max
    for jj in np.flatnonzero(sat.any(axis=0)):
        row = int(np.argmax(sat[:, jj]))
        reasons.append(f"torque saturated: {ARM_JOINT_NAMES[jj]} reaches {peak_tau[jj]:.1f} Nm "
                       f"({peak_tau[jj] / scene.tau_max[jj]:.0%} of {scene.tau_max[jj]:.0f} Nm), "
                       f"first at t = {t[row]:.3f} s")
    margin = config.joint_limit_margin
    out = (rec_q < scene.q_min + margin) | (rec_q > scene.q_max - margin)
    for jj in np.flatnonzero(out.any(axis=0)):
        row = int(np.argmax(out[:, jj]))
        reasons.append(f"joint limit: {ARM_JOINT_NAMES[jj]} = {rec_q[row, jj]:.4f} rad at t = {t[row]:.3f} s "
                       f"reaches its range [{scene.q_min[jj]:.4f}, {scene.q_max[jj]:.4f}] rad"
                       + (f" less {margin:g} rad" if margin else ""))

    # --- gripper -------------------------------------------------------------------------------
    for o in outcomes:
        if o.grasped is False:
            ga = o.action
            lo, hi = 1e3 * (ga.width - ga.epsilon_inner), 1e3 * (ga.width + ga.epsilon_outer)
            reasons.append(f"grasp failed: action {o.index} (grasp {1e3 * ga.width:.1f} mm, "
                           f"{ga.force:.0f} N) ends at {1e3 * o.final_width:.1f} mm, outside "
                           f"({lo:.1f}, {hi:.1f}) mm")
        if not o.settled:
            warnings.append(f"gripper action {o.index} ({o.action.kind}) had not finished when its "
                            f"{o.action.duration:.2f} s hold ended")

    # --- contacts ------------------------------------------------------------------------------
    windows = _grasp_windows(traj, tl.action_rows, seg_rows, targets, n, widths_before)
    step_times: Array = np.arange(n + 1, dtype=np.float64) * SAMPLE_PERIOD
    events, _ = classify_contacts(contacts, step_times, windows, scene.task.name, config)
    for e in events[:_MAX_REASON_CONTACTS]:
        reasons.append(f"unplanned contact ({e.kind}): {e.describe()}")
    if len(events) > _MAX_REASON_CONTACTS:
        reasons.append(f"unplanned contact: {len(events) - _MAX_REASON_CONTACTS} more event(s)")

    recording = ReplayRecording(
        t=t, segment=segment, q=rec_q, dq=rec_dq, q_ref=q_ref, dq_ref=dq_ref, ddq_ref=ddq_ref, tau=rec_tau,
        tcp=rec_tcp, tcp_ref=tcp_ref, finger_width=rec_width, gripper_force=rec_grip, objects_pos=rec_obj,
        qpos=rec_qpos, plan_tcp=np.array(plan.tcp), goals=np.array(episode.goals), follow=follow,
        tau_max=np.array(scene.tau_max))
    wall = time.perf_counter() - wall
    report = ReplayReport(
        passed=not reasons,
        reasons=tuple(reasons),
        warnings=tuple(warnings),
        task=scene.task.name,
        success=success,
        first_success_time=None if first is None else float(t[first]),
        object_errors=errors,
        object_final=rec_obj[-1].copy() if n_obj else np.zeros((0, 3)),
        success_threshold=threshold,
        joint_tracking_max=joint_max,
        joint_tracking_rms=joint_rms,
        tcp_tracking_max=tcp_max,
        tcp_tracking_rms=float(np.sqrt(np.mean(err_tcp**2))),
        plan_deviation_max=plan_dev,
        plan_coverage_max=plan_cov,
        peak_torque=peak_tau,
        tau_max=np.array(scene.tau_max),
        peak_gripper_force=float(np.abs(rec_grip).max()),
        unplanned_contacts=tuple(events[:config.max_contact_events]),
        num_unplanned_contacts=len(events),
        gripper=tuple(outcomes),
        grasp_windows=tuple(windows),
        duration=float(n * SAMPLE_PERIOD),
        wall_time=wall,
        config=config.to_dict(),
        source=dict(source or {}),
        timing=timing_summary(traj.metadata),
        recording=recording,
    )
    logger.info("replayed %.2f s of %s in %.2f s: %s", report.duration, report.task, wall,
                "passed" if report.passed else "; ".join(report.reasons))
    return report


def _grasp_target(scene: FR3Scene, data: mujoco.MjData, radius: float) -> int | None:
    """The object whose centre is nearest the TCP, if within ``radius``."""
    if scene.cfg.n_objects == 0:
        return None
    pos = data.qpos[scene.object_qpos_idx[:, :3]]
    d = np.linalg.norm(pos - data.site_xpos[scene.tcp_site], axis=1)
    k = int(np.argmin(d))
    return k if d[k] <= radius else None


def _outcome(index: int, traj: JointTrajectory, data: mujoco.MjData, scene: FR3Scene, hand: HandModel,
             t0: float, t1: float, target: int | None) -> GripperOutcome:
    """A move has finished when the fingers are within 1 mm of its width or have stopped against
    something; a grasp when the fingers are blocked and squeeze with its force."""
    act = traj.gripper_actions[index]
    width = scene.finger_width(data)
    speed = abs(float(data.qvel[scene.finger_dof_idx].sum()))
    grasped = None
    if act.kind == "grasp":
        grasped = bool(act.width - act.epsilon_inner < width < act.width + act.epsilon_outer)
        force = abs(float(data.actuator_force[scene.gripper_ctrl_idx]))
        settled = hand.blocked and force >= _SQUEEZE_FRACTION * act.force
    else:
        settled = abs(width - act.width) <= _WIDTH_CHANGE or speed < _SETTLED_SPEED
    return GripperOutcome(index=index, action=act, t_start=t0, t_end=t1, final_width=width, grasped=grasped,
                          settled=settled, target_object=target)


def replay_file(
    trajectory_path: str | Path,
    plan: str | Path | None = None,
    twin: str | Path | None = None,
    fmt: str | None = None,
    config: ReplayConfig | None = None,
) -> tuple[ReplayReport, FR3Scene]:
    """Read a trajectory file (any exported format), find its plan and twin, and replay it.

    Args:
        trajectory_path: csv, libfranka, ros2 or json file.
        plan: its plan (default: from the export manifest or beside the file; see
            :mod:`franka_icem.replay.sources`).
        twin: the twin file (default: the plan's).
        fmt: the file's format (default: detected).
        config: replay settings.

    Returns:
        (the report, the FR3 scene it was replayed in, for video).

    Raises:
        TrajectoryFormatError: when the file does not read as a trajectory.
        ConfigError: when plan or twin cannot be found or do not belong to the trajectory.
    """
    from franka_icem.replay.sources import load_replay_inputs

    inputs = load_replay_inputs(trajectory_path, plan, twin, fmt)
    scene = FR3Scene(inputs.twin)
    report = replay_trajectory(inputs.trajectory, inputs.plan, inputs.twin, config, scene=scene,
                               source=inputs.source())
    return report, scene
