"""iCEM (Pinneri et al. 2020): CEM with colored noise, population decay, elite keeping and
shifting, the mean as a candidate and execution of the best sequence seen."""

from __future__ import annotations

from franka_icem.planners.base import Planner

__all__ = ["ICEM"]


class ICEM(Planner):
    """iCEM with every feature of :class:`~franka_icem.planners.config.PlannerConfig`."""

    name = "icem"
