"""The ``libfranka`` format: a headerless 7-column CSV at 1 kHz plus a gripper sidecar.

``NAME.csv`` holds one row per millisecond with the 7 commanded joint positions [rad] in the
order ``fr3_joint1..7`` (the layout of libfranka's former ``execute_trajectory`` example), from the
first sample to the last, with hold rows during gripper actions (see
:mod:`franka_icem.trajectory_io.timeline`). ``NAME.gripper.json`` says which rows belong to which
arm segment and which gripper call to make between them. A headerless CSV without a sidecar is
read as one arm segment.

Velocities and accelerations are not stored; the reader leaves them out of the
:class:`Timeline` and :meth:`Timeline.to_trajectory` estimates them by finite differences.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction
from franka_icem.io_utils import load_json_input
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.trajectory_io._csv_text import format_rows, parse_numbers, read_csv_table
from franka_icem.trajectory_io._plain import plain
from franka_icem.trajectory_io.csv_format import POSITION_FORMAT
from franka_icem.trajectory_io.timeline import HOLD, Timeline

__all__ = ["SIDECAR_FORMAT", "format_libfranka", "read_libfranka", "sidecar_path"]

SIDECAR_FORMAT = "franka-icem/libfranka-sidecar/1"


def sidecar_path(path: str | Path) -> Path:
    """``NAME.gripper.json`` beside ``NAME.csv``."""
    path = Path(path)
    return path.with_name(path.stem + ".gripper.json")


def format_libfranka(timeline: Timeline, csv_name: str) -> tuple[str, str]:
    """Texts of the CSV and of its sidecar.

    Args:
        timeline: the trajectory on one time axis (7 joints).
        csv_name: file name of the CSV, recorded in the sidecar.
    """
    csv_text = format_rows(timeline.q, POSITION_FORMAT)
    sidecar: dict[str, Any] = {
        "format": SIDECAR_FORMAT,
        "trajectory_file": csv_name,
        "sample_period": SAMPLE_PERIOD,
        "num_rows": timeline.num_rows,
        "joint_names": list(ARM_JOINT_NAMES),
        "initial_gripper_width": timeline.initial_gripper_width,
        "segments": [{"first_row": a, "last_row": b} for a, b in timeline.segment_rows()],
        "gripper_actions": [
            {"after_segment": i, "first_row": a, "last_row": b, **act.to_dict()}
            for i, ((a, b), act) in enumerate(
                zip(timeline.action_rows, timeline.gripper_actions, strict=True)
            )
        ],
        "metadata": plain(timeline.metadata),
    }
    return csv_text, json.dumps(sidecar, indent=1) + "\n"


def read_libfranka(path: str | Path, sidecar: str | Path | None = None) -> Timeline:
    """Read a headerless joint-position CSV (and its sidecar when there is one).

    Args:
        path: the CSV.
        sidecar: the gripper sidecar; default ``NAME.gripper.json`` beside the CSV if it exists.

    Raises:
        TrajectoryFormatError: naming file, line and column (or sidecar field) of the problem.
    """
    path = Path(path)
    table = read_csv_table(path)
    if table.header is not None:
        raise TrajectoryFormatError(
            f"{path}:{table.header_line}: the libfranka format has no header row (found "
            f"{','.join(table.header[:3])}...); use the 'csv' format"
        )
    width = table.width
    names = [f"column{c + 1}" for c in range(width)]
    q = parse_numbers(table, list(range(width)), path, names)
    n = q.shape[0]
    side = Path(sidecar) if sidecar is not None else sidecar_path(path)
    segment = np.zeros(n, dtype=np.int64)
    actions: tuple[GripperAction, ...] = ()
    action_rows: tuple[tuple[int, int], ...] = ()
    width0 = 0.08
    metadata: dict[str, Any] = {}
    notes: tuple[str, ...] = ()
    joint_names = tuple(ARM_JOINT_NAMES) if width == 7 else tuple(names)
    if side.exists() or sidecar is not None:
        data = _load_sidecar(side, n)
        metadata = dict(data.get("metadata") or {})
        segment, actions, action_rows = _structure(data, n, side)
        width0 = float(data.get("initial_gripper_width", 0.08))
        if width == 7 and "joint_names" in data:
            joint_names = tuple(str(x) for x in data["joint_names"])
            if len(joint_names) != 7:
                raise TrajectoryFormatError(f"{side}: joint_names must list 7 names, got {joint_names}")
    else:
        notes = ("no gripper sidecar: read as one arm segment",)
    return Timeline(
        t=np.arange(n, dtype=np.float64) * SAMPLE_PERIOD,
        q=q,
        dq=None,
        ddq=None,
        joint_names=joint_names,
        segment=segment,
        gripper_actions=actions,
        action_rows=action_rows,
        initial_gripper_width=width0,
        source=str(path),
        fmt="libfranka",
        lines=np.asarray(table.lines),
        notes=notes,
        metadata=metadata,
    )


def _load_sidecar(side: Path, n: int) -> dict[str, Any]:
    data = load_json_input(side, "gripper sidecar")
    if not isinstance(data, dict) or data.get("format") != SIDECAR_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise TrajectoryFormatError(f"{side}: format is {got!r}, expected {SIDECAR_FORMAT!r}")
    if data.get("num_rows") != n:
        raise TrajectoryFormatError(
            f"{side}: num_rows is {data.get('num_rows')!r} but the CSV has {n} rows"
        )
    return data


def _structure(
    data: dict[str, Any], n: int, side: Path
) -> tuple[np.ndarray, tuple[GripperAction, ...], tuple[tuple[int, int], ...]]:
    segment = np.full(n, HOLD, dtype=np.int64)
    try:
        segs = [(int(s["first_row"]), int(s["last_row"])) for s in data["segments"]]
        acts = data.get("gripper_actions", [])
        action_rows = tuple((int(a["first_row"]), int(a["last_row"])) for a in acts)
        actions = tuple(GripperAction.from_dict(a) for a in acts)
    except (KeyError, TypeError, ValueError) as exc:
        raise TrajectoryFormatError(f"{side}: bad segments or gripper_actions: {exc!r}") from exc
    blocks = sorted([(a, b, "segment", i) for i, (a, b) in enumerate(segs)]
                    + [(a, b, "action", i) for i, (a, b) in enumerate(action_rows)])
    expected = 0
    for a, b, what, i in blocks:
        if a != expected or b < a or b >= n:
            raise TrajectoryFormatError(
                f"{side}: {what} {i} spans rows {a}..{b}; blocks must tile rows 0..{n - 1} "
                f"without gaps (next free row {expected})"
            )
        if what == "segment":
            segment[a : b + 1] = i
        expected = b + 1
    if expected != n:
        raise TrajectoryFormatError(f"{side}: rows {expected}..{n - 1} belong to no segment or action")
    kinds = [(what, i) for _, _, what, i in blocks]
    expected_kinds = [("segment" if k % 2 == 0 else "action", k // 2) for k in range(len(kinds))]
    if kinds != expected_kinds:
        raise TrajectoryFormatError(
            f"{side}: rows must run segment 0, action 0, segment 1, ... in order; got "
            + ", ".join(f"{w} {i}" for w, i in kinds)
        )
    return segment, actions, action_rows
