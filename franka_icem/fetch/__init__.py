"""gymnasium-robotics' Fetch tasks (FetchPush, FetchPickAndPlace, FetchSlide) as a built-in
benchmark of the planners, on gym's own MuJoCo assets (the ``fetch`` extra)."""

from __future__ import annotations

from franka_icem.fetch.assets import fetch_assets_dir, gymnasium_robotics_version
from franka_icem.fetch.env import ACTION_SCALE, FETCH_REWARDS, FetchEnv, FetchEpisode, build_fetch_model
from franka_icem.fetch.plan import FetchPlanConfig, FetchPlanResult, fetch_workspace, plan_fetch
from franka_icem.fetch.tasks import FETCH_TASK_NAMES, FETCH_TASKS, FetchTaskSpec, get_fetch_task

__all__ = [
    "ACTION_SCALE",
    "FETCH_REWARDS",
    "FETCH_TASKS",
    "FETCH_TASK_NAMES",
    "FetchEnv",
    "FetchEpisode",
    "FetchPlanConfig",
    "FetchPlanResult",
    "FetchTaskSpec",
    "build_fetch_model",
    "fetch_assets_dir",
    "fetch_workspace",
    "get_fetch_task",
    "gymnasium_robotics_version",
    "plan_fetch",
]
