"""Where gymnasium-robotics' Fetch MuJoCo assets are (the ``fetch`` extra installs them).

Only the files are used: the package is located without importing it (its env classes do not
construct on mujoco 4; the assets load).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from franka_icem.errors import ConfigError

__all__ = ["fetch_assets_dir", "gymnasium_robotics_version"]


def fetch_assets_dir() -> Path:
    """The directory of gymnasium-robotics' ``envs/assets/fetch/*.xml``.

    Raises:
        ConfigError: gymnasium-robotics is not installed (``pip install -e ".[fetch]"``).
    """
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError("the Fetch tasks need gymnasium-robotics' MuJoCo assets: "
                          "pip install -e \".[fetch]\" (or pip install gymnasium-robotics)")
    root = Path(next(iter(spec.submodule_search_locations)))
    path = root / "envs" / "assets" / "fetch"
    if not (path / "push.xml").is_file():
        raise ConfigError(f"gymnasium-robotics at {str(root)!r} has no Fetch assets under {str(path)!r}")
    return path


def gymnasium_robotics_version() -> str:
    """The installed gymnasium-robotics version ('' if absent)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gymnasium-robotics")
    except PackageNotFoundError:
        return ""
