"""The twin description of a task: the scene schema (:mod:`franka_icem.scene`) with the task's
own checks, and the default twin of every task.

Every task ships a default file ``scenes/<task>.toml`` (:func:`default_twin`); a user's own file
is read by :func:`load_twin`. Reading is strict: unknown keys, missing fields, wrong types and
out-of-range values raise :class:`~franka_icem.errors.ConfigError` naming the field, the bad value
and what is valid. The file format is documented in ``docs/tasks.md``.

This is the one module that knows both the scene schema and the task registry; the dataclasses
live in :mod:`franka_icem.scene.config` (re-exported here), beneath the tasks.
"""

from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.paths import scenes_dir
from franka_icem.scene.checks import check_twin
from franka_icem.scene.config import (
    DEFAULT_TCP_MASS,
    DEFAULT_TCP_MAX_ACCEL,
    DEFAULT_TCP_MAX_SPEED,
    HAND_MASS,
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
from franka_icem.tasks import TASK_NAMES, TASKS, check_task_name, get_task

__all__ = [
    "DEFAULT_TCP_MASS",
    "DEFAULT_TCP_MAX_ACCEL",
    "DEFAULT_TCP_MAX_SPEED",
    "HAND_MASS",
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
    "default_twin",
    "load_twin",
    "parse_twin",
    "resolve_twin",
]


def parse_twin(data: dict[str, Any], origin: str = "<twin>") -> TwinConfig:
    """Build a :class:`TwinConfig` from parsed TOML data and check it.

    Args:
        data: the TOML document as a dictionary.
        origin: file name used in error messages.

    Returns:
        The checked configuration (geometry checked by :func:`check_twin`, the task's own
        requirements by its ``check_config``).

    Raises:
        ConfigError: on any missing, unknown, mistyped or out-of-range field, naming it.
    """
    goal_tasks = frozenset(name for name, cls in TASKS.items() if cls.uses_goal_table)
    cfg = read_twin_data(data, origin, TASK_NAMES, goal_tasks)
    get_task(cfg.task).check_config(cfg, origin)
    return cfg


def load_twin(path: str | Path) -> TwinConfig:
    """Read and check a twin description from a TOML file.

    Args:
        path: the ``.toml`` file.

    Returns:
        The configuration, with ``source`` and ``source_sha256`` set.

    Raises:
        ConfigError: if the file is missing, not valid TOML, or any field is invalid.
    """
    from franka_icem.io_utils import read_input_text

    p = Path(path)
    text = read_input_text(p, "twin file", ConfigError)
    raw = text.encode("utf-8")  # the file's bytes (valid UTF-8 round-trips exactly)
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ConfigError(f"twin file {str(p)!r} is not valid TOML: {exc}") from exc
    cfg = parse_twin(data, origin=str(p))
    from dataclasses import replace

    return replace(cfg, source=p.resolve(), source_sha256=hashlib.sha256(raw).hexdigest())


def default_twin(task_name: str) -> TwinConfig:
    """The default twin of a task, ``scenes/<task_name>.toml``.

    Raises:
        ConfigError: if ``task_name`` is not a known task (the message lists the valid names).
    """
    check_task_name(task_name)
    return load_twin(scenes_dir() / f"{task_name}.toml")


def resolve_twin(task: str | None, twin: str | Path | None) -> TwinConfig:
    """The twin for a ``--task`` / ``--twin FILE`` pair of options: the file, else the default.

    Args:
        task: task name, or ``None`` to take the file's.
        twin: a twin file, or ``None`` for ``scenes/<task>.toml``.

    Raises:
        ConfigError: if neither is given, or the file is for another task than ``task``.
    """
    if twin is not None:
        cfg = load_twin(twin)
        if task is not None and task != cfg.task:
            raise ConfigError(f"--task {task!r} does not match the twin file {str(twin)!r}, which is "
                              f"for task {cfg.task!r}")
        return cfg
    if task is None:
        raise ConfigError("give --task (and optionally --twin FILE)")
    return default_twin(task)


