"""Shared low-level CSV reading: cells with line numbers, numbers with located errors."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError

__all__ = ["CsvTable", "format_rows", "parse_numbers", "read_csv_table"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CsvTable:
    """The cells of a CSV file.

    Attributes:
        header: the header cells, or None when the first content line is all numbers.
        rows: data rows as lists of cells (stripped).
        lines: 1-based line number of each data row.
        header_line: 1-based line number of the header (0 when there is none).
    """

    header: list[str] | None
    rows: list[list[str]]
    lines: list[int]
    header_line: int


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def read_csv_table(path: Path) -> CsvTable:
    """Read a CSV file: blank lines and lines starting with ``#`` are skipped.

    Raises:
        TrajectoryFormatError: when the file is missing, not text, empty, or its rows have
            different numbers of cells.
    """
    if not path.is_file():
        raise TrajectoryFormatError(f"trajectory file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise TrajectoryFormatError(f"{path}: not a UTF-8 text file ({exc})") from exc
    header: list[str] | None = None
    header_line = 0
    rows: list[list[str]] = []
    lines: list[int] = []
    width = -1
    for lineno, cells in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in cells]
        if not cells or all(c == "" for c in cells) or cells[0].startswith("#"):
            continue
        if width < 0:
            width = len(cells)
            if not all(_is_number(c) for c in cells):
                header, header_line = cells, lineno
                continue
        if len(cells) != width:
            raise TrajectoryFormatError(
                f"{path}:{lineno}: {len(cells)} cells, expected {width} like the "
                f"{'header' if header is not None else 'first row'}"
            )
        rows.append(cells)
        lines.append(lineno)
    if not rows:
        raise TrajectoryFormatError(f"{path}: no data rows")
    return CsvTable(header=header, rows=rows, lines=lines, header_line=header_line)


def parse_numbers(table: CsvTable, columns: list[int], path: Path, names: list[str]) -> Array:
    """The given columns as floats, shape (N, len(columns)); ``nan``/``inf`` are accepted.

    Raises:
        TrajectoryFormatError: naming line and column of the first cell that is not a number.
    """
    if not columns:
        return np.zeros((len(table.rows), 0))
    cells = np.array([[row[c] for c in columns] for row in table.rows], dtype=str)
    try:
        return cells.astype(np.float64)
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
    raise AssertionError("unreachable: a cell failed to parse but none is bad")  # pragma: no cover


def format_rows(data: Array, fmt: str) -> str:
    """Rows of ``data`` as CSV lines, each cell printed with ``fmt`` (e.g. ``"%.12f"``)."""
    line = ",".join([fmt] * data.shape[1])
    return "".join(line % tuple(r) + "\n" for r in data.tolist())
