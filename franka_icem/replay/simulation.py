"""simulate_replay: play a 1 kHz JointTrajectory on the FR3 in its FR3 scene and record it.

The trajectory is laid on the same 1 kHz timeline the exporters write
(:func:`franka_icem.trajectory_io.timeline_from_trajectory`: during each gripper action the arm
holds the last sample of the segment before it). Row ``k`` is commanded during simulation step
``k`` (one 1 ms MuJoCo step per row) through the arm's position servos as
``ctrl = q_ref + (kv + damping) / kp * dq_ref`` (velocity feed-forward, so the servo does not lag;
see docs/replay.md). At the first hold row of gripper action ``i`` the simulated Franka Hand starts
that call (:class:`~franka_icem.replay.hand.HandModel`). After the last row the arm holds still for
``ReplayConfig.settle_time``. The robustness trials shift the servo command and the hand calls
later (``ReplayConfig.tracking_delay``, ``gripper_delay``); both are 0 in a plain replay.

This module only simulates and records (:class:`ReplaySimulation`); the judging is
:mod:`franka_icem.replay.judges`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.gripper import GripperAction
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory
from franka_icem.replay.config import ReplayConfig
from franka_icem.replay.contacts import ContactRecorder
from franka_icem.replay.fr3_scene import FR3Scene
from franka_icem.replay.hand import HandModel
from franka_icem.replay.report import GripperOutcome
from franka_icem.tasks import Episode
from franka_icem.trajectory_io.timeline import HOLD, estimate_derivatives, timeline_from_trajectory

__all__ = ["WIDTH_CHANGE", "ReplaySimulation", "closes", "simulate_replay"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

WIDTH_CHANGE = 1e-3
"""[m] a move that changes the commanded opening by more than this opens or closes the hand."""
_SETTLED_SPEED = 1e-3
"""[m/s] finger speed below which a gripper action counts as finished."""
_SQUEEZE_FRACTION = 0.95
"""A grasp has finished once the width servo pushes with this fraction of the grasp force."""


@dataclass(frozen=True)
class ReplaySimulation:
    """What one replay simulation recorded, row ``k`` = simulation step ``k`` (1 ms).

    Attributes:
        t: (N,) [s] time of each row (state before the row's command is applied).
        segment: (N,) [-] arm segment of each row, -1 while the arm holds.
        q, dq: (N, 7) [rad], [rad/s] simulated arm joints.
        q_ref, dq_ref, ddq_ref: (N, 7) [rad], [rad/s], [rad/s^2] the commanded reference.
        tau: (N, 7) [Nm] joint torques (servo plus gravity compensation).
        tcp: (N, 3) [m] simulated TCP.
        finger_width: (N,) [m]; gripper_force: (N,) [N] width-servo force.
        objects_pos: (N, n_obj, 3) [m]; objects_quat: (N, n_obj, 4); objects_linvel: (N, n_obj, 3)
            [m/s] free objects.
        qpos: (N, nq) full ``qpos`` (empty (N, 0) unless ``record_qpos``).
        segment_rows: (first, last) timeline row of each arm segment.
        action_rows: (first, last) hold rows of each gripper action.
        contacts: the robot contacts of every step.
        outcomes: the outcome of every gripper action that finished.
        targets: per gripper action started, the object a closing action closes on (else None).
        widths_before: per gripper action started, the commanded opening [m] before it.
        unstable: the failure reason when the simulation went unstable and stopped, else None.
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
    finger_width: Array
    gripper_force: Array
    objects_pos: Array
    objects_quat: Array
    objects_linvel: Array
    qpos: Array
    segment_rows: list[tuple[int, int]]
    action_rows: tuple[tuple[int, int], ...]
    contacts: ContactRecorder
    outcomes: tuple[GripperOutcome, ...]
    targets: tuple[int | None, ...]
    widths_before: tuple[float, ...]
    unstable: str | None

    @property
    def num_rows(self) -> int:
        """N, the simulated steps."""
        return int(self.t.shape[0])


def closes(action: GripperAction | Any, width_before: float) -> bool:
    """Whether a gripper action closes the hand (a grasp, or a move to a narrower opening)."""
    return bool(action.kind == "grasp" or action.width < width_before - WIDTH_CHANGE)


def simulate_replay(traj: JointTrajectory, scene: FR3Scene, episode: Episode,
                    config: ReplayConfig) -> ReplaySimulation:
    """Simulate ``traj`` in ``scene`` from the episode's start and record every step.

    Args:
        traj: the 1 kHz trajectory.
        scene: the FR3 scene of the twin.
        episode: object starts and goals.
        config: replay settings (settle time, feed-forward, hand model, what to record).

    Returns:
        The recording; a simulation that went unstable stops early and says so in ``unstable``.
    """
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
    lag = round(config.tracking_delay / SAMPLE_PERIOD)
    if lag:  # the servos see row k - lag at row k
        ctrl_ref = np.vstack([np.repeat(ctrl_ref[:1], lag, axis=0), ctrl_ref[:-lag]])
    seg_rows = tl.segment_rows()
    late = round(config.gripper_delay / SAMPLE_PERIOD)
    action_start = {min(first + late, n - 1): i for i, (first, _) in enumerate(tl.action_rows)}
    action_end = {min(last + late, n - 1): i for i, (_, last) in enumerate(tl.action_rows)}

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
    unstable: str | None = None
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
                               if closes(act, widths_before[-1]) else None)
                hand.start(act)
                action_t0[i] = k * SAMPLE_PERIOD
            hand.step(blocked)
            data.ctrl[arm_c] = ctrl_ref[k]
            mujoco.mj_step(m, data)
            rec_tau[k] = data.qfrc_actuator[arm_v]
            rec_grip[k] = data.actuator_force[g_ctrl]
            blocked = contacts.record(m, data, k + 1)
            if not np.all(np.isfinite(data.qpos)) or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
                unstable = (f"simulation: unstable at t = {(k + 1) * SAMPLE_PERIOD:.3f} s (MuJoCo "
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
    return ReplaySimulation(
        t=t, segment=segment, q=rec_q, dq=rec_dq, q_ref=q_ref, dq_ref=dq_ref, ddq_ref=ddq_ref, tau=rec_tau,
        tcp=rec_tcp, finger_width=rec_width, gripper_force=rec_grip, objects_pos=rec_obj,
        objects_quat=rec_quat, objects_linvel=rec_linvel, qpos=rec_qpos, segment_rows=seg_rows,
        action_rows=tl.action_rows, contacts=contacts, outcomes=tuple(outcomes), targets=tuple(targets),
        widths_before=tuple(widths_before), unstable=unstable)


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
        settled = abs(width - act.width) <= WIDTH_CHANGE or speed < _SETTLED_SPEED
    return GripperOutcome(index=index, action=act, t_start=t0, t_end=t1, final_width=width, grasped=grasped,
                          settled=settled, target_object=target)
