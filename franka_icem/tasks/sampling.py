"""Seeded start and goal sampling with the Fetch / construction-env separation rules.

Every function takes a :class:`numpy.random.Generator`; the same generator state gives the same
draw. Rules (see :class:`~franka_icem.scene.config.SamplingConfig`):

- object starts stand on the table at yaw 0 (or at their fixed ``start``), inside their region;
- each start is at least ``min_gripper_distance`` (xy) from the gripper start (Fetch: 0.1 m);
- starts are at least ``max(min_object_distance, r_i + r_j + 5 mm)`` apart (construction env:
  0.06 m; the footprint term ``r`` keeps objects from overlapping);
- each start is at least ``min_goal_distance`` (xy) from every on-table goal and outside the
  ``goal_keepout`` rectangle around it, outside the ``object_keepout`` rectangle around every
  other start, and not under a shelf board.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

if TYPE_CHECKING:
    from franka_icem.scene.config import GoalConfig, ObjectConfig, TwinConfig

__all__ = [
    "FOOTPRINT_CLEARANCE",
    "MAX_SEED",
    "check_seed",
    "object_sizes",
    "rest_height",
    "sample_goal_xy",
    "sample_lift",
    "sample_object_starts",
    "yaw_quat",
]

Array = NDArray[np.float64]

FOOTPRINT_CLEARANCE = 0.005
"""Extra gap [m] between two objects' footprint circles."""

MAX_SEED = 2**63 - 1
"""Largest episode or planner seed (seeds are stored as 64-bit integers in results files)."""


def check_seed(value: object, name: str = "seed") -> int:
    """``value`` if it is a valid seed: an integer in ``[0, MAX_SEED]``.

    Raises:
        ConfigError: naming the option and the valid range.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{name} must be an integer in [0, 2^63 - 1], got {value!r}")
    return int(value)


def yaw_quat(yaw: float) -> Array:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` [rad] about z."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def rest_height(cfg: TwinConfig, obj: ObjectConfig) -> float:
    """Height [m] of an object's centre when it stands on the table."""
    return cfg.table.top_z + obj.half_height


def object_sizes(cfg: TwinConfig) -> Array:
    """(n_obj, 3) [m] object extents."""
    return np.array([o.size for o in cfg.objects], dtype=np.float64).reshape(-1, 3)


def sample_goal_xy(rng: np.random.Generator, goals: GoalConfig) -> Array:
    """A goal xy (2,) [m], uniform in the goal region."""
    return rng.uniform(goals.low, goals.high)


def sample_lift(rng: np.random.Generator, goals: GoalConfig) -> float:
    """Lift [m] of a goal above its resting height: ``U(height)`` with ``air_probability``, else 0.

    Two draws are always made, so the generator advances the same way whatever the outcome.
    """
    u = rng.uniform()
    lift = rng.uniform(*goals.height)
    return float(lift) if u < goals.air_probability else 0.0


def sample_object_starts(
    rng: np.random.Generator,
    cfg: TwinConfig,
    goals_xy: Array | None = None,
) -> Array:
    """Start poses of all objects under the separation rules.

    Args:
        rng: random source.
        cfg: the twin description.
        goals_xy: (k, 2) [m] on-table goal positions the starts must keep away from.

    Returns:
        (n_obj, 7) start poses: centre [m] and quaternion (w, x, y, z).

    Raises:
        ConfigError: if no arrangement satisfies the rules within ``sampling.max_tries`` draws
            (regions too small for the separation distances).
    """
    s = cfg.sampling
    n = cfg.n_objects
    out = np.zeros((n, 7))
    if n == 0:
        return out
    gxy = np.zeros((0, 2)) if goals_xy is None else np.asarray(goals_xy, dtype=np.float64).reshape(-1, 2)
    grip = np.asarray(cfg.gripper.start[:2])
    layers = cfg.shelf.layers if cfg.shelf is not None else ()
    keepout = np.asarray(s.goal_keepout)
    apart = np.asarray(s.object_keepout)
    for _ in range(s.max_tries):
        xy = np.zeros((n, 2))
        yaw = np.zeros(n)
        ok = True
        for i, obj in enumerate(cfg.objects):
            if obj.start is not None:
                xy[i] = obj.start[:2]
                yaw[i] = obj.start[2]
            else:
                assert obj.start_low is not None and obj.start_high is not None
                xy[i] = rng.uniform(obj.start_low, obj.start_high)
                if np.linalg.norm(xy[i] - grip) < s.min_gripper_distance:
                    ok = False
                if gxy.size and np.min(np.linalg.norm(gxy - xy[i], axis=-1)) < s.min_goal_distance:
                    ok = False
                if gxy.size and np.any(np.all(np.abs(gxy - xy[i]) < keepout, axis=-1)):
                    ok = False
                if any(layer.contains_xy(xy[i], margin=-obj.footprint_radius) for layer in layers):
                    ok = False
            for j in range(i):
                need = max(s.min_object_distance,
                           obj.footprint_radius + cfg.objects[j].footprint_radius + FOOTPRINT_CLEARANCE)
                if np.linalg.norm(xy[i] - xy[j]) < need or np.all(np.abs(xy[i] - xy[j]) < apart):
                    ok = False
            if not ok:
                break
        if ok:
            for i, obj in enumerate(cfg.objects):
                out[i, :2] = xy[i]
                out[i, 2] = rest_height(cfg, obj)
                out[i, 3:] = yaw_quat(float(yaw[i]))
            return out
    raise ConfigError(
        f"cannot place {n} object(s) for task {cfg.task!r} within {s.max_tries} tries: the start "
        f"regions are too small for min_gripper_distance = {s.min_gripper_distance:g} m, "
        f"min_object_distance = {s.min_object_distance:g} m, min_goal_distance = "
        f"{s.min_goal_distance:g} m, goal_keepout = {list(s.goal_keepout)} m and object_keepout = "
        f"{list(s.object_keepout)} m (or the fixed starts "
        "break these rules)")
