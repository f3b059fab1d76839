"""Obstacles from a digital-twin description (table, shelf, objects as boxes)."""

from __future__ import annotations

from pathlib import Path

from franka_icem.errors import ConfigError
from franka_icem.validation.obstacles import Box

__all__ = ["obstacles_from_twin"]


def obstacles_from_twin(path: str | Path) -> tuple[Box, ...]:
    """The boxes of a twin config file, in the FR3 base frame.

    Raises:
        ConfigError: when the twin config cannot be read.
    """
    try:
        from franka_icem.twin.config import load_twin
    except ImportError as exc:
        raise ConfigError(
            "--twin needs franka_icem.twin.config.load_twin, which this installation lacks"
        ) from exc
    raise ConfigError(f"cannot turn twin config {str(path)!r} into obstacles yet ({load_twin!r})")
