"""Plain CEM model-predictive control (the baseline of the iCEM paper)."""

from __future__ import annotations

from franka_icem.planners.base import Planner
from franka_icem.planners.config import PlannerConfig

__all__ = ["CEM"]


class CEM(Planner):
    """Cross-entropy method: white Gaussian noise, a constant population, no elite reuse; the
    first action of the final mean is executed and the mean is shifted between steps."""

    name = "cem"

    @classmethod
    def preset(cls, config: PlannerConfig) -> PlannerConfig:
        return config.replace(
            noise_beta=0.0,
            population_decay=1.0,
            keep_elites=False,
            shift_elites=False,
            use_mean_actions=False,
            execute_best=False,
        )
