"""Replay of 1 kHz trajectories on the FR3 in the FR3 scene of their twin.

The trajectories come from scripted pick-and-place plans (tests/replay_cases.py) through the
project's IK (mink) and retiming; a plan shifted by 5 cm, one that drives the fingers into the
table and one that lands the hand on the block are re-solved the same way.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from franka_icem.cartesian_plan import CartesianPlan, save_plan
from franka_icem.cli import app
from franka_icem.errors import ConfigError
from franka_icem.gripper import GripperAction
from franka_icem.io_utils import sha256_file
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.replay import (
    FR3Scene,
    GeomRole,
    GraspWindow,
    ReplayConfig,
    ReplayReport,
    episode_from_dict,
    find_plan,
    load_replay_inputs,
    replay_file,
    replay_trajectory,
    twin_for_plan,
)
from franka_icem.replay.contacts import ContactRecorder, classify_contacts
from franka_icem.replay.judges import grasp_windows as _grasp_windows
from franka_icem.replay.replayer import path_distances
from franka_icem.replay.sources import twin_from_record
from franka_icem.trajectory_io import write_trajectory
from franka_icem.twin import TwinEnv, default_twin
from tests import replay_cases as rc

ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def scene() -> FR3Scene:
    return FR3Scene(rc.twin())


@functools.cache
def case(name: str) -> tuple[CartesianPlan, JointTrajectory]:
    cfg = rc.twin()
    if name == "good":
        plan = rc.pick_place_plan(cfg, rc.episode(cfg))
    elif name == "shifted":  # every waypoint after the start 5 cm further along x: beside the block
        plan = rc.pick_place_plan(cfg, rc.episode(cfg), shift=(0.05, 0.0, 0.0))
    elif name == "in_air":  # the goal 0.15 m above the table: hold the block there
        plan = rc.pick_place_plan(cfg, rc.episode(cfg, goal_lift=0.15), release=False)
    elif name == "table":  # 10 cm short of the block, down to TCP z = -5 mm: fingertips in the table
        base = rc.pick_place_plan(cfg, rc.episode(cfg), shift=(-0.10, 0.0, 0.0))
        tcp = np.array(base.tcp)
        tcp[:, 2] = np.where(tcp[:, 2] < 0.03, -0.005, tcp[:, 2])
        plan = dataclasses.replace(base, tcp=tcp)
    elif name == "hand_on_block":  # 12 cm along y and TCP at z = 11 mm: the 0.2 m long hand housing
        # (its bottom 36 mm above the TCP) lands on the 50 mm block, the fingertips stay off the table
        plan = rc.pick_place_plan(cfg, rc.episode(cfg), shift=(0.0, 0.12, 0.0), grasp_depth=0.014)
    else:
        raise KeyError(name)
    # the IK keeps the arm out of the table; the faulty cases are solved without obstacles
    obstacles = () if name in ("table", "hand_on_block") else None
    return plan, rc.trajectory(plan, obstacles=obstacles)


@functools.cache
def report(name: str, feedforward: str = "velocity") -> ReplayReport:
    plan, traj = case(name)
    cfg = ReplayConfig(feedforward=feedforward)  # type: ignore[arg-type]
    return replay_trajectory(traj, plan, rc.twin(), cfg, scene=scene())


def test_grasp_windows_run_from_the_previous_release_to_the_retreat() -> None:
    """Stack-like: grasp block 0, release it, close the empty hand, open, grasp block 1. The
    fingers may touch block 1 from block 0's retreat on (a pad brushing it before the hand opens
    for it is part of grasping it), block 0 until the hand has retreated from it."""
    move = functools.partial(GripperAction, "move")
    acts = [move(0.08), GripperAction("grasp", 0.047, force=20.0), move(0.08), move(0.0), move(0.08),
            GripperAction("grasp", 0.047, force=20.0), move(0.08)]
    traj = type("T", (), {"gripper_actions": acts})()
    seg_rows = [(100 * k, 100 * (k + 1)) for k in range(len(acts) + 1)]  # segment k precedes action k
    action_rows = tuple((100 * (k + 1), 100 * (k + 1)) for k in range(len(acts)))
    widths_before = [0.08, 0.08, 0.047, 0.08, 0.0, 0.08, 0.047]
    targets = [None, 0, None, None, None, 1, None]
    w0, w1 = _grasp_windows(traj, action_rows, seg_rows, targets, 900, widths_before)  # type: ignore[arg-type]
    assert (w0.object_index, w1.object_index) == (0, 1)
    # block 0: from the start to the end of the retreat after its release (segment 3)
    assert_allclose((w0.t_start, w0.t_end), (0.0, 0.401))
    # block 1: from there on, so through the empty close and the opening (segments 4 and 5)
    assert_allclose((w1.t_start, w1.t_end), (0.401, 0.801))


# --- the three behaviours the issue asks for ----------------------------------------------------
def test_correct_pick_and_place_succeeds_on_the_fr3() -> None:
    rep = report("good")
    assert rep.passed, rep.summary()
    assert rep.reasons == ()
    assert rep.success
    assert rep.object_errors.shape == (1,)
    assert rep.object_errors[0] < 0.01  # placed within 1 cm of the goal (threshold 5 cm)
    assert rep.num_unplanned_contacts == 0
    # tight tracking: the velocity feed-forward servo follows within about 1 mrad / 1.5 mm
    assert np.max(rep.joint_tracking_max) < 3e-3
    assert rep.tcp_tracking_max < 2.5e-3
    assert rep.plan_deviation_max < 3e-3
    assert rep.plan_coverage_max < 3e-3
    assert np.all(rep.peak_torque < 0.9 * rep.tau_max)
    grasp = [g for g in rep.gripper if g.action.kind == "grasp"]
    assert len(grasp) == 1 and grasp[0].grasped and grasp[0].target_object == 0
    assert [w.object_index for w in rep.grasp_windows] == [0]
    # the block left the table with the hand and the hand squeezed with the grasp's force
    rec = rep.recording
    assert rec is not None
    lifted = rec.objects_pos[:, 0, 2] > 0.06
    assert np.any(lifted)
    assert_allclose(np.abs(rec.gripper_force[lifted]), grasp[0].action.force, atol=0.5)
    json.dumps(rep.to_dict())  # JSON-ready


def test_trajectory_shifted_by_5cm_misses_the_block() -> None:
    rep = report("shifted")
    assert not rep.passed
    assert rep.reasons[0].startswith("task not solved")
    assert not rep.success
    ep = rc.episode(rc.twin())
    start_to_goal = float(np.linalg.norm(ep.object_start[0, :3] - ep.goals[0]))
    # the block never moved: its error is the start-to-goal distance
    assert_allclose(rep.object_errors[0], start_to_goal, atol=2e-3)
    assert_allclose(rep.object_final[0], ep.object_start[0, :3], atol=2e-3)
    assert any(r.startswith("grasp failed") for r in rep.reasons)
    assert rep.num_unplanned_contacts == 0  # it misses cleanly, beside the block
    assert rep.gripper[1].target_object is None


def test_fingers_driven_into_the_table_are_unplanned_contact() -> None:
    rep = report("table")
    assert not rep.passed
    table = [e for e in rep.unplanned_contacts if e.other_geom == "table"]
    assert table, rep.summary()
    assert {e.kind for e in table} == {"finger-static"}
    assert {e.robot_body for e in table} == {"fr3_leftfinger", "fr3_rightfinger"}
    assert max(e.max_penetration for e in table) > 1e-3
    assert any(r.startswith("unplanned contact (finger-static)") for r in rep.reasons)
    # the contact happens at the bottom of the descent, i.e. while the TCP is below 1 cm
    rec = rep.recording
    assert rec is not None
    first = min(e.t_start for e in table)
    k = round(first / 1e-3)
    assert rec.tcp[k, 2] < 0.01


def test_hand_housing_on_the_block_is_unplanned_contact() -> None:
    rep = report("hand_on_block")
    assert not rep.passed
    hits = [e for e in rep.unplanned_contacts if e.kind == "arm-object"]
    assert hits and hits[0].robot_body == "fr3_hand" and hits[0].other_geom == "object0"


def test_block_held_at_an_in_air_goal_counts_as_success() -> None:
    rep = report("in_air")
    assert rep.passed, rep.summary()
    rec = rep.recording
    assert rec is not None and rec.objects_pos[-1, 0, 2] > 0.15


def test_without_velocity_feedforward_the_servo_lags() -> None:
    with_ff, without = report("good"), report("good", "none")
    assert np.max(without.joint_tracking_max) > 3.0 * np.max(with_ff.joint_tracking_max)


# --- contact classification ---------------------------------------------------------------------
def _geom(sc: FR3Scene, name: str) -> int:
    return int(mujoco.mj_name2id(sc.model, mujoco.mjtObj.mjOBJ_GEOM, name))


def test_geom_roles() -> None:
    sc = scene()
    assert sc.geom_role[_geom(sc, "table")] == GeomRole.STATIC
    assert sc.geom_role[_geom(sc, "object0")] == GeomRole.OBJECT
    assert sc.geom_object[_geom(sc, "object0")] == 0
    assert sc.geom_role[_geom(sc, "fr3_leftfinger_pad")] == GeomRole.FINGER
    assert sc.geom_role[_geom(sc, "fr3_hand_collision0")] == GeomRole.ARM
    assert sc.geom_role[_geom(sc, "fr3_link3_collision0")] == GeomRole.ARM


class _Records(ContactRecorder):
    """A recorder filled by hand: (step, robot geom, other geom, penetration, force)."""

    def __init__(self, sc: FR3Scene, rows: list[tuple[int, int, int, float, float]]) -> None:
        super().__init__(sc)
        for step, g1, g2, pen, force in rows:
            self._step.append(step)
            self._g1.append(g1)
            self._g2.append(g2)
            self._pen.append(pen)
            self._force.append(force)


def test_contact_classification_rules() -> None:
    sc = scene()
    pad, hand, link0, link3 = (_geom(sc, n) for n in ("fr3_leftfinger_pad", "fr3_hand_collision0",
                                                      "fr3_link0_collision0", "fr3_link3_collision0"))
    table, block, link5 = _geom(sc, "table"), _geom(sc, "object0"), _geom(sc, "fr3_link5_collision0")
    rows = [
        (100, pad, block, 1e-3, 5.0),      # finger on the target inside its window: planned
        (101, pad, block, 1e-3, 5.0),
        (900, pad, block, 1e-3, 5.0),      # same pair after the window: unplanned
        (200, link0, table, 0.0, 50.0),    # the base on the table: allow-listed
        (300, hand, block, 2e-3, 3.0),     # hand housing on an object: unplanned
        (400, link3, link5, 1e-3, 1.0),    # self contact: unplanned
        (500, pad, table, 1e-3, 9.0),      # fingertip on the table: unplanned
        (501, pad, table, 2e-3, 12.0),     # ... merged into the same event
    ]
    rec = _Records(sc, rows)
    times = np.arange(1001) * 1e-3
    windows = [GraspWindow(object_index=0, t_start=0.05, t_end=0.5, action_index=1)]
    events, planned = classify_contacts(rec, times, windows, "pick_and_place", ReplayConfig())
    kinds = [(e.kind, e.robot_geom, e.other_geom) for e in events]
    assert kinds == [
        ("arm-object", "fr3_hand_collision0", "object0"),
        ("self", "fr3_link3_collision0", "fr3_link5_collision0"),
        ("finger-static", "fr3_leftfinger_pad", "table"),
        ("finger-object", "fr3_leftfinger_pad", "object0"),
    ]
    assert planned == 3
    table_event = events[2]
    assert_allclose((table_event.t_start, table_event.t_end), (0.5, 0.501))
    assert_allclose((table_event.max_penetration, table_event.max_force), (2e-3, 12.0))
    # a pushing task may touch its objects with the fingers and the hand at any time
    push, _ = classify_contacts(rec, times, [], "push", ReplayConfig())
    assert [e.kind for e in push] == ["self", "finger-static"]
    # fingertips on the table can be allowed explicitly
    lenient, _ = classify_contacts(rec, times, windows, "pick_and_place",
                                   ReplayConfig(finger_static_contact_unsafe=False))
    assert "finger-static" not in {e.kind for e in lenient}
    # numerical touching (under 0.05 N and 0.05 mm) is no contact; either above it is
    sc = scene()
    pad, block = _geom(sc, "fr3_leftfinger_pad"), _geom(sc, "object0")
    faint = _Records(sc, [(700, pad, block, 1e-5, 0.01)])
    assert classify_contacts(faint, times, [], "pick_and_place", ReplayConfig())[0] == []
    for pen, force in ((1e-4, 0.01), (1e-5, 0.2)):
        firm = _Records(sc, [(700, pad, block, pen, force)])
        assert len(classify_contacts(firm, times, [], "pick_and_place", ReplayConfig())[0]) == 1


# --- inputs ----------------------------------------------------------------------------------
def test_episode_round_trip() -> None:
    ep = rc.episode(rc.twin(), goal_lift=0.1)
    back = episode_from_dict(json.loads(json.dumps(ep.to_dict())))
    for name in ("gripper_start", "object_start", "object_size", "goals"):
        assert_allclose(getattr(back, name), getattr(ep, name), rtol=0, atol=0)
    assert back.task == ep.task and back.extras == ep.extras
    with pytest.raises(ConfigError, match="goals"):
        episode_from_dict({k: v for k, v in ep.to_dict().items() if k != "goals"})


def test_path_distances_against_brute_force() -> None:
    rng = np.random.default_rng(3)
    path = rng.normal(size=(6, 3))
    pts = rng.normal(size=(50, 3))
    s = np.linspace(0, 1, 20001)[:, None]
    dense = np.concatenate([a + s * (b - a) for a, b in itertools.pairwise(path)])
    brute = np.array([np.min(np.linalg.norm(dense - p, axis=1)) for p in pts])
    assert_allclose(path_distances(pts, path), brute, atol=1e-4)


def test_mismatched_inputs_are_refused() -> None:
    plan, traj = case("good")
    shifted_plan, _ = case("shifted")
    with pytest.raises(ConfigError, match="plan_sha256"):
        replay_trajectory(traj, shifted_plan, rc.twin(), scene=scene())
    with pytest.raises(ConfigError, match="task"):
        replay_trajectory(traj, plan, default_twin("push"))
    no_episode = dataclasses.replace(plan, metadata={})
    with pytest.raises(ConfigError, match="episode"):
        replay_trajectory(dataclasses.replace(traj, metadata={}), no_episode, rc.twin(), scene=scene())


def test_plan_and_twin_are_found_from_the_file(tmp_path: Path) -> None:
    plan, traj = case("good")
    save_plan(plan, tmp_path / "pp.plan.json")
    write_trajectory(traj, tmp_path / "pp.csv", "csv")
    found, notes = find_plan(tmp_path / "pp.csv", traj)
    assert found == tmp_path / "pp.plan.json" and "hash matches" in notes[0]
    # a plan beside the file that is not the trajectory's is refused
    other, _ = case("shifted")
    save_plan(other, tmp_path / "other.plan.json")
    write_trajectory(traj, tmp_path / "other.csv", "csv")
    with pytest.raises(ConfigError, match="plan_sha256"):
        find_plan(tmp_path / "other.csv", traj)
    write_trajectory(traj, tmp_path / "lonely.csv", "csv")
    with pytest.raises(ConfigError, match="--plan"):
        find_plan(tmp_path / "lonely.csv", traj)
    inputs = load_replay_inputs(tmp_path / "pp.csv")
    assert inputs.plan.sha256() == plan.sha256()
    assert inputs.twin == rc.twin()


def test_twin_is_the_one_the_plan_was_made_in(tmp_path: Path) -> None:
    plan, _ = case("good")
    text = (ROOT / "scenes" / "pick_and_place.toml").read_text()
    twin_file = tmp_path / "twin.toml"
    twin_file.write_text(text)
    meta = {**plan.metadata, "twin_file": str(twin_file), "twin_sha256": sha256_file(twin_file)}
    recorded = dataclasses.replace(plan, metadata=meta)
    cfg, path, _ = twin_for_plan(recorded)
    assert path == twin_file and cfg.table == rc.twin().table
    # the file changed after planning: the plan's recorded copy is used, and said so
    twin_file.write_text(text.replace("friction = 1.0", "friction = 0.8", 1))
    cfg, path, notes = twin_for_plan(recorded)
    assert path is None and cfg.table.friction == 1.0
    assert any("changed since the plan" in n for n in notes)
    assert twin_from_record(plan.metadata["twin"]) == dataclasses.replace(rc.twin(), source=None,
                                                                          source_sha256=None)
    # ... and without a recorded copy it is refused
    bare = dataclasses.replace(recorded, metadata={k: v for k, v in meta.items() if k != "twin"})
    with pytest.raises(ConfigError, match="changed since the plan"):
        twin_for_plan(bare)
    _, path, notes = twin_for_plan(bare, twin=twin_file)  # explicit: used, with a note
    assert path == twin_file and any("differs" in n for n in notes)


@pytest.mark.slow
def test_every_exported_format_replays_alike(tmp_path: Path) -> None:
    from franka_icem.export import export_trajectory
    from franka_icem.validation import validate_trajectory

    plan, traj = case("good")
    plan_path = save_plan(plan, tmp_path / "src" / "pp.plan.json")
    valid = validate_trajectory(traj, plan=plan)
    errors = []
    for fmt, name in (("csv", "a.csv"), ("libfranka", "b.csv"), ("ros2", "c.yaml"), ("json", "d.json")):
        export_trajectory(traj, fmt, tmp_path / name, valid, force=True, source_plan=plan_path,
                          plan_sha256=plan.sha256())
        rep, _ = replay_file(tmp_path / name)
        assert rep.passed, (fmt, rep.summary())
        assert rep.source["plan"] == str(plan_path)
        errors.append(rep.object_errors[0])
    assert_allclose(errors, report("good").object_errors[0], atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(("task", "seed"), [("push", 0), ("pick_and_place", 3), ("stack", 0), ("shelf1", 0)])
def test_scripted_twin_plans_solve_their_task_on_the_fr3(task: str, seed: int) -> None:
    """The sim-to-sim proof on the twin's own scripted executions: twin plan -> IK -> retiming ->
    replay on the FR3 in the FR3 scene of the same twin."""
    plan = rc.scripted_twin_plan(task, seed)
    assert plan.success, f"the scripted policy does not solve {task} seed {seed} in the twin"
    cfg = rc.twin() if task == "pick_and_place" else default_twin(task)
    rep = replay_trajectory(rc.trajectory(plan), plan, cfg)
    assert rep.passed, rep.summary()
    assert np.max(rep.joint_tracking_max) < 3e-3 and rep.tcp_tracking_max < 3e-3


# --- CLI, video and plots --------------------------------------------------------------------------
def test_cli_exit_codes(tmp_path: Path) -> None:
    runner = CliRunner()
    for name, code in (("good", 0), ("shifted", 1)):
        plan, traj = case(name)
        save_plan(plan, tmp_path / f"{name}.plan.json")
        write_trajectory(traj, tmp_path / f"{name}.trajectory.json", "json")
        res = runner.invoke(app, ["replay", str(tmp_path / f"{name}.trajectory.json"), "--json"])
        assert res.exit_code == code, res.output
        data = json.loads(res.output)
        assert data["passed"] is (code == 0)
        if code:
            assert data["reasons"][0].startswith("task not solved")
    write_trajectory(case("good")[1], tmp_path / "orphan.csv", "csv")
    res = runner.invoke(app, ["replay", str(tmp_path / "orphan.csv")])
    assert res.exit_code == 2 and "--plan" in res.output


def _twin_plan(steps: int = 12) -> CartesianPlan:
    """A short plan recorded from the twin itself (smooth actions, gripper closing halfway)."""
    cfg = rc.twin()
    env = TwinEnv(cfg)
    ep = rc.episode(cfg)
    env.reset_to(ep)
    tcp, width, actions = [env.tcp], [env.finger_width], []
    for k in range(steps):
        a = np.array([0.4 * np.sin(0.3 * k), 0.3, -0.2, 1.0 if k < steps // 2 else -1.0])
        env.step(a)
        actions.append(a)
        tcp.append(env.tcp)
        width.append(env.finger_width)
    acts = np.array(actions)
    return CartesianPlan(tcp=np.array(tcp), gripper=acts[:, 3], gripper_width=np.array(width), actions=acts,
                         dt=env.control_dt, task="pick_and_place", success=False,
                         metadata={"episode": ep.to_dict(),
                                   "twin_file": "scenes/pick_and_place.toml (default)"})


def test_video_plots_and_show_plan(tmp_path: Path) -> None:
    """Runs the CLI in a fresh interpreter: MUJOCO_GL must be set before MuJoCo is imported."""
    plan, traj = case("good")
    save_plan(plan, tmp_path / "pp.plan.json")
    write_trajectory(traj, tmp_path / "pp.trajectory.json", "json")
    save_plan(_twin_plan(), tmp_path / "twin.plan.json")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONPATH": str(ROOT)}
    small = ["--fps", "4", "--width", "160", "--height", "128", "--speed", "2"]
    res = subprocess.run([sys.executable, "-m", "franka_icem", "replay", str(tmp_path / "pp.trajectory.json"),
                          "--video", str(tmp_path / "fr3.mp4"), "--plots", str(tmp_path / "plots"), *small],
                         env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    res = subprocess.run([sys.executable, "-m", "franka_icem", "show-plan", str(tmp_path / "twin.plan.json"),
                          "--video", str(tmp_path / "twin.mp4"), *small],
                         env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0.00 mm" in res.stdout  # the twin re-simulation reproduces the recorded TCP exactly
    import imageio.v2 as iio

    fr3 = iio.mimread(tmp_path / "fr3.mp4")
    duration = report("good").duration
    assert abs(len(fr3) - (int(duration / 2 * 4) + 1)) <= 1
    assert fr3[0].shape == (128, 160, 3)
    assert np.std(fr3[len(fr3) // 2]) > 5.0  # a picture, not a blank frame
    twin = iio.mimread(tmp_path / "twin.mp4")
    assert len(twin) == int(12 * 0.04 / 2 * 4) + 1
    from franka_icem.replay.plots import PLOT_FILES

    for name in PLOT_FILES:
        png = tmp_path / "plots" / name
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # gripper actions: the hand opens (move), grasps, and opens again
    assert [g.kind for g in traj.gripper_actions] == ["move", "grasp", "move"]
    assert isinstance(traj.gripper_actions[1], GripperAction)
