"""Obstacles the arm must not touch: boxes in the FR3 base frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = ["SceneBox", "default_scene_boxes"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SceneBox:
    """An axis-aligned-in-its-own-frame box.

    Attributes:
        name: obstacle name (used in reports).
        kind: ``"table"``, ``"shelf"`` or ``"object"``; objects can be grasped and carried.
        position: (3,) [m] centre in the FR3 base frame.
        rotation: (3, 3) [-] orientation in the FR3 base frame.
        half_extents: (3,) [m] half sizes along the box's own axes.
        mass: [kg] (objects: the payload while held).
    """

    name: str
    kind: Literal["table", "shelf", "object"]
    position: Array
    half_extents: Array
    rotation: Array = field(default_factory=lambda: np.eye(3))
    mass: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("table", "shelf", "object"):
            raise ConfigError(f"obstacle kind must be table, shelf or object, got {self.kind!r}")
        pos = np.asarray(self.position, dtype=np.float64)
        half = np.asarray(self.half_extents, dtype=np.float64)
        rot = np.asarray(self.rotation, dtype=np.float64)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ConfigError(
                f"obstacle {self.name!r}: position must be 3 finite numbers, got {self.position!r}"
            )
        if half.shape != (3,) or not np.all(half > 0):
            raise ConfigError(f"obstacle {self.name!r}: half_extents must be 3 positive numbers [m], "
                              f"got {self.half_extents!r}")
        if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
            raise ConfigError(f"obstacle {self.name!r}: rotation must be a 3x3 rotation matrix")
        if not (np.isfinite(self.mass) and self.mass >= 0):
            raise ConfigError(f"obstacle {self.name!r}: mass must be >= 0 kg, got {self.mass!r}")
        for name, arr in (("position", pos), ("half_extents", half), ("rotation", rot)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def transform(self) -> Array:
        """(4, 4) pose in the FR3 base frame."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.position
        return out

    def to_dict(self) -> dict[str, object]:
        """Plain-Python copy."""
        return {"name": self.name, "kind": self.kind, "position": self.position.tolist(),
                "half_extents": self.half_extents.tolist(), "rotation": self.rotation.tolist(),
                "mass": self.mass}


def default_scene_boxes() -> tuple[SceneBox, ...]:
    """A table top at z = 0 under the robot (2 m x 2 m, 5 cm thick), when no scene is given."""
    return (SceneBox(name="table", kind="table", position=np.array([0.0, 0.0, -0.025]),
                half_extents=np.array([1.0, 1.0, 0.025])),)
