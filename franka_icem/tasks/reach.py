"""``reach``: move the TCP to a goal point (FetchReach)."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode, StateBatch, Task
from franka_icem.tasks.sampling import sample_goal_xy, sample_lift

if TYPE_CHECKING:
    from franka_icem.scene.config import TwinConfig

__all__ = ["ReachTask"]

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class ReachTask(Task):
    """FetchReach: no objects; the TCP must come within 0.05 m of a goal point.

    The goal's xy is uniform in the goal region, its z the table top plus ``U(goals.height)``
    (set ``goals.air_probability = 1``); goals closer than ``sampling.min_goal_distance`` to the
    TCP start are redrawn. Rewards: ``dense = -|p_tcp - p_goal|``, ``sparse``.
    """

    name: ClassVar[str] = "reach"
    description: ClassVar[str] = "move the gripper (TCP) to a goal point in the air"
    n_objects: ClassVar[int] = 0
    default_episode_length: ClassVar[int] = 50

    @property
    def n_goals(self) -> int:
        return 1

    def check_config(self, cfg: TwinConfig, origin: str = "<twin>") -> None:
        super().check_config(cfg, origin)
        g = self.goal_config(cfg, origin)
        lo, hi = np.array(cfg.gripper.bounds_low), np.array(cfg.gripper.bounds_high)
        zlo = cfg.table.top_z + (g.height[0] if g.air_probability >= 1.0 else 0.0)
        zhi = cfg.table.top_z + (g.height[1] if g.air_probability > 0.0 else 0.0)
        box_lo = np.array([g.low[0], g.low[1], zlo])
        box_hi = np.array([g.high[0], g.high[1], zhi])
        if np.any(box_lo < lo - 1e-9) or np.any(box_hi > hi + 1e-9):
            raise ConfigError(f"{origin}: reach goals span {box_lo.round(4).tolist()} .. "
                              f"{box_hi.round(4).tolist()} m, outside the gripper workspace "
                              f"{list(lo)} .. {list(hi)} m (check goals.low/high/height)")

    def sample_episode(self, rng: np.random.Generator, cfg: TwinConfig,
                       seed: int | None = None) -> Episode:
        start = np.array(cfg.gripper.start)
        gc = self.goal_config(cfg)
        if gc.fixed is not None:
            goal = np.array(gc.fixed[0], dtype=np.float64)
        else:
            for _ in range(cfg.sampling.max_tries):
                xy = sample_goal_xy(rng, gc)
                goal = np.array([xy[0], xy[1], cfg.table.top_z + sample_lift(rng, gc)])
                if np.linalg.norm(goal - start) >= cfg.sampling.min_goal_distance:
                    break
            else:
                raise ConfigError(f"cannot draw a reach goal at least sampling.min_goal_distance = "
                                  f"{cfg.sampling.min_goal_distance:g} m from the gripper start "
                                  f"within {cfg.sampling.max_tries} tries")
        return Episode(
            task=self.name,
            seed=seed,
            gripper_start=start,
            gripper_start_width=cfg.gripper.start_width,
            object_start=np.zeros((0, 7)),
            object_size=np.zeros((0, 3)),
            goals=goal[None, :],
        )

    def _reward(self, states: StateBatch, episode: Episode, kind: str) -> Array:
        return np.asarray(-np.linalg.norm(states.tcp - episode.goals[0], axis=-1))

    def success(self, states: StateBatch, episode: Episode) -> BoolArray:
        d = np.linalg.norm(states.tcp - episode.goals[0], axis=-1)
        return np.asarray(d <= self.success_config.threshold)
