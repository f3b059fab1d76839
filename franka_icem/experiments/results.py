"""The results file of an experiment: one CSV row per finished episode, appended as it finishes.

Every row is written with one ``write`` call, flushed and fsynced before the next episode's row,
so an interruption (Ctrl-C, ``kill``, a power cut) loses at most the episodes that were running.
A hard kill in the middle of a write leaves a last line without its newline; :class:`ResultsFile`
drops that torn line when it opens the file again. Rows are never rewritten: a resumed run only
appends the episodes whose ``episode_id`` is not in the file yet.

Values are plain text: booleans ``true``/``false``, floats with full precision (``repr``), lists
and dictionaries as JSON, empty for "not applicable" (e.g. FR3 columns in ``plan`` mode).
Newlines inside a value are written as ``\\n`` so that one row is always one line.
"""

from __future__ import annotations

import csv
import fcntl
import io
import logging
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

from franka_icem.errors import FrankaIcemError
from franka_icem.io_utils import check_output_file, read_input_text

__all__ = ["COLUMNS", "ResultsFile", "ResultsFileError", "latest_rows", "read_results", "rewrite_results",
           "write_parquet"]

log = logging.getLogger(__name__)

COLUMNS: tuple[str, ...] = (
    # identity and configuration
    "episode_id", "cell_id", "experiment", "label", "mode", "task", "planner", "reward",
    "transfer_from", "seed", "samples", "elites", "iterations", "horizon", "max_steps",
    "settle_steps", "threads", "twin", "config_json",
    # outcome in the twin
    "status", "error", "success", "steps", "first_success_step", "final_error_max_m",
    "final_errors_m", "wall_time_s", "planning_time_s", "physics_steps", "rollouts",
    # pipeline mode: export, validation and the FR3 replay
    "validated", "validation_violations", "export_error", "fr3_success", "fr3_task_success",
    "fr3_reasons", "fr3_object_error_max_m", "fr3_object_errors_m", "tcp_tracking_median_m",
    "tcp_tracking_max_m", "tcp_tracking_rms_m", "unplanned_contacts", "fr3_duration_s", "artifacts",
    # provenance
    "host", "git_commit", "versions_json", "started_at", "finished_at",
)
"""The columns of a results file, in order (the header)."""


class ResultsFileError(FrankaIcemError):
    """A results file cannot be read or resumed (wrong header, a corrupt row)."""


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value).replace("\r\n", "\n").replace("\r", "\n").replace("\n", "\\n")


def _format_row(row: Mapping[str, Any]) -> str:
    unknown = set(row) - set(COLUMNS)
    if unknown:
        raise ResultsFileError(f"row has unknown column(s) {', '.join(sorted(unknown))}")
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_text(row.get(c)) for c in COLUMNS])
    return buf.getvalue()


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _parse(path: Path, text: str) -> list[dict[str, str]]:
    try:
        return _parse_rows(path, text)
    except csv.Error as exc:  # NUL bytes, a field over the csv module's size limit
        raise ResultsFileError(f"{str(path)!r} is not a results file ({exc}); write to a new file (-o) "
                               "or move this one away") from None


def _parse_rows(path: Path, text: str) -> list[dict[str, str]]:
    lines = text.splitlines(keepends=False)
    if not lines:
        return []
    header = next(csv.reader([lines[0]]))
    if tuple(header) != COLUMNS:
        missing = [c for c in COLUMNS if c not in header]
        extra = [c for c in header if c not in COLUMNS]
        detail = "; ".join(filter(None, [
            f"missing {', '.join(missing)}" if missing else "",
            f"unexpected {', '.join(extra)}" if extra else "",
            "same columns in another order" if not missing and not extra else "",
        ]))
        if not set(header) & set(COLUMNS):
            detail = "its first line is not a results header"
        raise ResultsFileError(
            f"{str(path)!r} is not a results file of this franka-icem version ({detail}); "
            "write to a new file (-o) or move this one away")
    rows = []
    for number, values in enumerate(csv.reader(lines[1:]), start=2):
        if len(values) != len(COLUMNS):
            raise ResultsFileError(
                f"{str(path)!r} line {number} has {len(values)} fields, expected {len(COLUMNS)}: "
                "the file is corrupt (only a torn last line is repaired automatically)")
        rows.append(dict(zip(COLUMNS, values, strict=True)))
    return rows


def read_results(path: str | Path) -> list[dict[str, str]]:
    """Every complete row of a results file, as strings (a torn last line is ignored).

    Raises:
        ResultsFileError: if the file is missing, its header is not :data:`COLUMNS` or a row is
            corrupt.
    """
    path = Path(path)
    text = read_input_text(path, "results file", ResultsFileError)
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = _parse(path, text)
    if not text:
        raise ResultsFileError(f"results file {str(path)!r} is empty")
    return rows


def latest_rows(rows: Iterable[Mapping[str, str]]) -> list[Mapping[str, str]]:
    """One row per ``episode_id``: a successful run (``status = ok``) wins over error rows, and
    among rows of the same status the last one written wins (``--retry-errors`` appends)."""
    best: dict[str, Mapping[str, str]] = {}
    for row in rows:
        prev = best.get(row["episode_id"])
        if prev is None or not (prev["status"] == "ok" and row["status"] != "ok"):
            best[row["episode_id"]] = row
    return list(best.values())


class ResultsFile:
    """An open results file for appending rows (a context manager).

    Opening takes an exclusive lock on the file (a second writer is refused), repairs a torn last
    line, checks the header and reads the rows already there.

    Args:
        path: the CSV file (created with its header when missing or empty).

    Raises:
        ResultsFileError: for a file with another header or a corrupt row, or one that another
            process has open for writing.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.repaired = False
        """True when a torn last line was dropped on opening."""
        self.rows: list[dict[str, str]] = []
        """The rows in the file (as read on opening, then as appended)."""
        self._fh: TextIO | None = None
        self._open()

    def _open(self) -> None:
        check_output_file(self.path, "results file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists()
        try:
            self._fh = open(self.path, "a", encoding="utf-8", newline="")
        except OSError as exc:
            raise ResultsFileError(
                f"cannot open results file {str(self.path)!r}: {exc.strerror or exc}") from exc
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            self.close()
            raise ResultsFileError(
                f"another process is writing to {str(self.path)!r}; wait for it or use another file") from exc
        try:
            self._load(new)
        except BaseException:
            self.close()
            raise

    def _load(self, new: bool) -> None:
        raw = self.path.read_bytes()
        keep = raw.rfind(b"\n") + 1
        torn = raw[keep:]
        raw = raw[:keep]
        # everything is checked before the file is changed: a file that is not a results file
        # (or holds only a line that is not the start of a header) is left as it is
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ResultsFileError(
                f"{str(self.path)!r} is not a results file (not UTF-8 text: byte 0x{raw[exc.start]:02x} "
                f"at offset {exc.start}); write to a new file (-o) or move this one away") from None
        if torn and not raw and not _header_line().encode().startswith(torn):
            raise ResultsFileError(
                f"{str(self.path)!r} is not a results file (its only line is not a header); write to a "
                "new file (-o) or move this one away")
        self.rows = _parse(self.path, text)
        if torn:
            log.warning("%s: dropping a torn last line (%d bytes) left by an interrupted write",
                        self.path, len(torn))
            with open(self.path, "r+b") as fh:
                fh.truncate(keep)
                fh.flush()
                os.fsync(fh.fileno())
            self.repaired = True
        if not text:
            self._write(_header_line())
            if new:
                _fsync_dir(self.path.parent)

    def _write(self, line: str) -> None:
        assert self._fh is not None
        self._fh.write(line)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def episode_ids(self, with_errors: bool = True) -> set[str]:
        """Ids of the episodes in the file (``with_errors=False``: only those with an ok row)."""
        return {r["episode_id"] for r in self.rows if with_errors or r["status"] == "ok"}

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row durably (one line, flushed and fsynced).

        Raises:
            ResultsFileError: for a row with a column not in :data:`COLUMNS`, or a closed file.
        """
        if self._fh is None:
            raise ResultsFileError(f"{str(self.path)!r} is closed")
        line = _format_row(row)
        self._write(line)
        self.rows.append(next(csv.DictReader(io.StringIO(_header_line() + line))))

    def close(self) -> None:
        """Close the file (rows already appended are on disk)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _header_line() -> str:
    """The header line of a results file (with its newline)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(COLUMNS)
    return buf.getvalue()


def rewrite_results(path: str | Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Replace a results file by ``rows`` (e.g. after re-judging some of them), atomically.

    The rows are written to a temporary file beside it, synced and renamed over it, so a crash
    leaves either the old file or the new one. Hold no :class:`ResultsFile` on it meanwhile.

    Returns:
        The path.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with tmp.open("w", encoding="utf-8", newline="") as f:
            f.write(_header_line())
            for row in rows:
                f.write(_format_row(row))
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    _fsync_dir(path.parent)
    return path


def write_parquet(csv_path: str | Path, out: str | Path) -> Path:
    """Convert a results file to Parquet (needs ``pyarrow``, which franka-icem does not require).

    Raises:
        ResultsFileError: if pyarrow is not installed or the file is not a results file.
    """
    read_results(csv_path)  # header and rows checked
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise ResultsFileError("writing Parquet needs pyarrow: pip install pyarrow") from exc
    opts = pacsv.ConvertOptions(strings_can_be_null=False,
                                column_types={c: pa.string() for c in COLUMNS})
    text = Path(csv_path).read_bytes()
    text = text[: text.rfind(b"\n") + 1]
    table = pacsv.read_csv(io.BytesIO(text), convert_options=opts)
    out = Path(out)
    pq.write_table(table, out)
    return out
