"""``slide``: hit a puck so it slides over a low-friction table to a far goal (FetchSlide)."""

from __future__ import annotations

from typing import ClassVar

from franka_icem.tasks.single_object import SingleObjectTask

__all__ = ["SlideTask"]


class SlideTask(SingleObjectTask):
    """FetchSlide: a puck on a low-friction table, goals about 0.4 m further on, beyond the
    gripper's reach; success within 0.05 m (the puck may still be moving, as in Fetch)."""

    name: ClassVar[str] = "slide"
    description: ClassVar[str] = "slide a puck over a low-friction table to a goal ~0.4 m further on"
    default_episode_length: ClassVar[int] = 100
    goals_in_workspace: ClassVar[bool] = False
