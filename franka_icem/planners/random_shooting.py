"""Random Shooting: the best of N uniformly sampled action sequences, no refinement."""

from __future__ import annotations

from franka_icem.planners.base import Array, Planner
from franka_icem.planners.config import PlannerConfig

__all__ = ["RandomShooting"]


class RandomShooting(Planner):
    """Samples ``samples`` sequences uniformly in the action box once per step and executes the
    first action of the best one. Elites, momentum and colored noise do not apply."""

    name = "rs"

    @classmethod
    def preset(cls, config: PlannerConfig) -> PlannerConfig:
        return config.replace(
            iterations=1,
            elites=min(config.elites, config.samples),
            keep_elites=False,
            shift_elites=False,
            use_mean_actions=False,
            shift_mean=False,
            execute_best=True,
            momentum=0.0,
        )

    def sample(self, n: int) -> Array:
        h, d = self.config.horizon, self.problem.action_dim
        return self.rng.uniform(self.low, self.high, size=(n, h, d))
