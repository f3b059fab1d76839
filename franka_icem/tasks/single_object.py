"""Shared base of the one-object Fetch tasks (push, slide, pick-and-place)."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode, StateBatch, Task
from franka_icem.tasks.sampling import (
    rest_height,
    sample_goal_xy,
    sample_lift,
    sample_object_starts,
)
from franka_icem.tasks.staged_reward import transfer_penalty

if TYPE_CHECKING:
    from franka_icem.scene.config import TwinConfig

__all__ = ["SingleObjectTask"]

Array = NDArray[np.float64]


class SingleObjectTask(Task):
    """Move ``object0`` to a goal; Fetch sampling, rewards and success.

    Rewards:
        ``dense``: ``-|p_obj - p_goal|`` (Fetch's dense reward).
        ``sparse``: 0 on success, else -1.
        ``shaped``: ``dense - gripper_weight * |p_tcp - p_obj|``, which tells a planner where the
        object is before it moves.
        ``flat`` (push's default): ``shaped`` minus what lifts or tips the object
        (:meth:`_unflat`): a block that climbs onto the fingers or tumbles while pushed ends
        5-13 cm off on the FR3 (push seeds 6-9 of the sweep: blocks 10-18 mm high and turned
        98-180 degrees in the twin; every plan that kept them under 4 mm passed). The ``shaped``
        term keeps the hand near the block: without it 4 of 10 push episodes never found the
        block in 100 steps (the hand wandered 0.15-0.5 m away from it).
        ``careful``: ``shaped`` minus the staged reward's FR3 terms
        (:func:`~franka_icem.tasks.staged_reward.transfer_penalty`: the hand body keeps its
        clearance, the object is not pushed over the table or dropped), so a plan grasps and
        carries the object the way the FR3 judge accepts.
    """

    n_objects: ClassVar[int] = 1
    reward_kinds: ClassVar[tuple[str, ...]] = ("dense", "sparse", "shaped", "careful", "flat")
    gripper_weight: ClassVar[float] = 0.5
    lift_weight: ClassVar[float] = 20.0
    """[1/m] weight of the object's lift above its resting height (``flat`` reward)."""
    flat_slack: ClassVar[float] = 0.002
    """[m] lift that costs nothing (the contact's give)."""
    tip_weight: ClassVar[float] = 0.3
    """[s/rad] weight of the object's tipping speed (``flat`` reward)."""
    tip_speed: ClassVar[float] = 1.0
    """[rad/s] tipping speed that costs nothing."""
    goals_in_workspace: ClassVar[bool] = True
    """Whether goals must lie inside the gripper's xy workspace (not so for slide)."""

    def check_config(self, cfg: TwinConfig, origin: str = "<twin>") -> None:
        super().check_config(cfg, origin)
        g = self.goal_config(cfg, origin)
        corners = np.array([[x, y] for x in (g.low[0], g.high[0]) for y in (g.low[1], g.high[1])])
        obj = cfg.objects[0]
        if not np.all(cfg.table.contains_xy(corners, margin=obj.footprint_radius)):
            raise ConfigError(f"{origin}: the goal region goals.low = {list(g.low)} .. goals.high = "
                              f"{list(g.high)} leaves the table (objects must stay "
                              f"{obj.footprint_radius:.3f} m inside its edges)")
        if self.goals_in_workspace:
            lo, hi = np.array(cfg.gripper.bounds_low), np.array(cfg.gripper.bounds_high)
            if np.any(corners < lo[:2] - 1e-9) or np.any(corners > hi[:2] + 1e-9):
                raise ConfigError(f"{origin}: the goal region goals.low = {list(g.low)} .. goals.high "
                                  f"= {list(g.high)} leaves the gripper workspace x in "
                                  f"[{lo[0]:g}, {hi[0]:g}], y in [{lo[1]:g}, {hi[1]:g}] m")
            top = rest_height(cfg, obj) + g.height[1]
            if g.air_probability > 0 and top > hi[2] + 1e-9:
                raise ConfigError(f"{origin}: field 'goals.height' = {list(g.height)} puts goals up "
                                  f"to z = {top:.3f} m, above the workspace top {hi[2]:g} m")

    def sample_episode(self, rng: np.random.Generator, cfg: TwinConfig,
                       seed: int | None = None) -> Episode:
        obj = cfg.objects[0]
        gc = self.goal_config(cfg)
        if gc.fixed is not None:
            goal = np.array(gc.fixed[0], dtype=np.float64)
            in_air = bool(goal[2] > rest_height(cfg, obj) + 1e-6)
        else:
            xy = sample_goal_xy(rng, gc)
            lift = sample_lift(rng, gc)
            goal = np.array([xy[0], xy[1], rest_height(cfg, obj) + lift])
            in_air = lift > 0.0
        starts = sample_object_starts(rng, cfg, goals_xy=goal[None, :2])
        return self._object_episode(cfg, seed, starts, goal[None, :], extras={"goal_in_air": [in_air]})

    def _reward(self, states: StateBatch, episode: Episode, kind: str) -> Array:
        d = np.linalg.norm(states.objects_pos[..., 0, :] - episode.goals[0], axis=-1)
        if kind == "dense":
            return -d
        reach = np.linalg.norm(states.tcp - states.objects_pos[..., 0, :], axis=-1)
        shaped = -d - self.gripper_weight * reach
        if kind == "flat":
            return np.asarray(shaped - self._unflat(states, episode))
        if kind == "careful":
            shaped = shaped - transfer_penalty(states.objects_pos, states.tcp, states.finger_width,
                                               objects_linvel=states.objects_linvel,
                                               objects_angvel=states.objects_angvel)
        return np.asarray(shaped)

    def _unflat(self, states: StateBatch, episode: Episode) -> Array:
        """How far the object leaves the table: its centre above its resting height (beyond
        ``flat_slack``) times ``lift_weight`` plus its tipping speed (angular speed about the
        horizontal axes beyond ``tip_speed``) times ``tip_weight``."""
        rest = episode.object_start[0, 2]
        lift = np.maximum(0.0, states.objects_pos[..., 0, 2] - rest - self.flat_slack)
        penalty = self.lift_weight * lift
        if states.objects_angvel is not None:
            tip = np.linalg.norm(states.objects_angvel[..., 0, :2], axis=-1)
            penalty = penalty + self.tip_weight * np.maximum(0.0, tip - self.tip_speed)
        return np.asarray(penalty)
