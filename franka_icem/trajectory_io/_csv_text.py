"""Shared low-level CSV reading: cells with line numbers, numbers with located errors.

Unquoted files (everything franka-icem writes, and most others) are split on commas and parsed
by numpy's C reader; files with quotes go through the csv module.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.io_utils import read_input_text

__all__ = ["CsvTable", "format_rows", "parse_numbers", "read_csv_table"]

Array = NDArray[np.float64]


@dataclass
class CsvTable:
    """The data lines of a CSV file.

    Attributes:
        header: the header cells, or None when the first content line is all numbers.
        data: the data lines (unquoted text, or re-joined cells of a quoted file).
        lines: 1-based line number of each data line.
        header_line: 1-based line number of the header (0 when there is none).
        width: cells per line.
    """

    header: list[str] | None
    data: list[str]
    lines: list[int]
    header_line: int
    width: int
    _rows: list[list[str]] | None = field(default=None, repr=False)

    @property
    def num_rows(self) -> int:
        """Number of data rows."""
        return len(self.data)

    @property
    def rows(self) -> list[list[str]]:
        """Data rows as stripped cells (split on first use)."""
        if self._rows is None:
            self._rows = [[c.strip() for c in line.split(",")] for line in self.data]
        return self._rows

    def column(self, c: int) -> list[str]:
        """The stripped cells of one column."""
        return [row[c] for row in self.rows]


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def read_csv_table(path: Path) -> CsvTable:
    """Read a CSV file: blank lines and lines starting with ``#`` are skipped.

    Raises:
        TrajectoryFormatError: when the file is missing, a directory, not UTF-8 text, empty, or
            its rows have different numbers of cells.
    """
    text = read_input_text(path, "trajectory file")
    raw = text.splitlines()
    if '"' in text:
        raw = [",".join(c.strip() for c in cells) for cells in csv.reader(raw)]
    header: list[str] | None = None
    header_line = 0
    data: list[str] = []
    lines: list[int] = []
    width = -1
    for lineno, line in enumerate(raw, start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#") or not stripped.replace(",", "").strip():
            continue
        n = line.count(",") + 1
        if width < 0:
            width = n
            cells = [c.strip() for c in line.split(",")]
            if not all(_is_number(c) for c in cells):
                header, header_line = cells, lineno
                continue
        if n != width:
            raise TrajectoryFormatError(
                f"{path}:{lineno}: {n} cells, expected {width} like the "
                f"{'header' if header is not None else 'first row'}"
            )
        data.append(line)
        lines.append(lineno)
    if not data:
        raise TrajectoryFormatError(f"{path}: no data rows")
    return CsvTable(header=header, data=data, lines=lines, header_line=header_line, width=width)


def parse_numbers(table: CsvTable, columns: list[int], path: Path, names: list[str]) -> Array:
    """The given columns as floats, shape (N, len(columns)); ``nan``/``inf`` are accepted.

    Raises:
        TrajectoryFormatError: naming line and column of the first cell that is not a number.
    """
    if not columns:
        return np.zeros((table.num_rows, 0))
    try:
        return np.loadtxt(table.data, delimiter=",", usecols=columns, ndmin=2, dtype=np.float64,
                          comments=None)
    except ValueError:
        pass
    for r, row in enumerate(table.rows):
        for c, name in zip(columns, names, strict=True):
            try:
                float(row[c])
            except ValueError:
                raise TrajectoryFormatError(
                    f"{path}:{table.lines[r]}: column {c + 1} ({name!r}) holds {row[c]!r}, "
                    "not a number"
                ) from None
    raise TrajectoryFormatError(f"{path}: cannot read columns {names} as numbers")  # pragma: no cover


def format_rows(data: Array, fmt: str) -> str:
    """Rows of ``data`` as CSV lines, each cell printed with ``fmt`` (e.g. ``"%.12f"``)."""
    line = ",".join([fmt] * data.shape[1])
    return "".join(line % tuple(r) + "\n" for r in data.tolist())
