"""Where the project's data directories live.

In a source checkout (``pip install -e .``) the directories ``robots/``, ``scenes/`` and
``trajectories/`` sit beside the package. A wheel install carries ``robots/`` and ``scenes/`` in
``franka_icem/_data``. ``FRANKA_ICEM_ROOT`` overrides both.
"""

from __future__ import annotations

import os
from pathlib import Path

from franka_icem.errors import ModelError

__all__ = ["data_dir", "fr3_dir", "project_root", "scenes_dir", "trajectories_dir"]

_PACKAGE_DIR = Path(__file__).resolve().parent


def project_root() -> Path:
    """Directory that holds ``robots/`` and ``scenes/``."""
    env = os.environ.get("FRANKA_ICEM_ROOT")
    if env:
        return Path(env)
    checkout = _PACKAGE_DIR.parent
    if (checkout / "robots").is_dir() or (checkout / "scenes").is_dir():
        return checkout
    return _PACKAGE_DIR / "_data"


def data_dir(name: str) -> Path:
    """A data directory by name, raising :class:`ModelError` when it is missing."""
    path = project_root() / name
    if not path.is_dir():
        raise ModelError(f"data directory {str(path)!r} does not exist (set FRANKA_ICEM_ROOT)")
    return path


def fr3_dir() -> Path:
    """``robots/fr3``: the FR3 model files."""
    return data_dir("robots") / "fr3"


def scenes_dir() -> Path:
    """``scenes/``: the default twin descriptions of every task."""
    return data_dir("scenes")


def trajectories_dir() -> Path:
    """``trajectories/`` in the working directory (created on demand by writers)."""
    env = os.environ.get("FRANKA_ICEM_TRAJECTORIES")
    return Path(env) if env else Path.cwd() / "trajectories"
