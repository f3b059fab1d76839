"""replay_trajectory: play a 1 kHz JointTrajectory on the FR3 in the FR3 scene of its twin and judge it.

Two steps: :func:`~franka_icem.replay.simulation.simulate_replay` plays the trajectory and returns
a typed recording (how it is commanded: see that module), then every check of
:data:`~franka_icem.replay.judges.REPLAY_CHECKS` judges it: after the last row the arm holds still
for ``ReplayConfig.settle_time`` and the task's own success test is applied to the final state;
tracking, torques, joint limits, gripper outcomes and unplanned contacts are the other checks.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.cartesian_plan import CartesianPlan, check_same_plan
from franka_icem.errors import ConfigError
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory
from franka_icem.replay.config import ReplayConfig
from franka_icem.replay.fr3_scene import FR3Scene, episode_from_dict
from franka_icem.replay.judges import REPLAY_CHECKS, ReplayContext, follow_segments, path_distances
from franka_icem.replay.report import ReplayRecording, ReplayReport
from franka_icem.replay.simulation import simulate_replay
from franka_icem.scene.config import TwinConfig
from franka_icem.tasks import Episode
from franka_icem.timing.retime import timing_summary

__all__ = ["episode_from_plan", "follow_segments", "path_distances", "replay_file", "replay_trajectory"]

logger = logging.getLogger(__name__)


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


def _check_inputs(traj: JointTrajectory, plan: CartesianPlan, twin: TwinConfig, episode: Episode) -> None:
    if plan.task != twin.task:
        raise ConfigError(f"the plan is for task {plan.task!r} but the twin describes {twin.task!r}")
    if episode.task != twin.task:
        raise ConfigError(f"the plan's episode is for task {episode.task!r} but the twin describes "
                          f"{twin.task!r}")
    check_same_plan(traj.metadata.get("plan_sha256"), plan, "this plan")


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
    sim = simulate_replay(traj, scene, episode, config)
    ctx = ReplayContext(sim=sim, traj=traj, plan=plan, scene=scene, episode=episode, config=config)
    reasons: list[str] = [sim.unstable] if sim.unstable else []
    warnings: list[str] = []
    fields: dict[str, Any] = {}
    for check in REPLAY_CHECKS:
        found = check(ctx)
        reasons.extend(found.reasons)
        warnings.extend(found.warnings)
        fields.update(found.fields)
    recording = ReplayRecording(
        t=sim.t, segment=sim.segment, q=sim.q, dq=sim.dq, q_ref=sim.q_ref, dq_ref=sim.dq_ref,
        ddq_ref=sim.ddq_ref, tau=sim.tau, tcp=sim.tcp, tcp_ref=ctx.tcp_ref, finger_width=sim.finger_width,
        gripper_force=sim.gripper_force, objects_pos=sim.objects_pos, qpos=sim.qpos,
        plan_tcp=np.array(plan.tcp), goals=np.array(episode.goals), follow=ctx.follow,
        tau_max=np.array(scene.tau_max))
    wall = time.perf_counter() - wall
    report = ReplayReport(
        passed=not reasons,
        reasons=tuple(reasons),
        warnings=tuple(warnings),
        task=scene.task.name,
        duration=float(sim.num_rows * SAMPLE_PERIOD),
        wall_time=wall,
        config=config.to_dict(),
        source=dict(source or {}),
        timing=timing_summary(traj.metadata),
        recording=recording,
        **fields,
    )
    logger.info("replayed %.2f s of %s in %.2f s: %s", report.duration, report.task, wall,
                "passed" if report.passed else "; ".join(report.reasons))
    return report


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
