"""Reading and writing joint trajectories: ``csv``, ``libfranka``, ``ros2`` and ``json``.

Every format this package writes it also reads, losslessly to the printed precision (12
decimals for the text formats, exact for ``json``). Two readings exist:

- :func:`read_timeline` keeps what the file says (time stamps, column names, NaN) for the
  validator, failing only when the file's structure cannot be understood;
- :func:`read_trajectory` is strict and returns a :class:`JointTrajectory` or raises a
  :class:`TrajectoryFormatError` naming file, line/column and the problem.

See docs/formats.md for the layouts.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal, get_args

from franka_icem.errors import TrajectoryFormatError
from franka_icem.io_utils import atomic_write_bytes, check_input_file
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.trajectory_io.csv_format import CSV_COLUMNS, format_csv, read_csv
from franka_icem.trajectory_io.json_format import (
    JSON_FORMAT,
    format_json,
    read_json,
    trajectory_from_dict,
    trajectory_to_dict,
)
from franka_icem.trajectory_io.libfranka_format import format_libfranka, read_libfranka, sidecar_path
from franka_icem.trajectory_io.manifest_metadata import manifest_metadata
from franka_icem.trajectory_io.ros2_format import ROS2_FORMAT, format_ros2, read_ros2
from franka_icem.trajectory_io.timeline import (
    HOLD,
    Timeline,
    estimate_derivatives,
    hold_rows,
    timeline_from_trajectory,
)

__all__ = [
    "CSV_COLUMNS",
    "FORMATS",
    "HOLD",
    "JSON_FORMAT",
    "ROS2_FORMAT",
    "Timeline",
    "TrajectoryFileFormat",
    "default_suffix",
    "detect_format",
    "estimate_derivatives",
    "hold_rows",
    "output_paths",
    "read_timeline",
    "read_trajectory",
    "render_trajectory",
    "sidecar_path",
    "timeline_from_trajectory",
    "trajectory_from_dict",
    "trajectory_to_dict",
    "write_trajectory",
]

TrajectoryFileFormat = Literal["csv", "libfranka", "ros2", "json"]
FORMATS: tuple[str, ...] = get_args(TrajectoryFileFormat)

_SUFFIX = {"csv": ".csv", "libfranka": ".csv", "ros2": ".yaml", "json": ".json"}


def _check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise TrajectoryFormatError(f"unknown trajectory format {fmt!r}; valid: {', '.join(FORMATS)}")


def default_suffix(fmt: str) -> str:
    """File suffix of a format (``.csv``, ``.yaml``, ``.json``)."""
    _check_format(fmt)
    return _SUFFIX[fmt]


def output_paths(path: str | Path, fmt: str) -> list[Path]:
    """Files that writing ``fmt`` to ``path`` creates (the libfranka format adds a sidecar)."""
    _check_format(fmt)
    path = Path(path)
    return [path, sidecar_path(path)] if fmt == "libfranka" else [path]


def render_trajectory(traj: JointTrajectory, path: str | Path, fmt: str) -> dict[Path, bytes]:
    """The bytes of every file that writing ``traj`` as ``fmt`` to ``path`` produces.

    Nothing is written; the exporter uses this to write all files in one transaction.

    Raises:
        TrajectoryFormatError: on an unknown format.
    """
    _check_format(fmt)
    path = Path(path)
    if fmt == "json":
        return {path: format_json(traj).encode()}
    timeline = timeline_from_trajectory(traj, source=str(path))
    if fmt == "csv":
        return {path: format_csv(timeline).encode()}
    if fmt == "ros2":
        return {path: format_ros2(timeline).encode()}
    csv_text, side_text = format_libfranka(timeline, path.name)
    return {path: csv_text.encode(), sidecar_path(path): side_text.encode()}


def write_trajectory(traj: JointTrajectory, path: str | Path, fmt: str) -> list[Path]:
    """Write ``traj`` as ``fmt`` to ``path``; each file is written atomically.

    For several files written as one all-or-nothing transaction (and a manifest), use
    :func:`franka_icem.export.export_trajectory`.

    Returns:
        The paths written (for ``libfranka``: the CSV and its ``.gripper.json`` sidecar).
    """
    files = render_trajectory(traj, path, fmt)
    for p, data in files.items():
        atomic_write_bytes(p, data)
    return list(files)


def detect_format(path: str | Path) -> str:
    """Guess a file's format from its name and first bytes.

    ``.json`` is ``json``, ``.yaml``/``.yml`` is ``ros2``; a ``.csv`` (or other text) file with a
    header row is ``csv`` and one without is ``libfranka``.

    Raises:
        TrajectoryFormatError: when the file does not exist, is a directory or is a libfranka
            sidecar.
    """
    path = check_input_file(path, "trajectory file")
    name = path.name.lower()
    if name.endswith(".gripper.json"):
        raise TrajectoryFormatError(
            f"{path} is the gripper sidecar of a libfranka CSV; read the CSV beside it"
        )
    suffix = path.suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in (".yaml", ".yml"):
        return "ros2"
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096).decode("utf-8", errors="replace")
    except OSError as exc:
        raise TrajectoryFormatError(
            f"cannot read trajectory file {str(path)!r}: {exc.strerror or exc}") from None
    stripped = head.lstrip()
    if stripped.startswith("{"):
        return "json"
    for line in head.splitlines():
        cells = [c.strip() for c in line.split(",")]
        if not line.strip() or cells[0].startswith("#"):
            continue
        if len(cells) == 1 and ":" in line:
            return "ros2"
        try:
            [float(c) for c in cells]
        except ValueError:
            return "csv"
        return "libfranka"
    raise TrajectoryFormatError(f"{path}: empty file")


def read_timeline(path: str | Path, fmt: str | None = None) -> Timeline:
    """Read a trajectory file as rows, keeping what it says for the validator.

    Metadata the file has no place for (the ``csv`` format holds none) is taken from the export
    manifest beside it when the manifest lists the file with its current sha256 (see
    :func:`~franka_icem.trajectory_io.manifest_metadata.manifest_metadata`), so that every
    format of one export reads with the same metadata; a note says so.

    Args:
        path: the file.
        fmt: one of :data:`FORMATS`; detected with :func:`detect_format` when None.

    Raises:
        TrajectoryFormatError: when the file's structure cannot be read.
    """
    fmt = fmt or detect_format(path)
    _check_format(fmt)
    reader = {"csv": read_csv, "libfranka": read_libfranka, "ros2": read_ros2, "json": read_json}[fmt]
    timeline = reader(path)
    recorded, note = manifest_metadata(path)
    missing = {k: v for k, v in recorded.items() if k not in timeline.metadata}
    notes = list(timeline.notes)
    if missing:
        notes.append(f"metadata ({', '.join(sorted(missing))}) taken from the export manifest")
    if note is not None and not timeline.metadata:
        notes.append(note)
    if missing or notes != list(timeline.notes):
        timeline = dataclasses.replace(timeline, metadata={**timeline.metadata, **missing},
                                       notes=tuple(notes))
    return timeline


def read_trajectory(path: str | Path, fmt: str | None = None) -> JointTrajectory:
    """Read a trajectory file strictly (see :meth:`Timeline.to_trajectory`).

    Raises:
        TrajectoryFormatError: naming file, line/column and the problem.
    """
    return read_timeline(path, fmt).to_trajectory()
