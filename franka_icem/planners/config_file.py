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

Unknown keys and wrong types are errors naming the key, the value and what is valid.
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.io_utils import load_toml_input
from franka_icem.planners.config import PlannerConfig, TransferConfig

__all__ = [
    "load_planner_config",
    "parse_planner_settings",
    "planner_config_from_dict",
    "planner_settings_table",
]


def _coerce(cls: type, table: dict[str, Any], where: str) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key not in names:
            raise ConfigError(
                f"unknown key {where}.{key}; valid keys: {', '.join(sorted(names))}"
            )
        hint = hints[key]
        if hint is bool and not isinstance(value, bool):
            raise ConfigError(f"{where}.{key} must be true or false, got {value!r}")
        if hint is int and (not isinstance(value, int) or isinstance(value, bool)):
            raise ConfigError(f"{where}.{key} must be an integer, got {value!r}")
        if hint is float:
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ConfigError(f"{where}.{key} must be a number, got {value!r}")
            value = float(value)
        if key == "elite_split" and value is not None:
            if not isinstance(value, list) or len(value) != 3:
                raise ConfigError(
                    f"{where}.{key} must be a list of three integers [shifted, transferred, "
                    f"sampled], got {value!r}"
                )
            value = tuple(value)
        out[key] = value
    return out


def planner_config_from_dict(data: dict[str, Any], base: PlannerConfig | None = None) -> PlannerConfig:
    """Apply a ``[planner]`` table (with optional ``transfer`` sub-table) on top of ``base``."""
    base = base or PlannerConfig()
    table = dict(data)
    transfer_table = table.pop("transfer", None)
    changes = _coerce(PlannerConfig, table, "planner")
    changes.pop("transfer", None)
    if transfer_table is not None:
        if not isinstance(transfer_table, dict):
            raise ConfigError("planner.transfer must be a table")
        tchanges = _coerce(TransferConfig, transfer_table, "planner.transfer")
        changes["transfer"] = dataclasses.replace(base.transfer, **tchanges)
    return dataclasses.replace(base, **changes)


def load_planner_config(path: str | Path, base: PlannerConfig | None = None) -> PlannerConfig:
    """Read planner settings from a TOML file.

    Raises:
        ConfigError: if the file is missing, not TOML, or holds an invalid setting.
    """
    path = Path(path)
    data = load_toml_input(path, "planner config file")
    unknown = set(data) - {"planner"}
    if unknown:
        raise ConfigError(
            f"unknown table(s) {', '.join(sorted(unknown))} in {str(path)!r}; valid: [planner]"
        )
    return planner_config_from_dict(data.get("planner", {}), base)


def parse_planner_settings(items: list[str], base: PlannerConfig) -> PlannerConfig:
    """Apply ``KEY=VALUE`` settings (the CLI's ``--set``) on top of ``base``.

    Keys are :class:`PlannerConfig` fields, or ``transfer.FIELD`` for :class:`TransferConfig`;
    values are TOML literals (``0.3``, ``true``, ``[6, 10, 4]``), bare words are strings
    (``transfer.alignment=stop``).

    Raises:
        ConfigError: for a malformed item, an unknown key or a bad value.
    """
    return planner_config_from_dict(planner_settings_table(items), base)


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
