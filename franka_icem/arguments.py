"""Argument checks shared by the stages' config dataclasses (one copy of each rule)."""

from __future__ import annotations

import numpy as np

from franka_icem.errors import ConfigError

__all__ = ["check_positive"]


def check_positive(name: str, value: float) -> None:
    """Check that a setting is a finite number > 0.

    Args:
        name: the setting's name, for the message.
        value: its value.

    Raises:
        ConfigError: naming the setting and the bad value.
    """
    if not (np.isfinite(value) and value > 0.0):
        raise ConfigError(f"{name} must be a positive number, got {value!r}")
