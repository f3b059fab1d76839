"""Box obstacles (table, shelf) that the IK keeps the arm away from."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = ["BoxObstacle", "default_obstacles", "obstacles_from_dicts"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BoxObstacle:
    """A box in the FR3 base frame.

    Attributes:
        name: unique name (used for the geom / link added to the IK model).
        pos: (3,) [m] centre.
        quat: (4,) [-] orientation, unit quaternion (w, x, y, z).
        half_size: (3,) [m] half extents along the box's own axes.
    """

    name: str
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ConfigError(f"obstacle name must be a non-empty identifier, got {self.name!r}")
        pos = np.asarray(self.pos, dtype=np.float64)
        half = np.asarray(self.half_size, dtype=np.float64)
        quat = np.asarray(self.quat, dtype=np.float64)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ConfigError(f"obstacle {self.name!r}: pos must be 3 finite numbers, got {self.pos!r}")
        if half.shape != (3,) or not np.all(np.isfinite(half)) or np.any(half <= 0):
            raise ConfigError(
                f"obstacle {self.name!r}: half_size must be 3 positive numbers, got {self.half_size!r}"
            )
        if quat.shape != (4,) or not np.all(np.isfinite(quat)) or abs(np.linalg.norm(quat) - 1) > 1e-6:
            raise ConfigError(f"obstacle {self.name!r}: quat must be a unit quaternion, got {self.quat!r}")
        object.__setattr__(self, "pos", tuple(float(x) for x in pos))
        object.__setattr__(self, "half_size", tuple(float(x) for x in half))
        object.__setattr__(self, "quat", tuple(float(x) for x in quat))

    def rotation(self) -> Array:
        """(3, 3) rotation matrix of ``quat``."""
        w, x, y, z = self.quat
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])

    def signed_distance(self, points: Array) -> Array:
        """Signed distance [m] of ``points`` (N, 3) from the box surface (< 0 inside)."""
        local = (np.asarray(points, dtype=np.float64) - np.asarray(self.pos)) @ self.rotation()
        d = np.abs(local) - np.asarray(self.half_size)
        outside = np.linalg.norm(np.maximum(d, 0.0), axis=-1)
        inside = np.minimum(np.max(d, axis=-1), 0.0)
        return np.asarray(outside + inside)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {"name": self.name, "pos": list(self.pos), "half_size": list(self.half_size),
                "quat": list(self.quat)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BoxObstacle:
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(name=str(data["name"]), pos=tuple(data["pos"]),
                       half_size=tuple(data["half_size"]),
                       quat=tuple(data.get("quat", (1.0, 0.0, 0.0, 0.0))))
        except KeyError as exc:
            raise ConfigError(f"obstacle is missing the field {exc.args[0]!r}") from exc


def default_obstacles(table_height: float = 0.0) -> tuple[BoxObstacle, ...]:
    """The default scene: a 1.6 m x 1.6 m table whose top is at ``table_height`` [m].

    The robot base stands on the table at the origin; the table extends 1.2 m in front of it
    and 0.4 m behind.
    """
    return (BoxObstacle(name="table", pos=(0.4, 0.0, table_height - 0.025),
                        half_size=(0.8, 0.8, 0.025)),)


def obstacles_from_dicts(items: Sequence[dict[str, Any]]) -> tuple[BoxObstacle, ...]:
    """Obstacles from JSON-like dictionaries (see :meth:`BoxObstacle.to_dict`).

    Raises:
        ConfigError: on a bad entry or a repeated name.
    """
    out = tuple(BoxObstacle.from_dict(item) for item in items)
    names = [o.name for o in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"obstacle names must be unique, got {names}")
    return out
