"""Planner settings from a TOML file (``--planner-config FILE``).

The file may hold a ``[planner]`` table with :class:`PlannerConfig` fields and a
``[planner.transfer]`` table with :class:`TransferConfig` fields, e.g.::

    [planner]
    samples = 100
    elites = 20
    horizon = 25
    noise_beta = 2.5

    [planner.transfer]
    num_transferred = 10
    elite_split = [6, 10, 4]
    alignment = "stop"

It is read with the strict reader :class:`~franka_icem.toml_reader.TomlTable`: unknown keys and
wrong types are errors naming the key (``planner.transfer.alignment``), the value and what is
valid; ranges are :class:`PlannerConfig`'s own checks.

``preset = "reference"`` in a ``[planner]`` table (``--set preset=reference``, an experiment's
``[settings]``) applies :meth:`PlannerConfig.with_preset` first; the table's other keys are set
on top of it, wherever they stand.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.io_utils import load_toml_input
from franka_icem.planners.config import PLANNER_PRESETS, PlannerConfig, TransferConfig
from franka_icem.toml_reader import TomlTable

__all__ = [
    "load_planner_config",
    "parse_planner_settings",
    "planner_config_from_dict",
    "planner_settings_table",
]


_NOTES = {"elite_split": "(integers: shifted, transferred, sampled)"}
"""What a field's value means, added to its message."""


def planner_config_from_dict(data: dict[str, Any], base: PlannerConfig | None = None,
                             origin: str = "", where: str = "planner") -> PlannerConfig:
    """Apply a ``[planner]`` table (with optional ``transfer`` sub-table) on top of ``base``.

    ``where`` is the table's path in messages (``planner.transfer.alignment``), ``origin`` what
    they start with (the file, ``--set``; empty: the caller adds its own context).
    """
    base = base or PlannerConfig()
    table = TomlTable(data, where, origin)
    return _read_planner(table, base)


def _read_planner(table: TomlTable, base: PlannerConfig) -> PlannerConfig:
    if table.has("preset"):
        base = base.with_preset(table.string("preset", choices=tuple(PLANNER_PRESETS)))
    changes = table.fields_of(PlannerConfig, skip=("transfer",))
    transfer = table.table("transfer", required=False)
    if transfer is not None:
        tchanges = transfer.fields_of(TransferConfig, notes=_NOTES)
        transfer.finish()
        changes["transfer"] = dataclasses.replace(base.transfer, **tchanges)
    table.finish()
    return dataclasses.replace(base, **changes)


def load_planner_config(path: str | Path, base: PlannerConfig | None = None) -> PlannerConfig:
    """Read planner settings from a TOML file.

    Raises:
        ConfigError: if the file is missing, not TOML, or holds an invalid setting.
    """
    path = Path(path)
    data = load_toml_input(path, "planner config file")
    root = TomlTable(data, "", str(path))
    planner = root.table("planner", required=False)
    root.finish()
    return _read_planner(planner or TomlTable({}, "planner", str(path)), base or PlannerConfig())


def parse_planner_settings(items: list[str], base: PlannerConfig) -> PlannerConfig:
    """Apply ``KEY=VALUE`` settings (the CLI's ``--set``) on top of ``base``.

    Keys are :class:`PlannerConfig` fields, ``transfer.FIELD`` for :class:`TransferConfig`, or
    ``preset`` (applied first: ``preset=reference``); values are TOML literals (``0.3``,
    ``true``, ``[6, 10, 4]``), bare words are strings (``transfer.alignment=stop``).

    Raises:
        ConfigError: for a malformed item, an unknown key or a bad value.
    """
    return planner_config_from_dict(planner_settings_table(items), base, origin="--set")


def planner_settings_table(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` settings as a ``[planner]`` table (``transfer.*`` in a ``transfer``
    sub-table), not yet checked against :class:`PlannerConfig`.

    Raises:
        ConfigError: for a malformed item.
    """
    table: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not key or not raw:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. fraction_elites_reused=0.3")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        if key.startswith("transfer."):
            table.setdefault("transfer", {})[key.removeprefix("transfer.")] = value
        else:
            table[key] = value
    return table
