"""``stack`` and ``stack3``: build a tower on a goal (FetchStack / the construction env).

Block 0 goes to the tower goal on the table, every next block on top of the previous one at the
same xy (goal centres stacked by the blocks' heights). Success: every block within the threshold
of its goal (0.05 m, Fetch), all at rest and released.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode
from franka_icem.tasks.multi_object import PlacementTask
from franka_icem.tasks.sampling import object_sizes, sample_goal_xy, sample_object_starts

if TYPE_CHECKING:
    from franka_icem.scene.config import TwinConfig

__all__ = ["Stack3Task", "StackTask", "tower_goals"]

TOWER_CLEARANCE = 0.05
"""Free height [m] the workspace must leave above the top block's goal to carry it there."""


def tower_goals(cfg: TwinConfig, xy: np.ndarray) -> np.ndarray:
    """Goal centres (n_obj, 3) [m] of a tower of the twin's objects standing at ``xy`` (2,)."""
    sizes = object_sizes(cfg)
    heights = sizes[:, 2]
    bottoms = cfg.table.top_z + np.concatenate([[0.0], np.cumsum(heights)[:-1]])
    goals = np.zeros((cfg.n_objects, 3))
    goals[:, :2] = xy
    goals[:, 2] = bottoms + 0.5 * heights
    return goals


class StackTask(PlacementTask):
    """Two blocks: block 0 to the goal on the table, block 1 on top of it."""

    name: ClassVar[str] = "stack"
    description: ClassVar[str] = "stack two blocks: the first to the goal, the second on top"
    n_objects: ClassVar[int] = 2
    default_episode_length: ClassVar[int] = 1000

    def check_config(self, cfg: TwinConfig, origin: str = "<twin>") -> None:
        super().check_config(cfg, origin)
        g = self.goal_config(cfg, origin)
        r = max(o.footprint_radius for o in cfg.objects)
        self._check_xy_region(cfg, origin, np.array(g.low), np.array(g.high), "the tower goal region",
                              r)
        if g.fixed is not None:
            fixed = np.array(g.fixed)
            if not np.allclose(fixed[:, :2], fixed[0, :2]):
                raise ConfigError(f"{origin}: field 'goals.fixed' = {fixed.tolist()} is not a tower; "
                                  "all goals of a stack share one xy")
        top = tower_goals(cfg, np.zeros(2))[-1, 2] + TOWER_CLEARANCE
        if top > cfg.gripper.bounds_high[2]:
            raise ConfigError(f"{origin}: the tower needs the TCP up to z = {top:.3f} m, above the "
                              f"workspace top gripper.bounds_high z = {cfg.gripper.bounds_high[2]:g} m")

    def sample_episode(self, rng: np.random.Generator, cfg: TwinConfig,
                       seed: int | None = None) -> Episode:
        gc = self.goal_config(cfg)
        if gc.fixed is not None:
            goals = np.array(gc.fixed, dtype=np.float64)
        else:
            goals = tower_goals(cfg, sample_goal_xy(rng, gc))
        starts = sample_object_starts(rng, cfg, goals_xy=goals[:1, :2])
        return self._object_episode(cfg, seed, starts, goals)


class Stack3Task(StackTask):
    """Three blocks in a tower."""

    name: ClassVar[str] = "stack3"
    description: ClassVar[str] = "stack three blocks into a tower on the goal"
    n_objects: ClassVar[int] = 3
    default_episode_length: ClassVar[int] = 1500
