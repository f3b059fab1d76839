"""Replay: play an exported 1 kHz trajectory on our FR3 model in the FR3 version of its twin scene.

``replay_trajectory(traj, plan, twin)`` -> :class:`ReplayReport` (task success by the task's own
test, object errors, tracking errors, unplanned contacts, peak torques). :func:`load_replay_inputs`
finds the plan and twin a trajectory file came from; :mod:`franka_icem.replay.video` and
:mod:`franka_icem.replay.plots` render MP4 videos and PNG plots. See docs/replay.md.
"""

from __future__ import annotations

from franka_icem.replay.config import FEEDFORWARD_MODES, ReplayConfig
from franka_icem.replay.contacts import ContactEvent, GraspWindow
from franka_icem.replay.fr3_scene import FR3Scene, GeomRole, episode_from_dict
from franka_icem.replay.replayer import episode_from_plan, replay_file, replay_trajectory
from franka_icem.replay.report import GripperOutcome, ReplayRecording, ReplayReport
from franka_icem.replay.sources import ReplayInputs, find_plan, load_replay_inputs, twin_for_plan

__all__ = [
    "FEEDFORWARD_MODES",
    "ContactEvent",
    "FR3Scene",
    "GeomRole",
    "GraspWindow",
    "GripperOutcome",
    "ReplayConfig",
    "ReplayInputs",
    "ReplayRecording",
    "ReplayReport",
    "episode_from_dict",
    "episode_from_plan",
    "find_plan",
    "load_replay_inputs",
    "replay_file",
    "replay_trajectory",
    "twin_for_plan",
]
