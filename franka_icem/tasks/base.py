"""Task, Episode and StateBatch: what every task of the suite shares.

A :class:`Task` samples an :class:`Episode` (object starts and goals) from a seed, and scores
states. States come as a :class:`StateBatch` with arbitrary leading dimensions, e.g. ``(n, h)``
for a population of ``n`` candidate rollouts of ``h`` steps, decoded from recorded
``qpos``/``qvel`` arrays by :meth:`franka_icem.twin.env.TwinEnv.decode`. Rewards and success
tests are pure numpy over those leading dimensions: the planner calls them millions of times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

if TYPE_CHECKING:
    from franka_icem.scene.config import GoalConfig, TwinConfig

__all__ = ["Episode", "StateBatch", "SuccessConfig", "Task", "object_distances"]

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class StateBatch:
    """Task-relevant state of many twin states at once; ``...`` is any leading shape.

    Attributes:
        tcp: (..., 3) [m] TCP position in the FR3 base frame.
        finger_width: (...,) [m] opening between the fingers.
        objects_pos: (..., n_obj, 3) [m] object centres.
        objects_quat: (..., n_obj, 4) [-] object orientations (w, x, y, z).
        objects_linvel: (..., n_obj, 3) [m/s] object linear velocities (world frame).
        tcp_vel: (..., 3) [m/s] TCP velocity.
        objects_angvel: (..., n_obj, 3) [rad/s] object angular velocities (None where the source
            does not record them).
    """

    tcp: Array
    finger_width: Array
    objects_pos: Array
    objects_quat: Array
    objects_linvel: Array
    tcp_vel: Array
    objects_angvel: Array | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """The leading shape ``...``."""
        return tuple(self.finger_width.shape)

    @property
    def n_objects(self) -> int:
        """Number of objects."""
        return int(self.objects_pos.shape[-2])


@dataclass(frozen=True)
class Episode:
    """One seeded episode of a task: where everything starts and where it must go.

    Attributes:
        task: task name.
        seed: the seed it was sampled from (``None`` if built by hand).
        gripper_start: (3,) [m] TCP start.
        gripper_start_width: finger opening at the start [m].
        object_start: (n_obj, 7) object start poses: position [m] and quaternion (w, x, y, z).
        object_size: (n_obj, 3) [m] object extents (box edges; cylinder diameter, diameter, height).
        goals: (n_goal, 3) [m] goal centres: one per object, or the TCP goal for ``reach``.
        layers: shelf layer of each goal (shelf tasks), else empty.
        extras: anything else a task records (e.g. which goals are in the air).
    """

    task: str
    seed: int | None
    gripper_start: Array
    gripper_start_width: float
    object_start: Array
    object_size: Array
    goals: Array
    layers: tuple[int, ...] = ()
    extras: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, cols in (("gripper_start", None), ("object_start", 7), ("object_size", 3),
                           ("goals", 3)):
            arr = np.array(getattr(self, name), dtype=np.float64)
            if cols is None and arr.shape != (3,):
                raise ConfigError(f"Episode.{name} must have shape (3,), got {arr.shape}")
            if cols is not None:
                if arr.size == 0:
                    arr = arr.reshape(0, cols)
                if arr.ndim != 2 or arr.shape[1] != cols:
                    raise ConfigError(f"Episode.{name} must have shape (n, {cols}), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"Episode.{name} contains NaN or inf")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.object_size.shape[0] != self.object_start.shape[0]:
            raise ConfigError(f"Episode.object_size has {self.object_size.shape[0]} rows, "
                              f"object_start has {self.object_start.shape[0]}")

    @property
    def n_objects(self) -> int:
        """Number of objects."""
        return int(self.object_start.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy (for plan metadata)."""
        return {
            "task": self.task,
            "seed": self.seed,
            "gripper_start": self.gripper_start.tolist(),
            "gripper_start_width": self.gripper_start_width,
            "object_start": self.object_start.tolist(),
            "object_size": self.object_size.tolist(),
            "goals": self.goals.tolist(),
            "layers": list(self.layers),
            "extras": dict(self.extras),
        }


@dataclass(frozen=True)
class SuccessConfig:
    """Success test of a task (Fetch thresholds).

    Attributes:
        threshold: largest distance [m] of each object (or the TCP for ``reach``) from its goal.
        require_rest: also require every object to be at rest and released.
        rest_speed: largest object speed [m/s] that counts as at rest.
        release_margin: the fingers count as released from an object when open at least this much
            [m] wider than the object's widest horizontal extent ...
        release_distance: ... or when the TCP is farther than this [m] from the object's centre.
    """

    threshold: float = 0.05
    require_rest: bool = False
    rest_speed: float = 0.05
    release_margin: float = 0.004
    release_distance: float = 0.08


def object_distances(states: StateBatch, goals: Array) -> Array:
    """Distances of every object from its goal.

    Args:
        states: the states, leading shape ``...``.
        goals: (n_obj, 3) [m] goals.

    Returns:
        (..., n_obj) [m].
    """
    return np.linalg.norm(states.objects_pos - goals, axis=-1)


class Task:
    """A task of the suite. Subclasses set the class attributes and implement the methods.

    Attributes:
        name: registry name.
        description: one line for ``franka-icem tasks``.
        n_objects: how many objects the twin must hold.
        needs_shelf: whether the twin needs a shelf (with at least ``n_objects`` layers).
        uses_goal_table: whether the twin file has a [goals] table (shelf tasks draw their goals
            on the layers and must not have one).
        default_episode_length: control steps of an episode.
        reward_kinds: reward names accepted by :meth:`reward`; the first is the default.
        success_config: thresholds of :meth:`success`.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    n_objects: ClassVar[int] = 0
    needs_shelf: ClassVar[bool] = False
    uses_goal_table: ClassVar[bool] = True
    default_episode_length: ClassVar[int] = 50
    reward_kinds: ClassVar[tuple[str, ...]] = ("dense", "sparse")

    def __init__(self, success_config: SuccessConfig | None = None) -> None:
        self.success_config = success_config or self.default_success_config()

    @classmethod
    def default_success_config(cls) -> SuccessConfig:
        """The task's default success thresholds."""
        return SuccessConfig()

    # -- configuration --------------------------------------------------------------------------
    def check_config(self, cfg: TwinConfig, origin: str = "<twin>") -> None:
        """Check that a twin description fits this task.

        Raises:
            ConfigError: naming the mismatch.
        """
        if cfg.n_objects != self.n_objects:
            raise ConfigError(
                f"{origin}: task {self.name!r} needs exactly {self.n_objects} object(s) "
                f"([[objects]] tables), the twin has {cfg.n_objects}")
        if self.needs_shelf:
            if cfg.shelf is None:
                raise ConfigError(f"{origin}: task {self.name!r} needs a [shelf] with at least "
                                  f"{self.n_objects} layer(s)")
            if len(cfg.shelf.layers) < self.n_objects:
                raise ConfigError(
                    f"{origin}: task {self.name!r} places {self.n_objects} object(s) on different "
                    f"layers; the shelf has {len(cfg.shelf.layers)} layer(s)")
        if self.uses_goal_table and cfg.goals is None:
            raise ConfigError(f"{origin}: task {self.name!r} needs a [goals] table")
        if not self.uses_goal_table and cfg.goals is not None:
            raise ConfigError(f"{origin}: task {self.name!r} draws its goals on the shelf layers; "
                              "remove the [goals] table")
        fixed = cfg.goals.fixed if cfg.goals is not None else None
        if fixed is not None and len(fixed) != self.n_goals:
            raise ConfigError(f"{origin}: field 'goals.fixed' has {len(fixed)} goal(s); task "
                              f"{self.name!r} needs {self.n_goals}")

    @staticmethod
    def goal_config(cfg: TwinConfig, origin: str = "<twin>") -> GoalConfig:
        """The twin's [goals] table, which every task but the shelf tasks needs."""
        if cfg.goals is None:
            raise ConfigError(f"{origin}: task {cfg.task!r} needs a [goals] table")
        return cfg.goals

    @property
    def n_goals(self) -> int:
        """Number of goals of an episode (one per object; ``reach`` has one TCP goal)."""
        return self.n_objects

    # -- episodes -------------------------------------------------------------------------------
    def sample_episode(self, rng: np.random.Generator, cfg: TwinConfig,
                       seed: int | None = None) -> Episode:
        """Draw object starts and goals.

        Args:
            rng: the random source; the same generator state gives the same episode.
            cfg: the twin description.
            seed: recorded in the episode (the seed ``rng`` was made from), if known.
        """
        raise NotImplementedError

    def _object_episode(self, cfg: TwinConfig, seed: int | None, object_start: Array, goals: Array,
                        layers: tuple[int, ...] = (), extras: Mapping[str, Any] | None = None) -> Episode:
        """An episode of this task with the twin's gripper start and object sizes."""
        from franka_icem.tasks.sampling import object_sizes

        return Episode(
            task=self.name,
            seed=seed,
            gripper_start=np.array(cfg.gripper.start),
            gripper_start_width=cfg.gripper.start_width,
            object_start=object_start,
            object_size=object_sizes(cfg),
            goals=goals,
            layers=layers,
            extras=dict(extras or {}),
        )

    # -- scoring --------------------------------------------------------------------------------
    def reward(self, states: StateBatch, episode: Episode, kind: str = "dense") -> Array:
        """Reward of every state, shape ``states.shape``; higher is better.

        Raises:
            ConfigError: if ``kind`` is not in :attr:`reward_kinds`.
        """
        self._check_kind(kind)
        if kind == "sparse":
            return self.success(states, episode).astype(np.float64) - 1.0
        return self._reward(states, episode, kind)

    def _reward(self, states: StateBatch, episode: Episode, kind: str) -> Array:
        raise NotImplementedError

    def success(self, states: StateBatch, episode: Episode) -> BoolArray:
        """Whether each state solves the task, shape ``states.shape``."""
        sc = self.success_config
        ok = np.all(object_distances(states, episode.goals) <= sc.threshold, axis=-1)
        if sc.require_rest:
            ok &= self.at_rest_and_released(states, episode)
        return np.asarray(ok)

    def at_rest_and_released(self, states: StateBatch, episode: Episode) -> BoolArray:
        """Every object slower than ``rest_speed`` and not held by the fingers."""
        sc = self.success_config
        # widest horizontal extent: fingers open beyond it cannot be squeezing the object
        grasp_width = np.max(episode.object_size[:, :2], axis=-1)
        speed = np.linalg.norm(states.objects_linvel, axis=-1)
        open_wide = states.finger_width[..., None] >= grasp_width + sc.release_margin
        far = np.linalg.norm(states.objects_pos - states.tcp[..., None, :], axis=-1) > sc.release_distance
        return np.asarray(np.all((speed <= sc.rest_speed) & (open_wide | far), axis=-1))

    def _check_kind(self, kind: str) -> None:
        if kind not in self.reward_kinds:
            raise ConfigError(f"task {self.name!r} has no reward kind {kind!r}; valid kinds: "
                              f"{', '.join(self.reward_kinds)}")

    def summary(self) -> dict[str, Any]:
        """Name, description and defaults, for listings."""
        sc = self.success_config
        return {
            "name": self.name,
            "description": self.description,
            "objects": self.n_objects,
            "episode_length": self.default_episode_length,
            "reward_kinds": list(self.reward_kinds),
            "success_threshold": sc.threshold,
            "requires_rest": sc.require_rest,
        }
