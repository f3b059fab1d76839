"""Versions of the software a result was made with (for plan metadata and manifests)."""

from __future__ import annotations

import platform
from importlib import metadata

__all__ = ["software_versions"]

_PACKAGES = ("franka-icem", "mujoco", "mink", "pin", "placo", "ruckig", "toppra", "numpy")


def software_versions() -> dict[str, str]:
    """Installed versions of franka-icem and its main dependencies, plus Python."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
