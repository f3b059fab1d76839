"""``pick_and_place``: pick a block up and place it at a goal, half of them in the air."""

from __future__ import annotations

from typing import ClassVar

from franka_icem.tasks.single_object import SingleObjectTask

__all__ = ["PickAndPlaceTask"]


class PickAndPlaceTask(SingleObjectTask):
    """FetchPickAndPlace: one block; half of the goals in the air (``goals.air_probability``),
    success within 0.05 m (an in-air goal counts while the block is held there)."""

    name: ClassVar[str] = "pick_and_place"
    description: ClassVar[str] = "pick a block and place it at a goal (half of the goals in the air)"
    default_episode_length: ClassVar[int] = 100
