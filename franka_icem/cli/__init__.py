"""The ``franka-icem`` command line: a thin typer layer over the library.

Each command group lives in its own module and registers itself on :data:`app`; every command
parses options into the library's config dataclasses and calls one library function.
"""

from __future__ import annotations

import os

# Offscreen rendering without a display (Mesa's EGL works without a GPU); must be set before the
# first import of mujoco, which the command modules below trigger.
os.environ.setdefault("MUJOCO_GL", "egl")

from franka_icem.cli import execute as _execute  # noqa: F401  (registers commands)
from franka_icem.cli import experiment as _experiment  # noqa: F401
from franka_icem.cli import export as _export  # noqa: F401
from franka_icem.cli import ik as _ik  # noqa: F401
from franka_icem.cli import info as _info  # noqa: F401
from franka_icem.cli import model as _model  # noqa: F401
from franka_icem.cli import pipeline as _pipeline  # noqa: F401
from franka_icem.cli import plan as _plan  # noqa: F401
from franka_icem.cli import replay as _replay  # noqa: F401
from franka_icem.cli import robustness as _robustness  # noqa: F401
from franka_icem.cli import sim_robot as _sim_robot  # noqa: F401
from franka_icem.cli import tasks as _tasks  # noqa: F401
from franka_icem.cli import transfer as _transfer  # noqa: F401
from franka_icem.cli import validate as _validate  # noqa: F401
from franka_icem.cli._app import app, main

__all__ = ["app", "main"]
