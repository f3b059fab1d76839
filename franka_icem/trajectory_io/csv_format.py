"""The ``csv`` format: a header row, one row per millisecond, gripper command columns.

Columns (see docs/formats.md): ``t``; positions ``fr3_joint1..7`` [rad]; velocities
``fr3_joint1_vel..`` [rad/s]; accelerations ``fr3_joint1_acc..`` [rad/s^2]; then
``gripper_event`` (``none`` on arm rows, ``move`` / ``grasp`` on the hold rows of an action),
``gripper_width`` [m] and ``gripper_force`` [N] (the command in effect), ``gripper_speed``
[m/s], ``gripper_epsilon_inner``, ``gripper_epsilon_outer`` [m] and ``gripper_duration`` [s]
(of the action, 0 on arm rows).

The reader also takes CSVs from elsewhere: any header with a time column (``t``, ``time``,
``time_s``, ``timestamp``, ``time_from_start``) and position columns named ``fr3_jointN``,
``panda_jointN``, ``jointN``, ``joint_N``, ``qN`` or ``q_N`` (velocity columns with a ``_vel`` /
``_velocity`` / ``_dq`` suffix or a ``dq`` prefix, accelerations ``_acc`` / ``_acceleration`` /
``_ddq`` or ``ddq``). Without gripper columns the file is one arm segment.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.trajectory_io._csv_text import CsvTable, parse_numbers, read_csv_table
from franka_icem.trajectory_io.timeline import HOLD, Timeline, joint_number

__all__ = [
    "CSV_COLUMNS",
    "GRIPPER_COLUMNS",
    "classify_column",
    "format_csv",
    "gripper_columns",
    "read_csv",
    "timeline_from_table",
]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

GRIPPER_COLUMNS: tuple[str, ...] = (
    "gripper_event",
    "gripper_width",
    "gripper_force",
    "gripper_speed",
    "gripper_epsilon_inner",
    "gripper_epsilon_outer",
    "gripper_duration",
)
CSV_COLUMNS: tuple[str, ...] = (
    "t",
    *ARM_JOINT_NAMES,
    *(f"{n}_vel" for n in ARM_JOINT_NAMES),
    *(f"{n}_acc" for n in ARM_JOINT_NAMES),
    *GRIPPER_COLUMNS,
)
"""Header of a ``csv`` file written by franka-icem."""

TIME_COLUMNS = ("t", "time", "time_s", "timestamp", "time_from_start")
_SUFFIXES = (
    ("acceleration", ("_acc", "_acceleration", "_ddq")),
    ("velocity", ("_vel", "_velocity", "_dq")),
    ("position", ("_pos", "_position", "_q")),
)
_NO_EVENT = "none"

POSITION_FORMAT = "%.12f"
"""printf format of positions, velocities and accelerations (1e-12 resolution keeps the
third finite difference at 1 kHz accurate to about 1e-2 rad/s^3)."""
GRIPPER_FORMAT = "%r"
"""Gripper columns: Python's shortest round-trip representation (exact)."""
TIME_FORMAT = "%.3f"


def classify_column(name: str) -> tuple[str, int] | None:
    """``("position" | "velocity" | "acceleration", joint number)`` of a column name, or None."""
    low = name.strip().lower()
    for kind, suffixes in _SUFFIXES:
        for suffix in suffixes:
            if low.endswith(suffix):
                num = joint_number(low[: -len(suffix)])
                if num is not None:
                    return kind, num
    for prefix, kind in (("ddq", "acceleration"), ("dq", "velocity")):
        if low.startswith(prefix):
            num = joint_number("q" + low[len(prefix) :])
            if num is not None:
                return kind, num
    num = joint_number(low)
    return ("position", num) if num is not None else None


def gripper_columns(timeline: Timeline) -> tuple[list[str], Array]:
    """The gripper command columns of a timeline.

    Returns:
        (event per row, (N, 6) numbers: width, force, speed, epsilon_inner, epsilon_outer,
        duration).
    """
    n = timeline.num_rows
    events = [_NO_EVENT] * n
    numbers = np.zeros((n, 6))
    width, force = timeline.initial_gripper_width, 0.0
    numbers[:, 0] = width
    for (first, last), act in zip(timeline.action_rows, timeline.gripper_actions, strict=True):
        width = act.width
        force = act.force if act.kind == "grasp" else 0.0
        numbers[first:, 0] = width
        numbers[first:, 1] = force
        numbers[first : last + 1, 2:] = (act.speed, act.epsilon_inner, act.epsilon_outer,
                                        act.duration)
        events[first : last + 1] = [act.kind] * (last - first + 1)
    return events, numbers


def format_csv(timeline: Timeline) -> str:
    """The text of a ``csv`` file for a timeline with 7 joints and commanded derivatives."""
    if timeline.dq is None or timeline.ddq is None:
        raise TrajectoryFormatError(
            f"{timeline.source}: the csv format needs velocities and accelerations"
        )
    events, grip = gripper_columns(timeline)
    kin = np.hstack([timeline.t[:, None], timeline.q, timeline.dq, timeline.ddq, grip])
    row_fmt = ",".join(
        [TIME_FORMAT] + [POSITION_FORMAT] * 21 + ["%s"] + [GRIPPER_FORMAT] * 6
    )
    out = [",".join(CSV_COLUMNS) + "\n"]
    for row, event in zip(kin.tolist(), events, strict=True):
        out.append(row_fmt % (*row[:22], event, *row[22:]) + "\n")
    return "".join(out)


def read_csv(path: str | Path) -> Timeline:
    """Read a CSV with a header row (ours or from elsewhere) as a :class:`Timeline`.

    Raises:
        TrajectoryFormatError: naming file, line and column of the problem.
    """
    path = Path(path)
    table = read_csv_table(path)
    if table.header is None:
        raise TrajectoryFormatError(
            f"{path}:{table.lines[0]}: no header row; a headerless 7-column CSV is the "
            "'libfranka' format"
        )
    return timeline_from_table(table, path)


def timeline_from_table(table: CsvTable, path: Path) -> Timeline:
    """Interpret a headed CSV table."""
    header = table.header
    if header is None:  # pragma: no cover - callers check
        raise TrajectoryFormatError(f"{path}: no header row")
    where = f"{path}:{table.header_line}"
    time_col: int | None = None
    columns: dict[str, dict[int, int]] = {"position": {}, "velocity": {}, "acceleration": {}}
    grip: dict[str, int] = {}
    ignored: list[str] = []
    for c, name in enumerate(header):
        low = name.lower()
        if low in TIME_COLUMNS and time_col is None:
            time_col = c
            continue
        if low in GRIPPER_COLUMNS:
            grip[low] = c
            continue
        cls = classify_column(name)
        if cls is None:
            ignored.append(name)
            continue
        kind, num = cls
        if num in columns[kind]:
            raise TrajectoryFormatError(
                f"{where}: two {kind} columns for joint {num}: "
                f"{header[columns[kind][num]]!r} and {name!r}"
            )
        columns[kind][num] = c
    pos = columns["position"]
    if not pos:
        raise TrajectoryFormatError(
            f"{where}: no joint position columns; expected {', '.join(ARM_JOINT_NAMES)}"
        )
    pos_cols = sorted(pos.values())  # file order
    order = [joint_number(header[c]) for c in pos_cols]
    names = [header[c] for c in pos_cols]
    q = parse_numbers(table, pos_cols, path, names)
    derivs: dict[str, Array | None] = {}
    for kind in ("velocity", "acceleration"):
        cols = columns[kind]
        if not cols:
            derivs[kind] = None
            continue
        missing = [num for num in order if num not in cols]
        if missing:
            raise TrajectoryFormatError(
                f"{where}: {kind} columns for joints {sorted(cols)} but not for {missing}"
            )
        ordered = [cols[num] for num in order if num is not None]
        derivs[kind] = parse_numbers(table, ordered, path, [header[c] for c in ordered])
    notes: list[str] = []
    if time_col is None:
        t = np.arange(table.num_rows, dtype=np.float64) * 1e-3
        notes.append("no time column: rows taken as 1 ms apart")
    else:
        t = parse_numbers(table, [time_col], path, [header[time_col]])[:, 0]
    if ignored:
        notes.append(f"ignored columns: {', '.join(ignored)}")
        logger.info("%s: ignored columns %s", path, ignored)
    segment, actions, action_rows, width0 = _gripper_from_table(table, grip, path)
    return Timeline(
        t=t,
        q=q,
        dq=derivs["velocity"],
        ddq=derivs["acceleration"],
        joint_names=tuple(names),
        segment=segment,
        gripper_actions=actions,
        action_rows=action_rows,
        initial_gripper_width=width0,
        source=str(path),
        fmt="csv",
        lines=np.asarray(table.lines),
        notes=tuple(notes),
    )


def _gripper_from_table(
    table: CsvTable, grip: dict[str, int], path: Path
) -> tuple[NDArray[np.int64], tuple[GripperAction, ...], tuple[tuple[int, int], ...], float]:
    n = table.num_rows
    if "gripper_event" not in grip:
        width0 = 0.08
        if "gripper_width" in grip:
            width0 = float(parse_numbers(table, [grip["gripper_width"]], path, ["gripper_width"])[0, 0])
        return np.zeros(n, dtype=np.int64), (), (), width0
    missing = [c for c in GRIPPER_COLUMNS if c not in grip]
    if missing:
        raise TrajectoryFormatError(
            f"{path}:{table.header_line}: gripper_event needs the columns {', '.join(missing)}"
        )
    events = [e.lower() for e in table.column(grip["gripper_event"])]
    names = list(GRIPPER_COLUMNS[1:])
    nums = parse_numbers(table, [grip[c] for c in names], path, names)
    segment = np.empty(n, dtype=np.int64)
    actions: list[GripperAction] = []
    action_rows: list[tuple[int, int]] = []
    seg = 0
    r = 0
    if events[0] != _NO_EVENT:
        raise TrajectoryFormatError(
            f"{path}:{table.lines[0]}: the first row is a gripper {events[0]!r} row; a "
            "trajectory starts with an arm segment (gripper_event 'none')"
        )
    while r < n:
        ev = events[r]
        start = r
        while r < n and events[r] == ev and (ev == _NO_EVENT or np.array_equal(nums[r], nums[start])):
            r += 1
        if ev == _NO_EVENT:
            segment[start:r] = seg
            continue
        if ev not in ("move", "grasp"):
            raise TrajectoryFormatError(
                f"{path}:{table.lines[start]}: gripper_event {ev!r}; valid: none, move, grasp"
            )
        if start > 0 and segment[start - 1] == HOLD:
            raise TrajectoryFormatError(
                f"{path}:{table.lines[start]}: a gripper action directly after another one "
                "(or with other parameters within one hold); an arm segment must lie between"
            )
        width, force, speed, eps_in, eps_out, duration = nums[start].tolist()
        try:
            action = GripperAction(
                kind=ev,  # type: ignore[arg-type]
                width=width,
                speed=speed,
                force=force if ev == "grasp" else 0.0,
                epsilon_inner=eps_in,
                epsilon_outer=eps_out,
                duration=duration,
            )
        except Exception as exc:
            raise TrajectoryFormatError(f"{path}:{table.lines[start]}: bad gripper action: {exc}") from exc
        actions.append(action)
        action_rows.append((start, r - 1))
        segment[start:r] = HOLD
        seg += 1
    width0 = float(nums[0, 0])
    return segment, tuple(actions), tuple(action_rows), width0
