"""``franka-icem execute`` against a simulated FR3 (franky-sim on 127.0.0.1) and its pre-flight.

The simulated robot is ``franka-icem sim-robot`` in a subprocess that each test starts and stops
itself (SIGINT to its pid, bounded waits), bound to 127.0.0.1 only. The trajectory is the real
export (IK, retiming, validation, manifest) of the shipped scripted stack plan
``tests/data/execute/stack_scripted.plan.json`` (6 segments, 2 grasps, 3 opens; ~3 s to export).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from franka_icem.errors import ConfigError, ExecutionRefused
from franka_icem.execute import (
    LOG_COLUMNS,
    ExecuteConfig,
    check_trajectory_file,
    execute_trajectory,
    segment_reference,
    start_offset,
)
from franka_icem.export.manifest import manifest_path
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.trajectory_io import read_trajectory

DATA = Path(__file__).resolve().parent / "data" / "execute"
PLAN = DATA / "stack_scripted.plan.json"
HOST = "127.0.0.1"
SERVER_START_TIMEOUT = 90.0
"""[s] longest wait for franky-sim to accept connections (the CI machine may be busy)."""

FINAL_ERROR_LIMIT = 0.005
"""[rad] the issue's bound on the error at each segment end."""
STRETCH_LIMIT = 1.1
"""The issue's bound on executed over file duration."""


def _sim_available() -> str | None:
    try:
        import franky  # noqa: F401
        import franky_sim  # noqa: F401
    except ImportError as exc:
        return f"franky-control / franky-sim not installed ({exc}); pip install -e '.[test]'"
    return None


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((HOST, port))
        except OSError:
            return False
    return True


needs_sim = pytest.mark.skipif(_sim_available() is not None, reason=str(_sim_available()))


class SimRobot:
    """``franka-icem sim-robot`` in a subprocess on 127.0.0.1."""

    def __init__(self, trajectory: Path, state_out: Path, at_start: bool, objects: bool = True) -> None:
        if not (_port_free(1337) and _port_free(1338)):
            pytest.skip("127.0.0.1 ports 1337/1338 are in use by another robot server")
        cmd = [sys.executable, "-m", "franka_icem", "sim-robot", str(trajectory),
               "--state-out", str(state_out)]
        cmd += ["--at-start"] if at_start else []
        cmd += [] if objects else ["--no-objects"]
        self.state_out = state_out
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        ready = threading.Event()

        def read() -> None:
            assert self.proc.stdout is not None
            for line in self.proc.stdout:
                self.lines.append(line.rstrip())
                if "ready on 127.0.0.1" in line:
                    ready.set()

        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while not ready.wait(0.1):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                break
        if not ready.is_set():
            self.stop()
            raise RuntimeError("franky-sim did not start: " + " | ".join(self.lines[-10:]))

    def stop(self) -> dict[str, object]:
        """Stop the server (SIGINT to its pid) and return its final-state JSON."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self.reader.join(timeout=5)
        if self.state_out.is_file():
            return dict(json.loads(self.state_out.read_text()))
        return {}


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The validated CSV export (with manifest) of the shipped scripted stack plan."""
    from franka_icem.export.pipeline import export_from_plan

    out = tmp_path_factory.mktemp("execute") / "stack_scripted.csv"
    result = export_from_plan(PLAN, "csv", out)
    assert result.passed
    return out


@pytest.fixture
def sim_factory(tmp_path: Path) -> Iterator[list[SimRobot]]:
    started: list[SimRobot] = []
    yield started
    for s in started:
        s.stop()


def _start(sim_factory: list[SimRobot], trajectory: Path, tmp_path: Path, at_start: bool) -> SimRobot:
    sim = SimRobot(trajectory, tmp_path / f"final{len(sim_factory)}.json", at_start=at_start)
    sim_factory.append(sim)
    return sim


# --- without a robot ---------------------------------------------------------------------------
def test_a_ctrl_c_a_library_swallows_is_still_seen() -> None:
    """ctrl_c_latch: a SIGINT whose KeyboardInterrupt some call consumed (as a franky call that
    checks Python's signals itself may) stays latched, and the polling loops' check raises it
    once; outside the latch, Python's handler is back."""
    import os

    from franka_icem.execute.franky_link import CTRL_C, _raise_if_ctrl_c, ctrl_c_latch

    before = signal.getsignal(signal.SIGINT)
    with ctrl_c_latch():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here
        except KeyboardInterrupt:
            pass  # swallowed
        assert CTRL_C.is_set()
        with pytest.raises(KeyboardInterrupt):
            _raise_if_ctrl_c()
        _raise_if_ctrl_c()  # raised once: unlatched
    assert signal.getsignal(signal.SIGINT) is before and not CTRL_C.is_set()


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match="speed-factor"):
        ExecuteConfig(host=HOST, speed_factor=1.5)
    with pytest.raises(ConfigError, match="motion"):
        ExecuteConfig(host=HOST, motion="teleport")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="host"):
        ExecuteConfig(host=" ")


def test_segment_reference_scales_time_not_path(exported: Path) -> None:
    seg = read_trajectory(exported).segments[1]
    full = segment_reference(seg, 1.0)
    np.testing.assert_array_equal(full.q, seg.q)
    half = segment_reference(seg, 0.5)
    assert half.num_samples == 2 * (seg.q.shape[0] - 1) + 1
    np.testing.assert_allclose(half.q[::2], seg.q, atol=1e-12)
    np.testing.assert_allclose(half.dq[::2], 0.5 * seg.dq, atol=1e-12)
    np.testing.assert_allclose(half.ddq[::2], 0.25 * seg.ddq, atol=1e-12)
    np.testing.assert_array_equal(half.q[-1], seg.q[-1])
    assert half.duration == pytest.approx(2 * (seg.q.shape[0] - 1) * SAMPLE_PERIOD)


def test_preflight_accepts_the_validated_export(exported: Path) -> None:
    pre = check_trajectory_file(exported)
    assert pre.overrides == ()
    assert pre.manifest is not None and pre.manifest["status"] == "validated"


def _copy_export(exported: Path, dst: Path) -> Path:
    out = dst / exported.name
    out.write_bytes(exported.read_bytes())
    manifest_path(out).write_bytes(manifest_path(exported).read_bytes())
    return out


def test_preflight_refuses_without_manifest(exported: Path, tmp_path: Path) -> None:
    f = tmp_path / "bare.csv"
    f.write_bytes(exported.read_bytes())
    with pytest.raises(ExecutionRefused, match="no export manifest"):
        check_trajectory_file(f)
    pre = check_trajectory_file(f, force=True)
    assert len(pre.overrides) == 1 and "manifest" in pre.overrides[0]


def test_preflight_refuses_unvalidated_manifest(exported: Path, tmp_path: Path) -> None:
    f = _copy_export(exported, tmp_path)
    m = json.loads(manifest_path(f).read_text())
    m["status"], m["validation_passed"] = "FAILED_VALIDATION_FORCED", False
    manifest_path(f).write_text(json.dumps(m))
    with pytest.raises(ExecutionRefused, match="FAILED_VALIDATION_FORCED"):
        check_trajectory_file(f)


def test_preflight_refuses_a_changed_file(exported: Path, tmp_path: Path) -> None:
    f = _copy_export(exported, tmp_path)
    text = f.read_text().splitlines()
    text[5] = text[5].replace("0.", "1.", 1)
    f.write_text("\n".join(text) + "\n")
    with pytest.raises(ExecutionRefused, match="sha256"):
        check_trajectory_file(f)


def test_start_offset_names_the_joint() -> None:
    q0 = np.zeros(7)
    q = q0.copy()
    q[3] = -0.2
    off = start_offset(q, q0)
    assert off.joint == 3 and off.max_abs == pytest.approx(0.2)
    assert "fr3_joint4" in off.describe()


def test_cli_refuses_unvalidated_file_with_exit_2(exported: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from franka_icem.cli import app

    f = tmp_path / "bare.csv"
    f.write_bytes(exported.read_bytes())
    res = CliRunner().invoke(app, ["execute", str(f), "--host", HOST])
    assert res.exit_code == 2, res.output
    assert "no export manifest" in " ".join(res.output.split())


# --- against franky-sim ------------------------------------------------------------------------
def _log_rows(path: Path) -> list[dict[str, str]]:
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    rows = list(csv.DictReader(io.StringIO("\n".join(lines))))
    assert rows and list(rows[0].keys()) == list(LOG_COLUMNS)
    return rows


@needs_sim
@pytest.mark.slow
def test_execute_stack_on_franky_sim_end_to_end(exported: Path, tmp_path: Path,
                                                sim_factory: list[SimRobot]) -> None:
    """The whole product through a real client: the stack export on the simulated FR3 with the
    twin's cubes; the task's success test holds on the simulator's final state."""
    sim = _start(sim_factory, exported, tmp_path, at_start=False)  # franky-sim's own start pose
    cfg = ExecuteConfig(host=HOST, assume_yes=True)
    log = tmp_path / "run.csv"
    report = execute_trajectory(exported, cfg, log_path=log)
    assert report.status == "completed", report.summary_lines()
    assert report.moved_to_start
    traj = read_trajectory(exported)
    assert len(report.segments) == len(traj.segments)
    for s in report.segments:
        assert s.settled, s
        assert np.max(np.abs(s.final_error)) < FINAL_ERROR_LIMIT, s
    assert report.arm_duration_stretch <= STRETCH_LIMIT
    assert report.duration_stretch <= STRETCH_LIMIT
    assert [h.ok for h in report.hand] == [True] * len(traj.gripper_actions)
    grasps = [h for h in report.hand if h.kind == "grasp"]
    assert grasps and all(h.is_grasped for h in grasps)
    rows = _log_rows(log)
    assert {r["phase"] for r in rows} >= {"approach", "segment", "settle", "hand"}
    assert sum(r["kind"] == "hand" for r in rows) == len(traj.gripper_actions)
    final = sim.stop()
    assert final["task"]["success"] is True, final  # type: ignore[index]


@needs_sim
def test_start_mismatch_refused_without_yes(exported: Path, tmp_path: Path,
                                            sim_factory: list[SimRobot]) -> None:
    sim = _start(sim_factory, exported, tmp_path, at_start=False)
    with pytest.raises(ExecutionRefused, match=r"not at the trajectory's start.*--yes"):
        execute_trajectory(exported, ExecuteConfig(host=HOST))
    asked: list[str] = []
    with pytest.raises(ExecutionRefused, match="not at the trajectory's start"):
        execute_trajectory(exported, ExecuteConfig(host=HOST), confirm=lambda q: asked.append(q) is not None)
    assert asked and "slow joint motion" in asked[0]
    dry = execute_trajectory(exported, ExecuteConfig(host=HOST, dry_run=True))
    assert dry.status == "dry_run" and not dry.moved_to_start and not dry.segments
    assert any("not at the start" in w for w in dry.warnings)
    final = sim.stop()
    q = np.array(final["final_state"]["q"])  # type: ignore[index]
    np.testing.assert_allclose(q, [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785], atol=2e-3)  # never moved


def _with_grasp_width(exported: Path, out: Path, width: float) -> Path:
    """Re-export the trajectory (validated, with manifest) with the first grasp at ``width``."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.export.exporter import export_trajectory
    from franka_icem.validation.validator import validate_trajectory

    traj = read_trajectory(exported)
    k = next(i for i, a in enumerate(traj.gripper_actions) if a.kind == "grasp")
    actions = list(traj.gripper_actions)
    actions[k] = dataclasses.replace(actions[k], width=width)
    traj = dataclasses.replace(traj, gripper_actions=tuple(actions))
    report = validate_trajectory(traj)
    assert report.passed
    export_trajectory(traj, "csv", out, report, source_plan=PLAN, plan_sha256=load_plan(PLAN).sha256())
    return out


@needs_sim
def test_failed_grasp_stops_cleanly_at_rest(exported: Path, tmp_path: Path,
                                            sim_factory: list[SimRobot]) -> None:
    """A grasp width the 5 cm cube cannot meet (2 cm): the hand reports failure, the run stops
    with the arm at rest at the end of the segment before it."""
    bad = _with_grasp_width(exported, tmp_path / "bad_grasp.csv", 0.02)
    _start(sim_factory, bad, tmp_path, at_start=True)
    report = execute_trajectory(bad, ExecuteConfig(host=HOST), log_path=tmp_path / "bad.csv")
    assert report.status == "hand_failed", report.summary_lines()
    assert "hand call 1 (grasp) after segment 1 failed" in report.message
    assert report.at_rest, report.final_speed
    assert len(report.segments) == 2 and report.segments[-1].settled
    failed = report.hand[-1]
    assert not failed.ok and failed.measured_width > 0.04  # stopped on the cube
    rows = _log_rows(tmp_path / "bad.csv")
    assert rows[-1]["kind"] == "note" and "hand_failed" in rows[-1]["note"]


@needs_sim
def test_ctrl_c_during_a_segment_ends_at_rest(exported: Path, tmp_path: Path,
                                              sim_factory: list[SimRobot]) -> None:
    """SIGINT to ``franka-icem execute`` while segment 1 runs: a stop motion, exit code 130, the
    arm at rest, the log kept."""
    _start(sim_factory, exported, tmp_path, at_start=True)
    log, rep = tmp_path / "int.csv", tmp_path / "int.json"
    proc = subprocess.Popen([sys.executable, "-m", "franka_icem", "execute", str(exported), "--host", HOST,
                             "--log", str(log), "--report-json", str(rep)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    out: list[str] = []
    deadline = time.monotonic() + 120
    for line in proc.stdout:
        out.append(line)
        if line.startswith("segment 1/"):
            break
        assert time.monotonic() < deadline, "".join(out)
    time.sleep(0.3)  # well inside segment 1 (1.2 s with the session-10 twin's scripted plan)
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    text = "".join(out) + rest
    assert proc.returncode == 130, text
    assert "INTERRUPTED" in text and "segment 1" in text
    report = json.loads(rep.read_text())
    assert report["status"] == "interrupted" and report["at_rest"] is True
    seg = report["segments"][-1]
    assert seg["index"] == 1 and not seg["completed"]
    rows = _log_rows(log)
    stop = [r for r in rows if r["kind"] == "sample" and r["phase"] == "stop" and r["segment"] == "1"]
    assert len(stop) >= 5
    # at rest after the stop motion: the last 5 readings (20 ms) within 0.5 mrad of each other
    # (franky-sim's idle servo chatters on joint 7 at +-0.08 rad/s with a 0.1 mrad amplitude)
    q = np.array([[float(r[f"fr3_joint{j}"]) for j in range(1, 8)] for r in stop[-5:]])
    assert np.max(np.ptp(q, axis=0)) < 5e-4


def test_a_ctrl_c_while_a_finished_motion_is_joined_stops_the_arm() -> None:
    """The first Ctrl-C can arrive after the polling loop, while the link waits for the motion
    to hand back control (it did under load in CI, and the run then went on to the end): it
    must stop the arm and count as an interrupt, not pass for a second Ctrl-C."""
    from franka_icem.execute.franky_link import FrankyLink

    class Robot:
        def __init__(self) -> None:
            self.polls = 0
            self.moves: list[str] = []

        @property
        def is_in_control(self) -> bool:
            self.polls += 1
            if self.polls == 2:
                raise KeyboardInterrupt
            return self.polls < 4

        def move(self, motion: str, asynchronous: bool = False) -> None:
            self.moves.append(motion)

        def join_motion(self) -> None:
            pass

    link = object.__new__(FrankyLink)
    link.robot = Robot()
    error, late = link._join(None, False, lambda: "stop")
    assert late and error is None and link.robot.moves == ["stop"]
    link.robot = Robot()  # already interrupted in the loop: a second Ctrl-C only waits
    error, late = link._join(None, True, lambda: "stop")
    assert not late and error is None and link.robot.moves == []
