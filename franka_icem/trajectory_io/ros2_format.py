"""The ``ros2`` format: a ``trajectory_msgs/msg/JointTrajectory`` as YAML, plus gripper actions.

The file is a YAML mapping::

    format: franka-icem/ros2-joint-trajectory/1
    joint_trajectory:            # trajectory_msgs/msg/JointTrajectory, 1 point per ms
      header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
      joint_names: [fr3_joint1, ..., fr3_joint7]
      points:
      - {positions: [...], velocities: [...], accelerations: [...], effort: [],
         time_from_start: {sec: 0, nanosec: 1000000}}
    segments:                    # the arm segments as point ranges (inclusive)
    - {first_point: 0, last_point: 1234}
    gripper_actions:             # Franka Hand calls, with their point ranges and start time
    - {after_segment: 0, first_point: 1235, last_point: 2233, start_time: 1.234, kind: grasp, ...}

The reader also accepts a bare ``JointTrajectory`` message (top-level ``joint_names`` and
``points``) or a FollowJointTrajectory goal (``trajectory:``), as one arm segment.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction
from franka_icem.io_utils import read_input_text
from franka_icem.trajectory_io._plain import plain
from franka_icem.trajectory_io.timeline import HOLD, Timeline

__all__ = ["ROS2_FORMAT", "format_ros2", "read_ros2"]

ROS2_FORMAT = "franka-icem/ros2-joint-trajectory/1"

_Loader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _num(x: float) -> str:
    if math.isfinite(x):
        return f"{x:.12f}"
    return ".nan" if math.isnan(x) else (".inf" if x > 0 else "-.inf")


def _vec(row: list[float], finite: bool) -> str:
    if finite:
        return "[" + ", ".join(f"{x:.12f}" for x in row) + "]"
    return "[" + ", ".join(_num(x) for x in row) + "]"


def _duration(t: float) -> str:
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return f"{{sec: {sec}, nanosec: {nsec}}}"


def format_ros2(timeline: Timeline) -> str:
    """The YAML text for a timeline with 7 joints and commanded derivatives."""
    if timeline.dq is None or timeline.ddq is None:
        raise TrajectoryFormatError(f"{timeline.source}: the ros2 format needs velocities and accelerations")
    finite = bool(
        np.all(np.isfinite(timeline.q)) and np.all(np.isfinite(timeline.dq))
        and np.all(np.isfinite(timeline.ddq))
    )
    t0 = float(timeline.t[0])
    head = {
        "format": ROS2_FORMAT,
        "initial_gripper_width": timeline.initial_gripper_width,
        "segments": [{"first_point": a, "last_point": b} for a, b in timeline.segment_rows()],
        "gripper_actions": [
            {"after_segment": i, "first_point": a, "last_point": b,
             "start_time": float(timeline.t[a - 1] - t0), **act.to_dict()}
            for i, ((a, b), act) in enumerate(
                zip(timeline.action_rows, timeline.gripper_actions, strict=True)
            )
        ],
        "metadata": plain(timeline.metadata),
    }
    out = [yaml.safe_dump(head, sort_keys=False, default_flow_style=None)]
    out.append("joint_trajectory:\n  header:\n    stamp: {sec: 0, nanosec: 0}\n    frame_id: ''\n")
    out.append("  joint_names: [" + ", ".join(timeline.joint_names) + "]\n  points:\n")
    for q, dq, ddq, t in zip(timeline.q.tolist(), timeline.dq.tolist(), timeline.ddq.tolist(),
                             timeline.t.tolist(), strict=True):
        out.append(
            f"  - positions: {_vec(q, finite)}\n    velocities: {_vec(dq, finite)}\n"
            f"    accelerations: {_vec(ddq, finite)}\n    effort: []\n"
            f"    time_from_start: {_duration(t - t0)}\n"
        )
    return "".join(out)


def _check_expansion(data: Any, text_len: int, path: Path) -> None:
    """Refuse YAML whose aliases expand it beyond what its text can hold.

    Without aliases a YAML text of ``n`` characters holds fewer than ``2 n + 100`` values; a file
    that nests aliases of aliases (a "billion laughs" file, e.g. in ``metadata``) expands to far
    more when it is copied or written out. Counting stops at the budget, so this is cheap.

    Raises:
        TrajectoryFormatError: when the document holds more values than that.
    """
    budget = 2 * text_len + 100
    stack = [data]
    count = 0
    while stack:
        x = stack.pop()
        count += 1
        if count > budget:
            raise TrajectoryFormatError(
                f"{path}: the YAML expands to more than {budget} values through aliases; refused "
                "(a file in this format needs no aliases)"
            )
        if isinstance(x, dict):
            stack.extend(x.keys())
            stack.extend(x.values())
        elif isinstance(x, list):
            stack.extend(x)


def _load_yaml(text: str, path: Path) -> Any:
    """Parse YAML with the safe loader; errors name file, line and column.

    Raises:
        TrajectoryFormatError: on invalid YAML, nesting too deep to parse, or alias expansion.
    """
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
        raise TrajectoryFormatError(f"{where}: not valid YAML: {getattr(exc, 'problem', exc)}") from None
    except RecursionError:
        raise TrajectoryFormatError(f"{path}: YAML nested too deeply to read") from None
    _check_expansion(data, len(text), path)
    return data


def _points(msg: dict[str, Any], path: Path) -> tuple[np.ndarray, ...]:
    names = msg.get("joint_names")
    points = msg.get("points")
    if not isinstance(names, list) or not isinstance(points, list) or not points:
        raise TrajectoryFormatError(
            f"{path}: joint_trajectory needs a joint_names list and a non-empty points list"
        )
    j = len(names)
    n = len(points)
    t = np.empty(n)
    q = np.empty((n, j))
    dq = np.empty((n, j))
    ddq = np.empty((n, j))
    has_v = has_a = None
    for k, p in enumerate(points):
        where = f"{path}: point {k}"
        try:
            pos = p["positions"]
            tfs = p["time_from_start"]
            t[k] = float(tfs["sec"]) + 1e-9 * float(tfs.get("nanosec", tfs.get("nsec", 0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise TrajectoryFormatError(f"{where}: needs positions and time_from_start {{sec, nanosec}} "
                                        f"({exc!r})") from exc
        if not isinstance(pos, list) or len(pos) != j:
            got = f"{len(pos)} positions" if isinstance(pos, list) else f"positions {pos!r}"
            raise TrajectoryFormatError(f"{where}: {got} for {j} joint names")
        vel = p.get("velocities") or []
        acc = p.get("accelerations") or []
        if has_v is None:
            has_v, has_a = bool(vel), bool(acc)
        if bool(vel) != has_v or bool(acc) != has_a:
            raise TrajectoryFormatError(
                f"{where}: velocities/accelerations present in some points and not in others"
            )
        try:
            q[k] = pos
            if has_v:
                dq[k] = vel
            if has_a:
                ddq[k] = acc
        except (ValueError, TypeError) as exc:
            raise TrajectoryFormatError(f"{where}: positions, velocities and accelerations must "
                                        f"be {j} numbers each ({exc})") from exc
    return t, q, (dq if has_v else None), (ddq if has_a else None), np.asarray(names)  # type: ignore[return-value]


_POINT = re.compile(
    r"  - positions: \[([^\]\n]*)\]\n    velocities: \[([^\]\n]*)\]\n"
    r"    accelerations: \[([^\]\n]*)\]\n    effort: \[\]\n"
    r"    time_from_start: \{sec: (-?\d+), nanosec: (\d+)\}\n"
)
_PREAMBLE = re.compile(
    r"joint_trajectory:\n  header:\n    stamp: \{sec: 0, nanosec: 0\}\n    frame_id: ''\n"
    r"  joint_names: \[([^\]\n]*)\]\n  points:\n"
)


def _fast_points(text: str, path: Path) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """Parse a file in exactly the layout :func:`format_ros2` writes, without a YAML parser.

    YAML parsing of 30k points takes seconds; this reads them as lines. Any deviation from the
    layout returns None and the caller falls back to the YAML parser, so it only ever accepts
    what the YAML reading would give.
    """
    if not text.startswith(f"format: {ROS2_FORMAT}\n"):
        return None
    cut = text.find("\njoint_trajectory:\n")
    if cut < 0:
        return None
    pre = _PREAMBLE.match(text, cut + 1)
    if pre is None:
        return None
    body = text[pre.end() :]
    matches = _POINT.findall(body)
    if not matches:
        return None
    # matches do not overlap, so their total length equals the body's only if they tile it
    per_point = [len("  - positions: []\n    velocities: []\n    accelerations: []\n    effort: []\n"
                     "    time_from_start: {sec: , nanosec: }\n") + sum(len(g) for g in m) for m in matches]
    if sum(per_point) != len(body):
        return None
    try:
        head = _load_yaml(text[:cut], path)
        names = [n.strip() for n in pre.group(1).split(",")]
        cols = [np.array(",".join(m[i] for m in matches).split(","), dtype=np.float64) for i in range(3)]
    except (TrajectoryFormatError, ValueError):
        return None
    n, j = len(matches), len(names)
    if any(c.size != n * j for c in cols) or not isinstance(head, dict):
        return None
    sec = np.array([int(m[3]) for m in matches], dtype=np.float64)
    nsec = np.array([int(m[4]) for m in matches], dtype=np.float64)
    arrays = {"t": sec + 1e-9 * nsec, "q": cols[0].reshape(n, j), "dq": cols[1].reshape(n, j),
              "ddq": cols[2].reshape(n, j), "names": names}
    return head, arrays


def read_ros2(path: str | Path, fast: bool = True) -> Timeline:
    """Read a ``ros2`` YAML file (ours, a bare JointTrajectory message or a goal).

    Args:
        path: the file.
        fast: read files in our own layout line by line instead of with the YAML parser (same
            result, about 100 times faster; anything else goes through the YAML parser).

    Raises:
        TrajectoryFormatError: naming the file and the line, point or field of the problem.
    """
    path = Path(path)
    text = read_input_text(path, "trajectory file")
    parsed = _fast_points(text, path) if fast else None
    if parsed is not None:
        head, arrays = parsed
        return _timeline(path, head, arrays["t"], arrays["q"], arrays["dq"], arrays["ddq"],
                         np.asarray(arrays["names"]))
    data = _load_yaml(text, path)
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"{path}: expected a YAML mapping, got {type(data).__name__}")
    if "joint_trajectory" in data:
        msg = data["joint_trajectory"]
    elif "trajectory" in data:
        msg = data["trajectory"]
    elif "points" in data:
        msg = data
    else:
        raise TrajectoryFormatError(
            f"{path}: no joint_trajectory, trajectory or points key; keys are {sorted(data)}"
        )
    if not isinstance(msg, dict):
        raise TrajectoryFormatError(f"{path}: joint_trajectory must be a mapping")
    t, q, dq, ddq, names = _points(msg, path)
    return _timeline(path, data, t, q, dq, ddq, names)


def _point_range(entry: Any, n: int, where: str, path: Path) -> tuple[int, int]:
    first, last = int(entry["first_point"]), int(entry["last_point"])
    if not 0 <= first <= last < n:
        raise TrajectoryFormatError(f"{path}: {where} spans points {first}..{last}; valid: "
                                    f"0 <= first_point <= last_point <= {n - 1}")
    return first, last


def _timeline(path: Path, data: dict[str, Any], t: np.ndarray, q: np.ndarray, dq: np.ndarray | None,
              ddq: np.ndarray | None, names: np.ndarray) -> Timeline:
    n = q.shape[0]
    segment = np.zeros(n, dtype=np.int64)
    actions: list[GripperAction] = []
    action_rows: list[tuple[int, int]] = []
    raw_metadata = data.get("metadata") or {}
    if not isinstance(raw_metadata, dict):
        raise TrajectoryFormatError(f"{path}: metadata must be a mapping, got {type(raw_metadata).__name__}")
    metadata: dict[str, Any] = dict(raw_metadata)
    try:
        width0 = float(data.get("initial_gripper_width", 0.08))
    except (TypeError, ValueError):
        raise TrajectoryFormatError(f"{path}: initial_gripper_width must be a number [m], got "
                                    f"{data.get('initial_gripper_width')!r}") from None
    notes: tuple[str, ...] = ()
    start_times: list[float | None] | None = None
    if "segments" in data:
        segment[:] = HOLD
        start_times = []
        try:
            for i, s in enumerate(data["segments"]):
                first, last = _point_range(s, n, f"segments[{i}]", path)
                segment[first : last + 1] = i
            for k, a in enumerate(data.get("gripper_actions") or []):
                action_rows.append(_point_range(a, n, f"gripper_actions[{k}]", path))
                actions.append(GripperAction.from_dict(a))
                start = a.get("start_time")
                start_times.append(None if start is None else float(start))
        except TrajectoryFormatError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise TrajectoryFormatError(f"{path}: bad segments or gripper_actions entry: {exc!r}") from exc
        hold = np.zeros(n, dtype=bool)
        for a, b in action_rows:
            hold[a : b + 1] = True
        if np.any((segment == HOLD) != hold):
            row = int(np.argmax((segment == HOLD) != hold))
            raise TrajectoryFormatError(
                f"{path}: point {row} belongs to {'no' if segment[row] == HOLD else 'both a'} "
                "segment and gripper action"
            )
    else:
        notes = ("no segments: read as one arm segment",)
    return Timeline(
        t=t,
        q=q,
        dq=dq,
        ddq=ddq,
        joint_names=tuple(str(x) for x in names),
        segment=segment,
        gripper_actions=tuple(actions),
        action_rows=tuple(action_rows),
        initial_gripper_width=width0,
        source=str(path),
        fmt="ros2",
        notes=notes,
        metadata=metadata,
        action_start_times=None if start_times is None else tuple(start_times),
    )
