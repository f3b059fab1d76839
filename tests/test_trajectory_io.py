"""Round trips of every trajectory format, format detection and located read errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction, GripperEventRecord, gripper_events_from_metadata
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory
from franka_icem.limits import ARM_JOINT_NAMES, HOME_Q
from franka_icem.trajectory_io import (
    CSV_COLUMNS,
    FORMATS,
    HOLD,
    Timeline,
    default_suffix,
    detect_format,
    hold_rows,
    read_timeline,
    read_trajectory,
    sidecar_path,
    timeline_from_trajectory,
    write_trajectory,
)
from franka_icem.trajectory_io.csv_format import classify_column
from tests.trajectory_factory import pick_place_trajectory

DATA = Path(__file__).parent / "data" / "csv"
PRINTED = 0.5e-12  # half the last printed digit of the text formats (12 decimals) [rad]


@pytest.fixture(scope="module")
def traj() -> JointTrajectory:
    return pick_place_trajectory()


def _assert_same(a: JointTrajectory, b: JointTrajectory, tol: float, derivatives: bool = True) -> None:
    assert len(a.segments) == len(b.segments)
    for sa, sb in zip(a.segments, b.segments, strict=True):
        assert sa.num_samples == sb.num_samples
        assert_allclose(sb.q, sa.q, rtol=0, atol=tol)
        if derivatives:
            assert_allclose(sb.dq, sa.dq, rtol=0, atol=tol)
            assert_allclose(sb.ddq, sa.ddq, rtol=0, atol=tol)
    assert b.gripper_actions == a.gripper_actions
    assert b.initial_gripper_width == a.initial_gripper_width


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_is_lossless_to_printed_precision(traj: JointTrajectory, fmt: str, tmp_path: Path) -> None:
    path = tmp_path / f"traj{default_suffix(fmt)}"
    written = write_trajectory(traj, path, fmt)
    assert detect_format(path) == fmt
    back = read_trajectory(path)
    tol = 0.0 if fmt == "json" else PRINTED
    _assert_same(traj, back, tol, derivatives=fmt != "libfranka")
    if fmt == "libfranka":
        assert written == [path, sidecar_path(path)]
        assert back.metadata["derivatives"] == "estimated"
        # Central differences of a jerk-limited profile: |error| <= dddq * dt^2 / 6 (+ rounding).
        for sa, sb in zip(traj.segments, back.segments, strict=True):
            assert_allclose(sb.dq[1:-1], sa.dq[1:-1], rtol=0, atol=2500 * SAMPLE_PERIOD**2 / 6 + 1e-8)
    else:
        assert written == [path]
    # a second write of what was read gives identical bytes (the format is a fixed point)
    again = tmp_path / f"again{default_suffix(fmt)}"
    write_trajectory(back, again, fmt)
    if fmt != "libfranka":
        assert again.read_bytes().replace(b"again", b"traj") == path.read_bytes().replace(b"again", b"traj")


def test_timeline_holds_the_arm_still_during_gripper_actions(traj: JointTrajectory) -> None:
    tl = timeline_from_trajectory(traj)
    assert_allclose(np.diff(tl.t), SAMPLE_PERIOD, rtol=0, atol=1e-12)
    assert tl.num_rows == sum(s.num_samples for s in traj.segments) + sum(
        hold_rows(a.duration) for a in traj.gripper_actions
    )
    for (first, last), seg in zip(tl.action_rows, traj.segments, strict=False):
        assert np.all(tl.segment[first : last + 1] == HOLD)
        assert_array_equal(tl.q[first : last + 1], np.repeat(seg.q[-1:], last - first + 1, axis=0))
        assert tl.dq is not None and not np.any(tl.dq[first : last + 1])
    # the gap between two segments' samples is the action's duration
    (_, b0), (a1, _) = tl.segment_rows()[:2]
    assert_allclose(tl.t[a1] - tl.t[b0], traj.gripper_actions[0].duration, atol=1e-9)


def test_csv_header_and_gripper_columns(traj: JointTrajectory, tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    write_trajectory(traj, path, "csv")
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == list(CSV_COLUMNS)
    assert CSV_COLUMNS[:8] == ("t", *ARM_JOINT_NAMES)
    events = [line.split(",")[22] for line in lines[1:]]
    tl = timeline_from_trajectory(traj)
    (first, last) = tl.action_rows[0]
    assert set(events[first : last + 1]) == {"grasp"}
    assert events[first - 1] == "none" and events[last + 1] == "none"
    width_col = CSV_COLUMNS.index("gripper_width")
    widths = [float(line.split(",")[width_col]) for line in lines[1:]]
    assert widths[0] == 0.08 and widths[first] == 0.04 and widths[-1] == 0.08


def test_trailing_gripper_action_round_trips(tmp_path: Path) -> None:
    base = pick_place_trajectory()
    traj = JointTrajectory(segments=base.segments[:1],
                           gripper_actions=(GripperAction("move", 0.03, duration=0.0),))
    for fmt in FORMATS:
        path = tmp_path / f"t_{fmt}{default_suffix(fmt)}"
        write_trajectory(traj, path, fmt)
        back = read_trajectory(path, fmt)
        assert back.gripper_actions == traj.gripper_actions
        assert back.segments[0].num_samples == traj.segments[0].num_samples


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("fr3_joint3", ("position", 3)),
        ("panda_joint7", ("position", 7)),
        ("q_2", ("position", 2)),
        ("joint5", ("position", 5)),
        ("fr3_joint1_vel", ("velocity", 1)),
        ("dq4", ("velocity", 4)),
        ("q6_velocity", ("velocity", 6)),
        ("fr3_joint2_acc", ("acceleration", 2)),
        ("ddq_3", ("acceleration", 3)),
        ("effort1", None),
        ("fr3_joint8", None),
    ],
)
def test_column_names_from_elsewhere(name: str, expected: tuple[str, int] | None) -> None:
    assert classify_column(name) == expected


def test_hand_written_csv_reads(tmp_path: Path) -> None:
    traj = read_trajectory(DATA / "valid_small.csv")
    assert len(traj.segments) == 1 and traj.segments[0].num_samples == 14
    assert_allclose(traj.start_q, np.round(HOME_Q, 6), atol=1e-12)
    assert_allclose(traj.segments[0].q[-1, 0], 54e-6, atol=1e-12)
    assert traj.metadata["derivatives"] == "estimated"
    headerless = read_trajectory(DATA / "valid_small_headerless.csv")
    assert detect_format(DATA / "valid_small_headerless.csv") == "libfranka"
    assert_allclose(headerless.segments[0].q, traj.segments[0].q[:13], atol=0)
    tl = read_timeline(DATA / "valid_small.csv")
    assert tl.joint_names == ("q1", "q2", "q3", "q4", "q5", "q6", "q7")
    assert tl.dq is None and tl.lines is not None and int(tl.lines[0]) == 4


@pytest.mark.parametrize(
    ("file", "message"),
    [
        ("broken_nan.csv", r"broken_nan\.csv:9: q of q2 is not a finite number"),
        ("broken_swapped_header.csv", r"joint columns must be fr3_joint1.*got q2, q1"),
        ("broken_time.csv", r"broken_time\.csv:10: time step 0\.0015 s"),
        ("broken_text_cell.csv", r"broken_text_cell\.csv:12: column 2 \('q1'\) holds 'abc'"),
        ("broken_ragged.csv", r"broken_ragged\.csv:13: 7 cells, expected 8"),
        ("broken_six_joints.csv", r"joint columns must be"),
    ],
)
def test_strict_reader_names_file_line_and_problem(file: str, message: str) -> None:
    with pytest.raises(TrajectoryFormatError, match=message):
        read_trajectory(DATA / file)


def test_format_errors_of_other_formats(tmp_path: Path, traj: JointTrajectory) -> None:
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("joint_trajectory:\n  points: [\n")
    with pytest.raises(TrajectoryFormatError, match=r"bad\.yaml:\d+:\d+: not valid YAML"):
        read_trajectory(bad_yaml)
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"format": "franka-icem/joint-trajectory/1",\n "segments": [}')
    with pytest.raises(TrajectoryFormatError, match=r"bad\.json:2:\d+: not valid JSON"):
        read_trajectory(bad_json)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something/else"}))
    with pytest.raises(TrajectoryFormatError, match="expected 'franka-icem/joint-trajectory/1'"):
        read_trajectory(other)
    # a sidecar that does not match its CSV
    path = tmp_path / "lf.csv"
    write_trajectory(traj, path, "libfranka")
    side = json.loads(sidecar_path(path).read_text())
    side["num_rows"] += 1
    sidecar_path(path).write_text(json.dumps(side))
    with pytest.raises(TrajectoryFormatError, match="num_rows"):
        read_trajectory(path)
    with pytest.raises(TrajectoryFormatError, match="gripper sidecar of a libfranka CSV"):
        detect_format(sidecar_path(path))
    with pytest.raises(TrajectoryFormatError, match="unknown trajectory format 'xml'; valid: csv"):
        write_trajectory(traj, tmp_path / "x.xml", "xml")


def test_ros2_reads_a_bare_joint_trajectory_message(tmp_path: Path) -> None:
    msg = {
        "joint_names": list(ARM_JOINT_NAMES),
        "points": [
            {"positions": HOME_Q.tolist(), "time_from_start": {"sec": 0, "nanosec": k * 1_000_000}}
            for k in range(5)
        ],
    }
    import yaml

    path = tmp_path / "msg.yaml"
    path.write_text(yaml.safe_dump(msg))
    tl = read_timeline(path)
    assert tl.dq is None and tl.num_rows == 5 and tl.num_segments == 1
    traj = tl.to_trajectory()
    assert_allclose(traj.segments[0].q, np.repeat(HOME_Q[None], 5, axis=0))


def test_hold_rows_that_move_are_rejected_by_the_strict_reader(traj: JointTrajectory, tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    write_trajectory(traj, path, "csv")
    lines = path.read_text().splitlines()
    first, _ = timeline_from_trajectory(traj).action_rows[0]
    cells = lines[first + 2].split(",")
    cells[1] = f"{float(cells[1]) + 0.01:.12f}"
    lines[first + 2] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    message = rf"t\.csv:{first + 3}: the arm moves during the gripper grasp"
    with pytest.raises(TrajectoryFormatError, match=message):
        read_trajectory(path)


def test_ros2_fast_reader_equals_the_yaml_parser(traj: JointTrajectory, tmp_path: Path) -> None:
    from franka_icem.trajectory_io.ros2_format import read_ros2

    path = tmp_path / "t.yaml"
    write_trajectory(traj, path, "ros2")
    fast, slow = read_ros2(path, fast=True), read_ros2(path, fast=False)
    for name in ("t", "q", "dq", "ddq", "segment"):
        assert_array_equal(getattr(fast, name), getattr(slow, name))
    assert fast.gripper_actions == slow.gripper_actions and fast.action_rows == slow.action_rows
    assert fast.joint_names == slow.joint_names and fast.metadata == slow.metadata
    # a file edited by hand (a comment inserted) still reads, through the YAML parser
    text = path.read_text().replace("  points:\n", "  points:  # edited\n", 1)
    edited = tmp_path / "edited.yaml"
    edited.write_text(text)
    assert_array_equal(read_ros2(edited).q, slow.q)


def test_gripper_events_are_read_from_the_ik_metadata() -> None:
    """``metadata["ik"]["events"]`` (the file format) reads as typed records on the timeline and
    writes back as the same entries; metadata without usable events reads as None."""
    entries = [{"waypoint": 0, "close": False, "width": 0.08},
               {"waypoint": 12, "close": True, "width": 0.031}]
    events = gripper_events_from_metadata({"ik": {"events": entries}})
    assert events == (GripperEventRecord(0, False, 0.08), GripperEventRecord(12, True, 0.031))
    assert [e.to_dict() for e in events] == entries
    assert gripper_events_from_metadata({"ik": {"events": [{"waypoint": "3"}]}}) == (GripperEventRecord(3),)
    for bad in (None, {}, {"ik": []}, {"ik": {"events": {}}}, {"ik": {"events": [{"close": True}]}},
                {"ik": {"events": [{"waypoint": "x"}]}}, {"ik": {"events": [[1]]}}):
        assert gripper_events_from_metadata(bad) is None
    q = np.tile(HOME_Q, (2, 1))
    tl = Timeline(t=np.arange(2) * SAMPLE_PERIOD, q=q, dq=None, ddq=None, joint_names=ARM_JOINT_NAMES,
                  segment=np.zeros(2, dtype=np.int64), metadata={"ik": {"events": entries}})
    assert tl.gripper_events == events
    assert Timeline(t=tl.t, q=q, dq=None, ddq=None, joint_names=ARM_JOINT_NAMES,
                    segment=tl.segment).gripper_events is None
