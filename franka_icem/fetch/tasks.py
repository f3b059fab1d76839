"""The three Fetch tasks of the paper (and of the iCEM reference), as gymnasium-robotics defines
them: ``FetchPush``, ``FetchPickAndPlace``, ``FetchSlide`` (v4, MuJoCo bindings)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from franka_icem.errors import ConfigError

__all__ = ["FETCH_TASKS", "FETCH_TASK_NAMES", "FetchTaskSpec", "get_fetch_task"]

_ARM_START = {"robot0:slide0": 0.405, "robot0:slide1": 0.48, "robot0:slide2": 0.0}


@dataclass(frozen=True)
class FetchTaskSpec:
    """One Fetch task's constants (the arguments of gymnasium-robotics' ``MujocoFetchEnv``).

    Attributes:
        name: franka-icem's task name (``fetch_push``, ...).
        gym_id: the gymnasium id it reproduces.
        xml: model file under the Fetch assets.
        block_gripper: fingers held closed (reset to 0 after every step; the 4th action is ignored).
        gripper_extra_height: [m] added to the gripper's start height.
        target_in_the_air: goals above the table in half the episodes.
        target_offset: (3,) [m] added to sampled goals.
        obj_range: [m] half width of the object's start offset from the gripper (x, y).
        target_range: [m] half width of the goal's offset from the gripper.
        distance_threshold: [m] success: object within this of the goal.
        initial_qpos: joint name -> start position (before the gripper is moved into place).
        n_substeps: physics steps per control step (2 ms each: 25 Hz).
        max_episode_steps: gym's time limit [control steps].
    """

    name: str
    gym_id: str
    xml: str
    block_gripper: bool
    gripper_extra_height: float
    target_in_the_air: bool
    target_offset: tuple[float, float, float]
    obj_range: float
    target_range: float
    distance_threshold: float
    initial_qpos: dict[str, float | tuple[float, ...]] = field(default_factory=dict)
    n_substeps: int = 20
    max_episode_steps: int = 50

    @property
    def offset(self) -> np.ndarray:
        """(3,) [m] ``target_offset`` as an array."""
        return np.asarray(self.target_offset, dtype=np.float64)


FETCH_TASKS: dict[str, FetchTaskSpec] = {
    "fetch_push": FetchTaskSpec(
        "fetch_push", "FetchPush-v4", "push.xml", block_gripper=True, gripper_extra_height=0.0,
        target_in_the_air=False, target_offset=(0.0, 0.0, 0.0), obj_range=0.15, target_range=0.15,
        distance_threshold=0.05,
        initial_qpos={**_ARM_START, "object0:joint": (1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0)}),
    "fetch_pick_and_place": FetchTaskSpec(
        "fetch_pick_and_place", "FetchPickAndPlace-v4", "pick_and_place.xml", block_gripper=False,
        gripper_extra_height=0.2, target_in_the_air=True, target_offset=(0.0, 0.0, 0.0),
        obj_range=0.15, target_range=0.15, distance_threshold=0.05,
        initial_qpos={**_ARM_START, "object0:joint": (1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0)}),
    "fetch_slide": FetchTaskSpec(
        "fetch_slide", "FetchSlide-v4", "slide.xml", block_gripper=True, gripper_extra_height=-0.02,
        target_in_the_air=False, target_offset=(0.4, 0.0, 0.0), obj_range=0.1, target_range=0.3,
        distance_threshold=0.05,
        initial_qpos={"robot0:slide0": 0.05, "robot0:slide1": 0.48, "robot0:slide2": 0.0,
                      "object0:joint": (1.7, 1.1, 0.41, 1.0, 0.0, 0.0, 0.0)}),
}
"""The Fetch tasks by franka-icem name (numbers from gymnasium_robotics/envs/fetch/*.py, 1.4.2)."""

FETCH_TASK_NAMES = tuple(FETCH_TASKS)


def get_fetch_task(name: str) -> FetchTaskSpec:
    """The task called ``name``.

    Raises:
        ConfigError: for an unknown name (the valid ones are listed).
    """
    if name not in FETCH_TASKS:
        raise ConfigError(f"unknown Fetch task {name!r}; valid: {', '.join(FETCH_TASK_NAMES)}")
    return FETCH_TASKS[name]
