"""Obstacles from a digital-twin description: table, shelf boards and posts, objects as boxes.

Object start positions are sampled per episode in most tasks; they come from the plan's
``metadata["episode"]`` (``Episode.to_dict()``: ``object_start`` rows of position and quaternion
(w, x, y, z), ``object_size``) when the plan is given, otherwise from the twin's fixed ``start``.
Objects whose start is known in neither are left out, with a logged warning.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.errors import ConfigError
from franka_icem.validation.obstacles import SceneBox

__all__ = ["obstacles_from_plan", "obstacles_from_twin", "obstacles_from_twin_config", "quat_to_matrix"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]


def quat_to_matrix(quat: Any) -> Array:
    """(3, 3) rotation of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _yaw(angle: float) -> Array:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def obstacles_from_twin_config(cfg: Any, plan: CartesianPlan | None = None) -> tuple[SceneBox, ...]:
    """Boxes of a :class:`franka_icem.twin.config.TwinConfig` (see the module docstring)."""
    t = cfg.table
    top = float(t.center[2])
    boxes = [SceneBox(name="table", kind="table",
                 position=np.array([t.center[0], t.center[1], top - 0.5 * t.size[2]]),
                 half_extents=0.5 * np.asarray(t.size, dtype=np.float64), rotation=_yaw(t.yaw))]
    if cfg.shelf is not None:
        sh = cfg.shelf
        for k, layer in enumerate(sh.layers):
            c, s = np.asarray(layer.center, dtype=np.float64), np.asarray(layer.size, dtype=np.float64)
            boxes.append(SceneBox(name=f"shelf_layer{k}", kind="shelf",
                             position=np.array([c[0], c[1], c[2] - 0.5 * s[2]]), half_extents=0.5 * s))
            post_h = c[2] - s[2] - top
            if sh.post_size > 0 and post_h > 0:
                half = 0.5 * sh.post_size
                for m, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
                    boxes.append(SceneBox(
                        name=f"shelf_layer{k}_post{m}", kind="shelf",
                        position=np.array([c[0] + sx * (0.5 * s[0] - half), c[1] + sy * (0.5 * s[1] - half),
                                           top + 0.5 * post_h]),
                        half_extents=np.array([half, half, 0.5 * post_h])))
    episode = (plan.metadata.get("episode") if plan is not None else None) or {}
    starts = episode.get("object_start")
    sizes = episode.get("object_size")
    for i, obj in enumerate(cfg.objects):
        size = np.asarray(obj.size, dtype=np.float64)
        if starts is not None and i < len(starts):
            pose = np.asarray(starts[i], dtype=np.float64)
            if sizes is not None and i < len(sizes):
                size = np.asarray(sizes[i], dtype=np.float64)
            position, rotation = pose[:3], quat_to_matrix(pose[3:7])
        elif obj.start is not None:
            position = np.array([obj.start[0], obj.start[1], top + 0.5 * size[2]])
            rotation = _yaw(obj.start[2])
        else:
            logger.warning("object %d of the twin has a sampled start and the plan does not say where it "
                           "was; it is not checked as an obstacle", i)
            continue
        boxes.append(SceneBox(name=f"object{i}", kind="object", position=position, half_extents=0.5 * size,
                         rotation=rotation, mass=float(obj.mass)))
    return tuple(boxes)


def obstacles_from_twin(path: str | Path, plan: CartesianPlan | None = None) -> tuple[SceneBox, ...]:
    """The boxes of a twin config file (TOML), in the FR3 base frame.

    Raises:
        ConfigError: when the twin config cannot be read.
    """
    try:
        from franka_icem.twin.config import load_twin
    except ImportError as exc:  # pragma: no cover - the twin stage ships with the package
        raise ConfigError(f"--twin needs franka_icem.twin.config ({exc})") from exc
    return obstacles_from_twin_config(load_twin(path), plan)


def _namespace(value: Any) -> Any:
    if isinstance(value, dict):
        return SimpleNamespace(**{k: _namespace(v) for k, v in value.items()})
    if isinstance(value, list):
        return [_namespace(v) for v in value]
    return value


def obstacles_from_plan(plan: CartesianPlan) -> tuple[SceneBox, ...] | None:
    """The scene a plan was made in, from its metadata (``metadata["twin"]``, the planner's copy
    of the twin config, and ``metadata["episode"]``), or None when the plan does not carry it.

    Raises:
        ConfigError: when the metadata holds a twin that cannot be read.
    """
    twin = plan.metadata.get("twin")
    if not isinstance(twin, dict) or "table" not in twin:
        return None
    try:
        cfg = _namespace({"shelf": None, "objects": [], **twin})
        return obstacles_from_twin_config(cfg, plan)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
        raise ConfigError(f"plan metadata 'twin' is not a twin config: {exc!r}") from exc
