"""``push``: push a block along the table to a goal on the table (FetchPush)."""

from __future__ import annotations

from typing import ClassVar

from franka_icem.tasks.single_object import SingleObjectTask

__all__ = ["PushTask"]


class PushTask(SingleObjectTask):
    """FetchPush: one 5 cm block and a goal on the table, success within 0.05 m."""

    name: ClassVar[str] = "push"
    description: ClassVar[str] = "push a block across the table to a goal on the table"
    default_episode_length: ClassVar[int] = 100
