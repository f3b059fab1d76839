"""The task suite: reach, push, slide, pick_and_place, stack, stack3, shelf1, shelf2.

Use :func:`get_task` to get a task by name; :data:`TASK_NAMES` lists them in order of difficulty.
"""

from __future__ import annotations

from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode, StateBatch, SuccessConfig, Task, object_distances
from franka_icem.tasks.pick_and_place import PickAndPlaceTask
from franka_icem.tasks.push import PushTask
from franka_icem.tasks.reach import ReachTask
from franka_icem.tasks.redesigned_reward import (
    RedesignedRewardConfig,
    RewardTerms,
    redesigned_reward,
    redesigned_reward_terms,
)
from franka_icem.tasks.shelf import Shelf1Task, Shelf2Task
from franka_icem.tasks.slide import SlideTask
from franka_icem.tasks.stack import Stack3Task, StackTask

__all__ = [
    "TASKS",
    "TASK_NAMES",
    "Episode",
    "PickAndPlaceTask",
    "PushTask",
    "ReachTask",
    "RedesignedRewardConfig",
    "RewardTerms",
    "Shelf1Task",
    "Shelf2Task",
    "SlideTask",
    "Stack3Task",
    "StackTask",
    "StateBatch",
    "SuccessConfig",
    "Task",
    "check_task_name",
    "get_task",
    "object_distances",
    "redesigned_reward",
    "redesigned_reward_terms",
]

TASKS: dict[str, type[Task]] = {
    cls.name: cls
    for cls in (ReachTask, PushTask, SlideTask, PickAndPlaceTask, StackTask, Stack3Task,
                Shelf1Task, Shelf2Task)
}
"""Task classes by name."""

TASK_NAMES: tuple[str, ...] = tuple(TASKS)
"""Names of all tasks, simplest first."""


def check_task_name(name: object, prefix: str = "") -> str:
    """The one check of a task name.

    Args:
        name: the name to check.
        prefix: put before the message (e.g. the file and field it came from, with ``": "``).

    Returns:
        ``name``, a key of :data:`TASKS`.

    Raises:
        ConfigError: if ``name`` is not a task, listing the valid names.
    """
    if not isinstance(name, str) or name not in TASKS:
        raise ConfigError(f"{prefix}unknown task {name!r}; valid: {', '.join(TASK_NAMES)}")
    return name


def get_task(name: str, **kwargs: Any) -> Task:
    """A task instance by name.

    Args:
        name: one of :data:`TASK_NAMES`.
        **kwargs: passed to the task's constructor (``success_config``; for stack and shelf
            tasks also ``redesigned`` and ``redesigned_smooth``, each a
            :class:`RedesignedRewardConfig`).

    Raises:
        ConfigError: if ``name`` is unknown (the message lists the valid names).
    """
    return TASKS[check_task_name(name)](**kwargs)
