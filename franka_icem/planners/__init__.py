"""Sampling-based MPC planners on batched MuJoCo rollouts: Random Shooting, CEM, iCEM, iCEM+TL."""

from __future__ import annotations

import numpy as np

from franka_icem.errors import ConfigError
from franka_icem.planners.base import Planner, StepInfo
from franka_icem.planners.cem import CEM
from franka_icem.planners.colored_noise import colored_noise
from franka_icem.planners.config import PlannerConfig, TransferConfig
from franka_icem.planners.icem import ICEM
from franka_icem.planners.icem_tl import ICEMTL
from franka_icem.planners.mpc import MPCProgress, MPCResult, MPCSystem, StepMetrics, run_mpc
from franka_icem.planners.problem import RolloutProblem, RolloutStates, SimView
from franka_icem.planners.random_shooting import RandomShooting
from franka_icem.planners.rollout import BatchRollout, Rollout, RolloutResult
from franka_icem.planners.system import ProblemSystem
from franka_icem.planners.transfer import (
    TransferLibrary,
    TransferRecorder,
    load_transfer_library,
    resolve_transfer_library,
    save_transfer_library,
)

__all__ = [
    "CEM",
    "ICEM",
    "ICEMTL",
    "PLANNER_NAMES",
    "BatchRollout",
    "MPCProgress",
    "MPCResult",
    "MPCSystem",
    "Planner",
    "PlannerConfig",
    "ProblemSystem",
    "RandomShooting",
    "Rollout",
    "RolloutProblem",
    "RolloutResult",
    "RolloutStates",
    "SimView",
    "StepInfo",
    "StepMetrics",
    "TransferConfig",
    "TransferLibrary",
    "TransferRecorder",
    "colored_noise",
    "load_transfer_library",
    "make_planner",
    "resolve_transfer_library",
    "run_mpc",
    "save_transfer_library",
]

PLANNER_NAMES = ("rs", "cem", "icem", "icem-tl")
"""Valid ``--planner`` values."""

_CLASSES: dict[str, type[Planner]] = {"rs": RandomShooting, "cem": CEM, "icem": ICEM}


def make_planner(
    name: str,
    problem: RolloutProblem,
    config: PlannerConfig | None = None,
    seed: int | np.random.Generator | None = 0,
    library: TransferLibrary | None = None,
    episode_length: int | None = None,
    rollout: Rollout | None = None,
) -> Planner:
    """Build a planner by name (``rollout``: the component that simulates the candidates;
    None: a :class:`BatchRollout` of ``problem``).

    Raises:
        ConfigError: for an unknown name, or ``icem-tl`` without a transfer library.
    """
    if name == "icem-tl":
        if library is None:
            raise ConfigError("planner 'icem-tl' needs a transfer library (--transfer-from)")
        return ICEMTL(problem, library, config, seed, episode_length=episode_length, rollout=rollout)
    if name not in _CLASSES:
        raise ConfigError(f"unknown planner {name!r}; valid: {', '.join(PLANNER_NAMES)}")
    return _CLASSES[name](problem, config, seed, rollout=rollout)
