"""The strict TOML reader: every field typed, ranged and accounted for.

:class:`TomlTable` wraps one parsed TOML table. Each read (``number``, ``vector``, ``string``, ...)
checks type and range and records the key, and :meth:`TomlTable.finish` reports any key that was
never read, so a misspelt field is an error instead of a silently ignored one. Every message
names the file, the field, the bad value and what is valid. :meth:`TomlTable.fields_of` reads
the fields of a dataclass by their type hints. The twin scene files
(:mod:`franka_icem.scene.reader`), the planner settings (:mod:`franka_icem.planners.config_file`)
and the experiment files (:mod:`franka_icem.experiments.grid`) are read with it.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Collection, Mapping, Sequence
from typing import Any, Literal

from franka_icem.errors import ConfigError

__all__ = ["TomlTable"]


class TomlTable:
    """A TOML table being read; every read key is recorded so leftovers can be reported.

    ``where`` is the table's path (``""`` for the document), ``origin`` what every message starts
    with (the file; ``""`` for none, when the caller adds its own context).
    """

    def __init__(self, data: Any, where: str, origin: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"{_prefix(origin)}field {where!r} must be a table, got {data!r}")
        self.data: dict[str, Any] = data
        self.where = where
        self.origin = origin
        self.used: set[str] = set()

    def name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, value: Any, valid: str) -> ConfigError:
        return ConfigError(f"{_prefix(self.origin)}field {self.name(key)!r} = {value!r} is invalid; {valid}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, required: bool, valid: str = "") -> Any:
        self.used.add(key)
        if key not in self.data:
            if required:
                hint = f"; {valid}" if valid else ""
                raise ConfigError(f"{_prefix(self.origin)}missing field {self.name(key)!r}{hint}")
            return None
        return self.data[key]

    def number(
        self,
        key: str,
        default: float | None = None,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
        unit: str = "",
    ) -> float:
        valid = f"expected a number in {_interval(lo, hi, lo_open)}{_unit(unit)}"
        value = self.raw(key, required=default is None, valid=valid)
        if value is None:
            assert default is not None
            return default
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(key, value, valid)
        if value < lo or value > hi or (lo_open and value == lo):
            raise self.fail(key, value, valid)
        return float(value)

    def boolean(self, key: str, default: bool) -> bool:
        value = self.raw(key, required=False)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.fail(key, value, "expected true or false")
        return value

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        value = self.raw(key, required=False)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, value, f"expected an integer in [{lo}, {hi}]")
        if not lo <= value <= hi:
            raise self.fail(key, value, f"expected an integer in [{lo}, {hi}]")
        return int(value)

    def vector(
        self,
        key: str,
        n: int,
        required: bool = True,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
        unit: str = "",
    ) -> tuple[float, ...] | None:
        valid = f"expected a list of {n} numbers in {_interval(lo, hi, lo_open)}{_unit(unit)}"
        value = self.raw(key, required=required, valid=valid)
        if value is None:
            return None
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(key, value, valid)
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise self.fail(key, value, valid)
            if v < lo or v > hi or (lo_open and v == lo):
                raise self.fail(key, value, valid)
            out.append(float(v))
        return tuple(out)

    def string(self, key: str, choices: Sequence[str] | None = None, default: str | None = None) -> str:
        valid = f"valid choices: {', '.join(choices)}" if choices is not None else "expected a string"
        value = self.raw(key, required=default is None, valid=valid)
        if value is None:
            assert default is not None
            return default
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise self.fail(key, value, valid)
        return value

    def table(self, key: str, required: bool = True) -> TomlTable | None:
        value = self.raw(key, required=required, valid=f"expected a [{self.name(key)}] table")
        if value is None:
            return None
        return TomlTable(value, self.name(key), self.origin)

    def array_of_tables(self, key: str, required: bool = True) -> list[TomlTable]:
        value = self.raw(key, required=required, valid=f"expected [[{self.name(key)}]] tables")
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(key, value, "expected an array of tables ([[...]])")
        return [TomlTable(v, f"{self.name(key)}[{i}]", self.origin) for i, v in enumerate(value)]

    def fields_of(self, cls: type, skip: Collection[str] = (),
                  notes: Mapping[str, str] | None = None) -> dict[str, Any]:
        """The fields of dataclass ``cls`` that this table gives, each checked against its type
        hint, for :func:`dataclasses.replace` on a base (absent fields are left out; every field
        but those in ``skip`` counts as read). ``notes`` adds to a field's "expected ..." text.

        The hints read: ``bool``, ``int``, ``float`` (an integer is taken as a float), a
        ``Literal`` of strings (the choices) and ``tuple[...]`` of a fixed length (a list of that
        length, optionally ``| None``; the items are left to the dataclass). Ranges are the
        dataclass's own checks.
        """
        hints = typing.get_type_hints(cls)
        out: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name in skip:
                continue
            value = self.raw(f.name, required=False)
            if value is not None:
                out[f.name] = self._typed(f.name, value, hints[f.name], (notes or {}).get(f.name, ""))
        return out

    def _typed(self, key: str, value: Any, hint: Any, note: str) -> Any:
        """``value`` checked against the type hint ``hint`` (see :meth:`fields_of`)."""
        origin = typing.get_origin(hint)
        if origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(hint) if a is not type(None)]
            if len(args) == 1:
                return self._typed(key, value, args[0], note)
        ok, valid = False, ""
        if hint is bool:
            ok, valid = isinstance(value, bool), "expected true or false"
        elif hint is int:
            ok, valid = isinstance(value, int) and not isinstance(value, bool), "expected an integer"
        elif hint is float:
            ok, valid = isinstance(value, int | float) and not isinstance(value, bool), "expected a number"
            value = float(value) if ok else value
        elif origin is Literal:
            choices = [str(c) for c in typing.get_args(hint)]
            ok, valid = isinstance(value, str) and value in choices, f"valid choices: {', '.join(choices)}"
        elif origin is tuple and Ellipsis not in typing.get_args(hint):
            n = len(typing.get_args(hint))
            ok, valid = isinstance(value, list) and len(value) == n, f"expected a list of {n} items"
            value = tuple(value) if ok else value
        else:
            raise TypeError(f"TomlTable.fields_of cannot read field {key!r} of type {hint!r}")
        if not ok:
            raise self.fail(key, value, f"{valid}{' ' + note if note else ''}")
        return value

    def known(self, keys: Collection[str]) -> dict[str, Any]:
        """The raw values of those of ``keys`` the table gives, all counted as read (the caller
        checks them)."""
        self.used.update(keys)
        return {k: v for k, v in self.data.items() if k in keys}

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ConfigError(
                f"{_prefix(self.origin)}unknown field {self.name(unknown[0])!r}; valid fields"
                f"{' of ' + repr(self.where) if self.where else ''}: {', '.join(sorted(self.used))}"
            )


def _prefix(origin: str) -> str:
    return f"{origin}: " if origin else ""


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _interval(lo: float, hi: float, lo_open: bool) -> str:
    left = "(" if lo_open or lo == -math.inf else "["
    right = ")" if hi == math.inf else "]"
    return f"{left}{_fmt(lo)}, {_fmt(hi)}{right}"


def _fmt(x: float) -> str:
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    return f"{x:g}"

