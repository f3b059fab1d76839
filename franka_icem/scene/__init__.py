"""The scene schema: what a twin description holds, how it is read from TOML and its geometry
checks. Beneath the tasks (it imports nothing from them); :mod:`franka_icem.twin.config` adds the
per-task checks and the default twins."""

from __future__ import annotations

from franka_icem.scene.checks import check_twin
from franka_icem.scene.config import (
    OBJECT_SHAPES,
    GoalConfig,
    GripperConfig,
    ObjectConfig,
    PhysicsConfig,
    SamplingConfig,
    ShelfConfig,
    ShelfLayer,
    TableConfig,
    TwinConfig,
)
from franka_icem.scene.reader import read_twin_data

__all__ = [
    "OBJECT_SHAPES",
    "GoalConfig",
    "GripperConfig",
    "ObjectConfig",
    "PhysicsConfig",
    "SamplingConfig",
    "ShelfConfig",
    "ShelfLayer",
    "TableConfig",
    "TwinConfig",
    "check_twin",
    "read_twin_data",
]
