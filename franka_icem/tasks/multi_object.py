"""Shared base of the multi-step placement tasks (stack, shelf): rewards and success."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode, StateBatch, SuccessConfig, Task
from franka_icem.tasks.redesigned_reward import RedesignedRewardConfig, redesigned_reward
from franka_icem.tasks.staged_reward import StagedRewardConfig, staged_reward

if TYPE_CHECKING:
    from franka_icem.scene.config import TwinConfig

__all__ = ["PlacementTask"]

Array = NDArray[np.float64]


class PlacementTask(Task):
    """Place objects one after another (object 0 first); success needs them at rest and released.

    Rewards:
        ``dense``: ``-sum_i |p_i - g_i|``.
        ``sparse``: 0 on success, else -1.
        ``redesigned``: the paper's ``R = R_base + R_lift + R_gripper``, exactly
            (:mod:`franka_icem.tasks.redesigned_reward`, parameters :attr:`redesigned`).
        ``redesigned_smooth``: the smooth variant (parameters :attr:`redesigned_smooth`).
        ``staged``: franka-icem's staged reward without the exact form's traps
            (:mod:`franka_icem.tasks.staged_reward`, parameters :attr:`staged`).
    """

    reward_kinds: ClassVar[tuple[str, ...]] = ("dense", "sparse", "redesigned", "redesigned_smooth", "staged")

    def __init__(
        self,
        success_config: SuccessConfig | None = None,
        redesigned: RedesignedRewardConfig | None = None,
        redesigned_smooth: RedesignedRewardConfig | None = None,
        staged: StagedRewardConfig | None = None,
    ) -> None:
        super().__init__(success_config)
        self.redesigned = redesigned or RedesignedRewardConfig(smooth=False)
        self.staged = staged or StagedRewardConfig()
        self.redesigned_smooth = redesigned_smooth or RedesignedRewardConfig(smooth=True)
        if self.redesigned.smooth:
            raise ConfigError("the 'redesigned' reward is the paper's exact form; pass smooth=False "
                              "(use 'redesigned_smooth' for the smooth variant)")
        if not self.redesigned_smooth.smooth:
            self.redesigned_smooth = replace(self.redesigned_smooth, smooth=True)

    @classmethod
    def default_success_config(cls) -> SuccessConfig:
        return SuccessConfig(threshold=0.05, require_rest=True)

    def _reward(self, states: StateBatch, episode: Episode, kind: str) -> Array:
        if kind == "dense":
            d = np.linalg.norm(states.objects_pos - episode.goals, axis=-1)
            return np.asarray(-np.sum(d, axis=-1))
        if kind == "staged":
            return staged_reward(states.objects_pos, states.tcp, states.finger_width, episode.goals,
                                 self.staged, objects_linvel=states.objects_linvel,
                                 obstacles=episode.extras.get("boards"), objects_angvel=states.objects_angvel)
        cfg = self.redesigned if kind == "redesigned" else self.redesigned_smooth
        return redesigned_reward(states.objects_pos, states.tcp, episode.goals, cfg)

    @staticmethod
    def _check_xy_region(cfg: TwinConfig, origin: str, lo: Array, hi: Array, what: str,
                         margin: float) -> None:
        corners = np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
        if not np.all(cfg.table.contains_xy(corners, margin=margin)):
            raise ConfigError(f"{origin}: {what} {lo.tolist()} .. {hi.tolist()} leaves the table")
        blo, bhi = np.array(cfg.gripper.bounds_low[:2]), np.array(cfg.gripper.bounds_high[:2])
        if np.any(corners < blo - 1e-9) or np.any(corners > bhi + 1e-9):
            raise ConfigError(f"{origin}: {what} {lo.tolist()} .. {hi.tolist()} leaves the gripper "
                              f"workspace x in [{blo[0]:g}, {bhi[0]:g}], y in [{blo[1]:g}, {bhi[1]:g}] m")
