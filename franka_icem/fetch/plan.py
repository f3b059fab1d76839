"""Plan one Fetch episode with RS, CEM, iCEM or iCEM+TL: FetchPlanConfig -> FetchPlanResult.

The benchmark scores as gym does: an episode runs all ``max_steps`` (50) control steps and
succeeds if the object is within the threshold of the goal after the last one
(``stop_on_success`` stops at the first success instead).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.fetch.assets import gymnasium_robotics_version
from franka_icem.fetch.env import FETCH_REWARDS, FetchEnv, FetchEpisode
from franka_icem.fetch.tasks import FetchTaskSpec, get_fetch_task
from franka_icem.planners import (
    PLANNER_NAMES,
    MPCProgress,
    PlannerConfig,
    TransferLibrary,
    TransferRecorder,
    load_transfer_library,
    make_planner,
    resolve_transfer_library,
    run_mpc,
)
from franka_icem.planners.transfer import workspace_hash
from franka_icem.versions import software_versions

__all__ = ["FetchPlanConfig", "FetchPlanResult", "fetch_workspace", "plan_fetch"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


def fetch_workspace(spec: FetchTaskSpec) -> dict[str, Any]:
    """What must match for action sequences to transfer between two Fetch tasks (Push and Slide
    share it; Pick&Place, whose fingers move, does not)."""
    return {"robot": "fetch", "action_scale": 0.05, "control_dt": 0.002 * spec.n_substeps,
            "block_gripper": spec.block_gripper}


@dataclass(frozen=True)
class FetchPlanConfig:
    """One Fetch planning episode.

    Attributes:
        task: ``fetch_push``, ``fetch_pick_and_place`` or ``fetch_slide``.
        planner: ``rs``, ``cem``, ``icem`` or ``icem-tl``.
        reward: the planner's reward (``FETCH_REWARDS``; success is always gym's).
        config: planner settings (the iCEM reference's Fetch defaults).
        seed: reset seed (object and goal), and the planner's unless ``planner_seed``.
        max_steps: episode length [control steps] (gym's 50).
        stop_on_success: stop at the first success instead of running all steps.
        transfer_from: icem-tl's upstream library (task name or ``.npz`` path).
        record_transfer: record the per-step elites as a transfer library.
        planner_seed: seed of the planner (None: ``seed``).
    """

    task: str
    planner: str = "icem"
    reward: str = "dense"
    config: PlannerConfig = field(default_factory=PlannerConfig)
    seed: int = 0
    max_steps: int = 50
    stop_on_success: bool = False
    transfer_from: str | None = None
    record_transfer: bool = False
    planner_seed: int | None = None

    def __post_init__(self) -> None:
        get_fetch_task(self.task)
        if self.planner not in PLANNER_NAMES:
            raise ConfigError(f"unknown planner {self.planner!r}; valid: {', '.join(PLANNER_NAMES)}")
        if self.reward not in FETCH_REWARDS:
            raise ConfigError(f"unknown Fetch reward {self.reward!r}; valid: {', '.join(FETCH_REWARDS)}")
        if self.planner == "icem-tl" and self.transfer_from is None:
            raise ConfigError("planner 'icem-tl' needs transfer_from (e.g. 'fetch_push')")
        if not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ConfigError(f"max_steps must be an integer >= 1, got {self.max_steps!r}")


@dataclass(frozen=True)
class FetchPlanResult:
    """A planned Fetch episode.

    Attributes:
        success: gym's success test after the last step.
        episode: what the reset drew.
        actions: (T, 4) the executed actions.
        step_success: (T,) the success test after each step.
        step_distances: (T,) [m] object to goal after each step.
        first_success_step: the first step after which the test held (None: never).
        final_distance: [m] object to goal at the end.
        wall_time, planning_time: [s].
        physics_steps, rollouts: what the planner simulated.
        library: the recorded transfer library (``record_transfer``).
        metadata: request, software versions.
    """

    success: bool
    episode: FetchEpisode
    actions: Array
    step_success: NDArray[np.bool_]
    step_distances: Array
    first_success_step: int | None
    final_distance: float
    wall_time: float
    planning_time: float
    physics_steps: int
    rollouts: int
    library: TransferLibrary | None = None
    metadata: dict[str, Any] = field(default_factory=dict)


def _library(req: FetchPlanConfig, workspace: dict[str, Any]) -> TransferLibrary | None:
    if req.planner != "icem-tl":
        return None
    assert req.transfer_from is not None
    path = resolve_transfer_library(req.transfer_from)
    library = load_transfer_library(path)
    if library.workspace_id != workspace_hash(workspace):
        raise ConfigError(f"transfer library {str(path)!r} was recorded in another workspace "
                          f"({library.workspace}) than {req.task!r} ({workspace})")
    return library


def plan_fetch(req: FetchPlanConfig, progress: Callable[[MPCProgress], None] | None = None
               ) -> FetchPlanResult:
    """Run MPC on a Fetch task from gym's reset of ``req.seed``.

    Args:
        req: the episode.
        progress: called with :class:`~franka_icem.planners.MPCProgress` after every step.

    Raises:
        ConfigError: bad request, missing gymnasium-robotics, or a library of another workspace.
    """
    env = FetchEnv(req.task)
    episode = env.reset(req.seed)
    workspace = fetch_workspace(env.spec)
    planner = make_planner(req.planner, env.problem(req.reward), req.config,
                           seed=req.seed if req.planner_seed is None else req.planner_seed,
                           library=_library(req, workspace), episode_length=req.max_steps)
    recorder = TransferRecorder() if req.record_transfer else None
    log.info("planning %s with %s (%s reward), seed %d", req.task, req.planner, req.reward, req.seed)
    t0 = time.perf_counter()
    result = run_mpc(env, planner, req.max_steps, progress=progress, recorder=recorder,
                     stop_on_success=req.stop_on_success)
    wall = time.perf_counter() - t0
    success = env.is_success()
    meta: dict[str, Any] = {"task": req.task, "planner": req.planner, "reward": req.reward,
                            "seed": req.seed, "planner_config": req.config.to_dict(),
                            "episode": episode.to_dict(),
                            "software": {**software_versions(),
                                         "gymnasium-robotics": gymnasium_robotics_version()}}
    library = None
    if recorder is not None and len(recorder):
        library = recorder.library(req.task, workspace, success, meta)
    return FetchPlanResult(
        success=success, episode=episode, actions=result.actions, step_success=result.step_success,
        step_distances=result.step_distances, first_success_step=result.first_success_step,
        final_distance=env.distance(), wall_time=wall, planning_time=result.planning_time,
        physics_steps=result.physics_steps, rollouts=result.rollouts, library=library, metadata=meta)
