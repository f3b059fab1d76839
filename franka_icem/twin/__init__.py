"""The digital twin: a TOML description of a real FR3 table, the scenes built from it, and the
4-DoF twin environment the planner simulates."""

from __future__ import annotations

from franka_icem.twin.builder import (
    add_environment,
    build_fr3_scene_spec,
    build_twin_spec,
    compile_spec,
)
from franka_icem.twin.config import (
    GoalConfig,
    GripperConfig,
    ObjectConfig,
    PhysicsConfig,
    SamplingConfig,
    ShelfConfig,
    ShelfLayer,
    TableConfig,
    TwinConfig,
    default_twin,
    load_twin,
    parse_twin,
    resolve_twin,
)
from franka_icem.twin.env import STATE_SPEC, TwinEnv

__all__ = [
    "STATE_SPEC",
    "GoalConfig",
    "GripperConfig",
    "ObjectConfig",
    "PhysicsConfig",
    "SamplingConfig",
    "ShelfConfig",
    "ShelfLayer",
    "TableConfig",
    "TwinConfig",
    "TwinEnv",
    "add_environment",
    "build_fr3_scene_spec",
    "build_twin_spec",
    "compile_spec",
    "default_twin",
    "load_twin",
    "parse_twin",
    "resolve_twin",
]
