"""Mutation suite: a valid exported trajectory passes; each injected defect is caught with the
right kind at the right time.

The base trajectory is built here with ruckig (tests/trajectory_factory.py), exported to CSV with
the project's writer and read back, so the mutations act on what a file holds. Expected times come
from the injection itself, or from an independent computation (MuJoCo forward kinematics for the
TCP speed; a brute-force distance at every sample for collisions, checking the validator's
conservative advancement).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory, TrajectorySegment
from franka_icem.limits import ARM_JOINT_NAMES, HOME_Q, FR3Limits
from franka_icem.trajectory_io import Timeline, read_timeline, timeline_from_trajectory, write_trajectory
from franka_icem.validation import (
    SceneBox,
    ValidationConfig,
    ValidationReport,
    default_scene_boxes,
    validate_file,
    validate_timeline,
)
from franka_icem.validation.collision_checks import _scene_model
from franka_icem.validation.context import CheckContext, tcp_poses
from franka_icem.validation.robot_model import load_validation_model
from tests.trajectory_factory import SAFE_Q, pick_place_trajectory, ruckig_segment

DATA = Path(__file__).parent / "data" / "csv"
CFG = ValidationConfig()
DT = SAMPLE_PERIOD


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("base") / "base.csv"
    write_trajectory(pick_place_trajectory(), path, "csv")
    return path


@pytest.fixture(scope="module")
def base(exported: Path) -> Timeline:
    return read_timeline(exported)


@pytest.fixture(scope="module")
def base_traj(base: Timeline) -> JointTrajectory:
    return base.to_trajectory()


def test_unmutated_trajectory_passes_every_check(exported: Path) -> None:
    report = validate_file(exported, CFG)
    assert report.passed, report.summary()
    assert {c.name: c.status for c in report.checks} == {
        "kinematics": "passed", "dynamics": "passed", "self_collision": "passed",
        "obstacles": "passed", "cartesian": "passed", "plan": "skipped",
    }
    assert {w.kind for w in report.warnings} <= {"torque_rate"}


def test_hand_written_csv_passes() -> None:
    for name in ("valid_small.csv", "valid_small_headerless.csv"):
        report = validate_file(DATA / name, CFG)
        assert report.passed, report.summary()


# --- helpers ----------------------------------------------------------------------------------
def _with(tl: Timeline, **changes: object) -> Timeline:
    return dataclasses.replace(tl, **changes)  # type: ignore[arg-type]


def _edit(tl: Timeline, name: str, fn: Callable[[np.ndarray], None]) -> Timeline:
    arr = np.array(getattr(tl, name))
    fn(arr)
    return _with(tl, **{name: arr})


def _mid_row(tl: Timeline, segment: int, joint: int, quiet: bool = False) -> int:
    """A row in the middle of a segment (with |ddq| small there when ``quiet``)."""
    first, last = tl.segment_rows()[segment]
    rows = np.arange(first + (last - first) // 4, last - (last - first) // 4)
    if quiet:
        assert tl.ddq is not None
        return int(rows[np.argmin(np.abs(tl.ddq[rows, joint]))])
    return int(rows[rows.size // 2])


def _drop(tl: Timeline, keep: slice) -> Timeline:
    rows = np.arange(tl.num_rows)[keep]
    a = int(rows[0])
    return Timeline(
        t=tl.t[keep], q=tl.q[keep], dq=None if tl.dq is None else tl.dq[keep],
        ddq=None if tl.ddq is None else tl.ddq[keep], joint_names=tl.joint_names,
        segment=tl.segment[keep], gripper_actions=tl.gripper_actions,
        action_rows=tuple((f - a, e - a) for f, e in tl.action_rows), source=tl.source,
        initial_gripper_width=tl.initial_gripper_width,
    )


def _replace_segment(traj: JointTrajectory, index: int, via: list[np.ndarray], scale: float = 0.5,
                     fast: tuple[np.ndarray, np.ndarray] | None = None) -> Timeline:
    """Segment ``index`` replaced by rest-to-rest ruckig moves through ``via`` configurations."""
    seg = traj.segments[index]
    points = [seg.q[0], *via, seg.q[-1]]
    parts = []
    for a, b in itertools.pairwise(points):
        sc = 0.85 if fast is not None and np.allclose(a, fast[0]) and np.allclose(b, fast[1]) else scale
        parts.append(ruckig_segment(a, b, sc))
    new = TrajectorySegment(
        q=np.concatenate([parts[0].q] + [p.q[1:] for p in parts[1:]]),
        dq=np.concatenate([parts[0].dq] + [p.dq[1:] for p in parts[1:]]),
        ddq=np.concatenate([parts[0].ddq] + [p.ddq[1:] for p in parts[1:]]),
    )
    segs = list(traj.segments)
    segs[index] = new
    return timeline_from_trajectory(dataclasses.replace(traj, segments=tuple(segs)))


def _assert_caught(report: ValidationReport, kind: str, t_lo: float, t_hi: float | None = None,
                   joint: str | None = None) -> None:
    t_hi = t_lo if t_hi is None else t_hi
    assert not report.passed
    found = [v for v in report.violations if v.kind == kind and (joint is None or v.joint == joint)]
    assert found, f"no {kind} violation; found {sorted(report.kinds())}"
    first = min(v.time for v in found)
    assert t_lo - 0.5 * DT <= first <= t_hi + 0.5 * DT, (kind, first, t_lo, t_hi)


# --- joint-level defects ----------------------------------------------------------------------
def test_position_over_limit(base: Timeline) -> None:
    k = _mid_row(base, 1, 3)
    lim = CFG.joint_limits
    tl = _edit(base, "q", lambda q: q.__setitem__((k, 3), lim.q_max[3] + 0.05))
    _assert_caught(validate_timeline(tl, CFG), "position", base.t[k], joint="fr3_joint4")


def test_velocity_spike(base: Timeline) -> None:
    k = _mid_row(base, 1, 0)

    def step(q: np.ndarray) -> None:
        q[k:, 0] += 0.01  # one 10 rad/s sample, the rest of the file shifted consistently

    report = validate_timeline(_edit(base, "q", step), CFG)
    _assert_caught(report, "velocity", base.t[k], joint="fr3_joint1")


def test_acceleration_spike(base: Timeline) -> None:
    k = _mid_row(base, 1, 1, quiet=True)
    m = 10
    dv = np.concatenate([np.full(m, 0.02), np.full(m, -0.02)])  # [rad/s] velocity offset pulse

    def pulse(q: np.ndarray) -> None:
        q[k : k + 2 * m, 1] += np.cumsum(dv) * DT

    report = validate_timeline(_edit(base, "q", pulse), CFG)
    _assert_caught(report, "acceleration", base.t[k], joint="fr3_joint2")
    assert "velocity" not in report.kinds()


def test_jerk_spike(base: Timeline) -> None:
    k = _mid_row(base, 1, 2, quiet=True)
    m = 20
    acc = np.concatenate([np.full(m, 6.0), np.full(2 * m, -6.0), np.full(m, 6.0)])  # [rad/s^2]

    def pulse(q: np.ndarray) -> None:
        q[k : k + 4 * m, 2] += np.cumsum(np.cumsum(acc) * DT) * DT

    report = validate_timeline(_edit(base, "q", pulse), CFG)
    _assert_caught(report, "jerk", base.t[k], joint="fr3_joint3")
    assert not {"acceleration", "velocity", "position"} & report.kinds()


def test_position_dependent_velocity_limit(base: Timeline) -> None:
    lim = CFG.joint_limits
    shift = lim.q_max[3] - 0.01 - base.q[:, 3].max()
    tl = _edit(base, "q", lambda q: q.__setitem__((slice(None), 3), q[:, 3] + shift))
    # expected: first backward-difference velocity above the bound at either end of its step
    q4 = tl.q[:, 3]
    v = np.diff(q4) / DT
    _, full_hi = lim.velocity_bounds(tl.q)
    hi = np.minimum(full_hi[:-1, 3], full_hi[1:, 3])
    arm = (tl.segment[1:] >= 0) & (tl.segment[1:] == tl.segment[:-1])
    k = int(np.argmax(arm & (v > hi * (1 + 1e-6)))) + 1
    assert k > 1 and np.all(np.abs(v[arm]) < lim.dq_max[3])
    report = validate_timeline(tl, CFG)
    _assert_caught(report, "position_dependent_velocity", tl.t[k], joint="fr3_joint4")
    assert not {"velocity", "position"} & report.kinds()


def test_start_not_at_rest(base: Timeline) -> None:
    tl = _drop(base, slice(40, None))  # the file now starts 40 ms into the first move
    report = validate_timeline(tl, CFG)
    _assert_caught(report, "start_not_at_rest", float(tl.t[0]))


def test_end_not_at_rest(base: Timeline) -> None:
    tl = _drop(base, slice(None, base.num_rows - 40))
    report = validate_timeline(tl, CFG)
    _assert_caught(report, "end_not_at_rest", float(tl.t[-1]))


def test_segment_discontinuity_and_hold_motion(base: Timeline) -> None:
    first, _ = base.segment_rows()[2]
    tl = _edit(base, "q", lambda q: q.__setitem__((slice(first, None), 4), q[first:, 4] + 0.01))
    _assert_caught(validate_timeline(tl, CFG), "segment_discontinuity", base.t[first], joint="fr3_joint5")
    a, b = base.action_rows[0]
    tl = _edit(base, "q", lambda q: q.__setitem__((slice(a + 100, b + 1), 6), q[a + 100 : b + 1, 6] + 1e-3))
    _assert_caught(validate_timeline(tl, CFG), "hold_motion", base.t[a + 100], joint="fr3_joint7")


def test_start_configuration(base: Timeline) -> None:
    cfg = dataclasses.replace(CFG, start_q=base.q[0] + np.array([0, 0, 0, 0, 0, 0.01, 0]))
    _assert_caught(validate_timeline(base, cfg), "start_configuration", base.t[0], joint="fr3_joint6")
    assert validate_timeline(base, dataclasses.replace(CFG, start_q=base.q[0])).passed


def test_commanded_velocity_mismatch(base: Timeline) -> None:
    k = _mid_row(base, 0, 0)
    assert base.dq is not None
    tl = _edit(base, "dq", lambda dq: dq.__setitem__((k, 0), dq[k, 0] + 0.05))
    _assert_caught(validate_timeline(tl, CFG), "velocity_mismatch", base.t[k], joint="fr3_joint1")


# --- file-level defects (edit the exported CSV text) --------------------------------------------
def _edit_file(src: Path, dst: Path, fn: Callable[[list[list[str]]], None]) -> Path:
    rows = [line.split(",") for line in src.read_text().splitlines()]
    fn(rows)
    dst.write_text("\n".join(",".join(r) for r in rows) + "\n")
    return dst


def test_nan_in_file(exported: Path, base: Timeline, tmp_path: Path) -> None:
    k = _mid_row(base, 2, 2)
    path = _edit_file(exported, tmp_path / "nan.csv", lambda rows: rows[k + 1].__setitem__(3, "nan"))
    report = validate_file(path, CFG)
    _assert_caught(report, "non_finite", base.t[k], joint="fr3_joint3")
    skipped = {c.name for c in report.checks if c.status == "skipped"}
    assert {"dynamics", "self_collision", "cartesian"} <= skipped


def test_non_uniform_time_in_file(exported: Path, base: Timeline, tmp_path: Path) -> None:
    k = _mid_row(base, 1, 0)
    path = _edit_file(exported, tmp_path / "time.csv",
                      lambda rows: rows[k + 1].__setitem__(0, f"{base.t[k] + 0.0004:.4f}"))
    _assert_caught(validate_file(path, CFG), "time_step", base.t[k])


def test_swapped_joint_order_in_file(exported: Path, tmp_path: Path) -> None:
    def swap(rows: list[list[str]]) -> None:
        for r in rows:  # a producer that writes joint 2 before joint 1 (header and data)
            r[1], r[2] = r[2], r[1]
            r[8], r[9] = r[9], r[8]
            r[15], r[16] = r[16], r[15]

    report = validate_file(_edit_file(exported, tmp_path / "swap.csv", swap), CFG)
    _assert_caught(report, "joint_order", 0.0)
    assert {v.joint for v in report.of_kind("joint_order")} == {"fr3_joint1", "fr3_joint2"}


# --- model-based defects ----------------------------------------------------------------------
def _brute_first(tl: Timeline, rows: np.ndarray, pairs: list[int], geom_model: object,
                 clearance: float) -> int:
    import pinocchio as pin

    vm = load_validation_model()
    gd = pin.GeometryData(geom_model)
    q_full = vm.full_q(tl.q, CheckContext(tl, CFG, ()).widths)
    for r in rows.tolist():
        pin.updateGeometryPlacements(vm.model, vm.data, geom_model, gd, q_full[r])
        if min(pin.computeDistance(geom_model, gd, p).min_distance for p in pairs) <= clearance:
            return int(r)
    raise AssertionError("no collision at any sample")


def test_self_collision(base_traj: JointTrajectory) -> None:
    import pinocchio as pin

    q_self = SAFE_Q[1] + np.array([0, 0, 0, -0.9, 0, -0.5, 0])  # hand folded onto the shoulder
    tl = _replace_segment(base_traj, 1, [q_self])
    report = validate_timeline(tl, CFG)
    vm = load_validation_model()
    gm = vm.geom_model
    pairs = [gm.findCollisionPair(pin.CollisionPair(a, b)) for a, b in vm.self_pairs.tolist()]
    first, last = tl.segment_rows()[1]
    expected = _brute_first(tl, np.arange(first, last + 1), pairs, gm, CFG.self_collision_clearance)
    _assert_caught(report, "self_collision", tl.t[expected])


def test_table_collision(base_traj: JointTrajectory) -> None:
    import mujoco
    import pinocchio as pin

    from franka_icem.robot import load_fr3_model

    q_low = SAFE_Q[1] + np.array([0, 1.2, 0, 0, 0, 0, 0])  # shoulder forward: TCP 6 cm below z = 0
    tl = _replace_segment(base_traj, 1, [q_low])
    report = validate_timeline(tl, CFG)
    vm = load_validation_model()
    gm, ids = _scene_model(vm, default_scene_boxes())
    for g in vm.moving_geoms.tolist():
        gm.addCollisionPair(pin.CollisionPair(g, ids["table"]))
    first, last = tl.segment_rows()[1]
    expected = _brute_first(tl, np.arange(first, last + 1), list(range(len(gm.collisionPairs))), gm,
                            CFG.obstacle_clearance)
    _assert_caught(report, "obstacle_collision", tl.t[expected])
    assert any("table" in (v.joint or "") for v in report.of_kind("obstacle_collision"))
    # independent model: MuJoCo's TCP site crosses z = 0 after the first reported contact
    model = load_fr3_model()
    data = mujoco.MjData(model)
    z = []
    for q in tl.q[first : last + 1]:
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        z.append(data.site("tcp").xpos[2])
    crossing = first + int(np.argmax(np.array(z) < 0.0))
    assert tl.t[expected] <= tl.t[crossing]


def test_torque_over_limit_while_holding_a_heavy_object(base: Timeline) -> None:
    vm = load_validation_model()
    grasp_row = base.action_rows[0][0] - 1
    tcp, _ = tcp_poses(vm, base.q[grasp_row])
    heavy = SceneBox(name="anvil", kind="object", position=tcp[0], half_extents=np.full(3, 0.01), mass=15.0)
    obstacles = (*default_scene_boxes(), heavy)
    report = validate_timeline(base, CFG, obstacles=obstacles)
    (grasp_first, _), (release_first, _) = base.action_rows
    _assert_caught(report, "torque", base.t[grasp_first], base.t[release_first])
    assert all(base.t[grasp_first] <= v.time < base.t[release_first] for v in report.of_kind("torque"))
    light = dataclasses.replace(heavy, mass=0.3)
    assert "torque" not in validate_timeline(base, CFG, obstacles=(*default_scene_boxes(), light)).kinds()


def test_tcp_speed_over_limit(base_traj: JointTrajectory) -> None:
    import mujoco

    from franka_icem.robot import load_fr3_model

    centre = np.array([0.0, 0.3, 0.0, -0.9, 0.0, 1.7, 0.8])
    sign = np.array([-1, -1, -1, 1, -1, 1, -1])
    reach = np.array([0.9, 0.5, 0.9, 0.5, 1.2, 0.9, 1.2])
    qa, qb = centre - sign * reach, centre + sign * reach
    tl = _replace_segment(base_traj, 1, [qa, qb], fast=(qa, qb))
    report = validate_timeline(tl, CFG)
    # independent: MuJoCo forward kinematics of the TCP site, backward differences at 1 kHz
    model = load_fr3_model()
    data = mujoco.MjData(model)
    first, last = tl.segment_rows()[1]
    pos = []
    for q in tl.q[first : last + 1]:
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        pos.append(data.site("tcp").xpos.copy())
    pin_pos, _ = tcp_poses(load_validation_model(), tl.q[first : last + 1])
    assert_allclose(pin_pos, np.array(pos), atol=1e-6)  # the two stacks agree on the TCP
    speed = np.linalg.norm(np.diff(np.array(pos), axis=0), axis=1) / DT
    limit = CFG.cartesian_limits[0][0]
    k = first + 1 + int(np.argmax(speed > limit * (1 + 1e-6)))
    assert speed.max() > limit
    _assert_caught(report, "tcp_velocity", tl.t[k])
    assert not {"velocity", "acceleration", "jerk", "position"} & report.kinds()


# --- report and configuration -------------------------------------------------------------------
def test_report_structure_and_caps(base: Timeline) -> None:
    lim = CFG.joint_limits
    tl = _edit(base, "q", lambda q: q.__setitem__((slice(None, None, 2), 3), lim.q_max[3] + 0.1))
    report = validate_timeline(tl, dataclasses.replace(CFG, max_violations_per_check=3,
                                                       checks=("kinematics",)))
    assert len(report.of_kind("position")) == 3
    assert report.suppressed["position"] > 100
    assert report.counts()["position"] == 3 + report.suppressed["position"]
    data = report.to_dict()
    assert data["passed"] is False and data["violations"][0]["kind"]
    assert {c["name"]: c["status"] for c in data["checks"]}["dynamics"] == "skipped"


def test_margins_change_the_verdict() -> None:
    fast = timeline_from_trajectory(pick_place_trajectory(scale=0.95))
    assert not validate_timeline(fast, CFG).passed
    loose = ValidationConfig(margin=1.0, position_padding=0.0)
    assert "velocity" not in validate_timeline(fast, loose).kinds()


def test_missing_model_fails_closed(base: Timeline, tmp_path: Path) -> None:
    from franka_icem.validation.robot_model import RobotModelSpec

    cfg = dataclasses.replace(CFG, robot=RobotModelSpec(urdf=tmp_path / "none.urdf"))
    report = validate_timeline(base, cfg)
    assert not report.passed and "check_unavailable" in report.kinds()


def test_home_pose_is_collision_free_and_tcp_where_franka_says() -> None:
    vm = load_validation_model()
    pos, rot = tcp_poses(vm, HOME_Q)
    assert_allclose(pos[0], [0.307, 0.0, 0.487], atol=2e-3)
    assert_allclose(rot[0][:, 2], [0, 0, -1], atol=1e-6)  # pointing down


def test_position_dependent_limit_agrees_with_the_shared_formula() -> None:
    from franka_icem.validation.kinematic_checks import position_dependent_velocity_bounds

    rng = np.random.default_rng(7)
    for lim in (CFG.joint_limits, CFG.limits):
        q = rng.uniform(lim.q_min - 0.2, lim.q_max + 0.2, size=(5000, 7))
        lo, hi = position_dependent_velocity_bounds(lim, q)
        lo_ref, hi_ref = lim.velocity_bounds(q)
        assert_allclose(lo, lo_ref, rtol=0, atol=1e-12)
        assert_allclose(hi, hi_ref, rtol=0, atol=1e-12)
    # at the limit the robot may only move away from it
    lo, hi = position_dependent_velocity_bounds(CFG.limits, CFG.limits.q_max[None, :])
    assert np.all(hi == 0.0) and np.all(lo < 0.0)


def test_conservative_advancement_finds_exactly_the_brute_force_samples(base: Timeline) -> None:
    """With a clearance large enough to make many pairs violate, the advancement's violating
    (sample, link pair) set equals a brute-force check of every pair at every 7th sample."""
    import pinocchio as pin

    from franka_icem.validation.collision_checks import CollisionStats, _link, check_self_collision

    clearance = 0.05
    cfg = dataclasses.replace(CFG, self_collision_clearance=clearance)
    ctx = CheckContext(base, cfg, default_scene_boxes())
    stats = CollisionStats()
    found = check_self_collision(ctx, stats)
    hits = {(r, v.joint) for v in found for r in range(v.sample, v.sample + v.count)}
    vm = ctx.model
    gm = vm.geom_model
    gd = pin.GeometryData(gm)
    q_full = vm.full_q(base.q, ctx.widths)
    brute = set()
    rows = np.arange(0, base.num_rows, 7)
    for r in rows.tolist():
        pin.updateGeometryPlacements(vm.model, vm.data, gm, gd, q_full[r])
        for a, b in vm.self_pairs.tolist():
            p = gm.findCollisionPair(pin.CollisionPair(a, b))
            if pin.computeDistance(gm, gd, p).min_distance <= clearance:
                brute.add((r, f"{_link(gm, a)} / {_link(gm, b)}"))
    assert brute, "the clearance should make some pairs violate"
    assert {h for h in hits if h[0] % 7 == 0} == brute
    assert stats.distance_calls < 0.5 * len(vm.self_pairs) * base.num_rows


def test_angular_velocity_of_a_constant_rotation() -> None:
    from franka_icem.validation.cartesian_checks import angular_velocity

    rate = np.array([0.3, -1.2, 2.0])
    t = np.arange(50) * DT
    rot = np.array([_rotvec(rate * tk) for tk in t])
    assert_allclose(angular_velocity(rot), np.repeat(rate[None], 49, axis=0), atol=1e-9)


def _rotvec(v: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    return np.asarray(pin.exp3(v))


def test_distance_to_polyline_matches_dense_sampling() -> None:
    from franka_icem.validation.plan_checks import distance_to_polyline

    rng = np.random.default_rng(3)
    poly = np.cumsum(rng.normal(0, 0.05, (40, 3)), axis=0)
    pts = rng.normal(0, 0.3, (300, 3))
    steps = np.linspace(0, 1, 400)[:, None]
    dense = np.concatenate([a + steps * (b - a) for a, b in itertools.pairwise(poly)])
    ref = np.min(np.linalg.norm(pts[:, None] - dense[None], axis=2), axis=1)
    got = distance_to_polyline(pts, poly)
    assert np.all(got <= ref + 1e-12)
    assert_allclose(got, ref, atol=2e-4)  # dense sampling overestimates by at most half a step


def test_fingers_may_touch_objects_but_not_the_hand() -> None:
    """An object between the open fingers is the task (grasping, pushing): allowed by default,
    flagged with ``finger_object_contact=False``; the same object higher up, at the hand body,
    is always flagged."""
    vm = load_validation_model()
    q = SAFE_Q[1]
    seg = ruckig_segment(q, q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3]))  # wrist roll only
    traj = JointTrajectory(segments=(seg,), gripper_actions=())
    tl = timeline_from_trajectory(traj)
    pos, rot = tcp_poses(vm, tl.q[:1])
    tcp, down = pos[0], rot[0][:, 2]
    # a flat plate the fingers (open 8 cm, pads 9.5 mm below the TCP) straddle and cut
    plate = SceneBox(name="plate", kind="object", position=tcp, half_extents=np.array([0.045, 0.045, 0.004]))
    scene = (*default_scene_boxes(), plate)
    assert "obstacle_collision" not in validate_timeline(tl, CFG, obstacles=scene).kinds()
    strict = dataclasses.replace(CFG, finger_object_contact=False)
    hits = validate_timeline(tl, strict, obstacles=scene).of_kind("obstacle_collision")
    assert hits and all("finger" in (v.joint or "") and "plate" in (v.joint or "") for v in hits)
    at_hand = dataclasses.replace(plate, position=tcp - 0.06 * down)  # 6 cm up, at the hand body
    hits = validate_timeline(tl, CFG, obstacles=(*default_scene_boxes(), at_hand)).of_kind(
        "obstacle_collision")
    assert any("hand" in (v.joint or "") for v in hits)


def test_object_poses_come_from_the_plan_when_it_carries_them() -> None:
    """With the twin's object poses in the plan, the grasp phases place objects where the twin
    had them (here: 25 cm away from the recorded start, so the grasp holds nothing and the object
    sits at the twin's pose in every phase); without them, from the episode's start pose."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.ik import plan_to_joint_path
    from franka_icem.timing import retime
    from franka_icem.validation.obstacles import SceneBox

    plan = load_plan(Path(__file__).parent / "data" / "plans" / "pick_and_place.plan.json")
    assert plan.objects is None
    path = plan_to_joint_path(plan)
    tl = timeline_from_trajectory(retime(path))
    grasp = next(e for e in path.metadata["ik"]["events"] if e["close"])
    start = np.concatenate([plan.tcp[grasp["waypoint"]], [1.0, 0.0, 0.0, 0.0]])  # the block's start
    block = SceneBox(name="object0", kind="object", position=start[:3], half_extents=np.full(3, 0.025))
    boxes = (*default_scene_boxes(), block)
    cfg = ValidationConfig()
    guessed = CheckContext(tl, cfg, boxes, plan=plan).phases
    assert any(p.held == "object0" for p in guessed)  # the plan grasps the block

    moved = start.copy()
    moved[1] += 0.25
    poses = np.repeat(moved[None, None, :], plan.num_steps + 1, axis=0)
    with_objects = dataclasses.replace(plan, objects=poses)
    phases = CheckContext(tl, cfg, boxes, plan=with_objects).phases
    assert [p.held for p in phases] == [None] * len(phases)
    for p in phases:
        assert_allclose(p.object_poses["object0"][:3, 3], moved[:3], atol=1e-12)
    assert all(not p.moving for p in phases)
    # the twin pushes the block 5 cm after the release: in the last phase it is "moving" (no
    # obstacle: where it was in between is unknown), before that it is not
    release = [e for e in path.metadata["ik"]["events"] if not e["close"]][-1]["waypoint"]
    pushed = np.repeat(start[None, None, :], plan.num_steps + 1, axis=0)
    pushed[release + 1:, 0, 0] += np.linspace(0.0, 0.05, plan.num_steps - release)
    phases = CheckContext(tl, cfg, boxes, plan=dataclasses.replace(plan, objects=pushed)).phases
    assert phases[-1].moving == frozenset({"object0"})
    assert all(not p.moving for p in phases[:-1])
    # a trajectory that does not name its plan waypoints falls back to the guess
    bare = dataclasses.replace(tl, metadata={})
    assert any(p.held == "object0" for p in CheckContext(bare, cfg, boxes, plan=with_objects).phases)


def test_a_free_object_the_twin_nudges_is_followed_along_the_phase() -> None:
    """A block the twin nudges by a few millimetres during a phase (a held block set down
    against the tower) is an obstacle where it was at each row's plan waypoint, not where it
    ends: the rows are matched to waypoints by arc length along the TCP path. stack3 seed 1 of
    session 11 failed validation at 3.7 mm from block 1's phase-end pose, 5.8 mm from where it
    stood when the hand passed (the twin kept 7.8 mm). The block let go of at the phase's start
    is not followed: it settles from the fingers (stack3 seed 0: 1.2 mm down)."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.ik import plan_to_joint_path
    from franka_icem.timing import retime
    from franka_icem.validation.context import TRACKED_OBJECT
    from franka_icem.validation.obstacles import SceneBox

    plan = load_plan(Path(__file__).parent / "data" / "plans" / "pick_and_place.plan.json")
    path = plan_to_joint_path(plan)
    tl = timeline_from_trajectory(retime(path))
    release = [e for e in path.metadata["ik"]["events"] if not e["close"]][-1]["waypoint"]
    grasp = next(e for e in path.metadata["ik"]["events"] if e["close"])["waypoint"]
    start = np.concatenate([plan.tcp[grasp], [1.0, 0.0, 0.0, 0.0]])
    other = start + np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0])  # a second block, 30 cm aside
    boxes = (*default_scene_boxes(),
             SceneBox(name="object0", kind="object", position=start[:3], half_extents=np.full(3, 0.025)),
             SceneBox(name="object1", kind="object", position=other[:3], half_extents=np.full(3, 0.025)))
    poses = np.repeat(np.stack([start, other])[None], plan.num_steps + 1, axis=0)
    # block 0 held from the grasp to the release (it follows the TCP), then settling 1 mm down;
    # block 1 nudged 5 mm along x after the release
    poses[grasp:release + 1, 0, :3] = plan.tcp[grasp:release + 1]
    poses[release + 1:, 0, :3] = plan.tcp[release] - np.array([0.0, 0.0, 0.001])
    nudge = np.linspace(0.0, 0.005, plan.num_steps - release)
    poses[release + 1:, 1, 0] += nudge
    phases = CheckContext(tl, ValidationConfig(), boxes, plan=dataclasses.replace(plan, objects=poses)).phases
    last = phases[-1]
    assert last.held is None and not last.moving and last.object_track
    assert all(set(T) == {"object1"} for _, _, T in last.object_track)  # not the released block
    firsts = [a for a, _, _ in last.object_track]
    lasts = [b for _, b, _ in last.object_track]
    assert firsts[0] == last.first_row and lasts[-1] == last.last_row
    assert all(b + 1 == a for a, b in zip(firsts[1:], lasts[:-1], strict=True))  # contiguous
    x = [T["object1"][0, 3] for _, _, T in last.object_track]
    assert np.all(np.diff(x) >= 0) and x[-1] - x[0] > 0.004  # follows the nudge, in order
    assert_allclose(x[0], other[0], atol=1e-3)
    # a block that stays put is not tracked
    still = poses.copy()
    still[release + 1:, 1, 0] = other[0] + 0.4 * TRACKED_OBJECT
    phases = CheckContext(tl, ValidationConfig(), boxes, plan=dataclasses.replace(plan, objects=still)).phases
    assert not phases[-1].object_track


def test_plan_objects_round_trip_and_shape_check(tmp_path: Path) -> None:
    from franka_icem.cartesian_plan import CartesianPlan, load_plan, save_plan
    from franka_icem.errors import TrajectoryFormatError

    plan = load_plan(Path(__file__).parent / "data" / "plans" / "push.plan.json")
    old_hash = plan.sha256()
    poses = np.zeros((plan.num_steps + 1, 1, 7))
    poses[:, 0, 3] = 1.0
    with_objects = dataclasses.replace(plan, objects=poses)
    back = load_plan(save_plan(with_objects, tmp_path / "p.plan.json"))
    assert back.objects is not None
    assert_allclose(back.objects, poses, atol=0)
    assert plan.sha256() == old_hash and back.sha256() != old_hash
    with pytest.raises(TrajectoryFormatError, match="objects must have shape"):
        CartesianPlan(tcp=plan.tcp, gripper=plan.gripper, gripper_width=plan.gripper_width,
                      actions=plan.actions, dt=plan.dt, task=plan.task, success=True,
                      objects=poses[:-1])


# --- every format alike; gripper timing; position-dependent velocity on every sample -----------
TWIN_PLAN = Path(__file__).parent / "data" / "plans" / "stack_twin_seed0.plan.json"
"""A real plan (``franka-icem plan --task stack --seed 0``): it carries the twin's object poses."""
FILE_NAMES = {"json": "stack.json", "csv": "stack.csv", "ros2": "stack.yaml",
              "libfranka": "stack.libfranka.csv"}


@pytest.fixture(scope="module")
def stack_exports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One stack trajectory (IK + retiming of :data:`TWIN_PLAN`) exported in all four formats."""
    from franka_icem.export.pipeline import export_from_file, export_from_plan

    root = tmp_path_factory.mktemp("stack_exports")
    out = {"json": export_from_plan(TWIN_PLAN, "json", root / FILE_NAMES["json"]).files[0]}
    for fmt in ("csv", "ros2", "libfranka"):
        out[fmt] = export_from_file(out["json"], fmt, root / FILE_NAMES[fmt], plan_path=TWIN_PLAN).files[0]
    return out


def _hand_in_the_way(plan_path: Path, tl: Timeline) -> object:
    """The plan with object1's recorded episode start moved into the hand's path (4 cm above the
    TCP in the middle of the first segment), where the twin never had it."""
    from franka_icem.cartesian_plan import load_plan

    plan = load_plan(plan_path)
    first, last = tl.segment_rows()[0]
    pos, rot = tcp_poses(load_validation_model(), tl.q[(first + last) // 2])
    episode = dict(plan.metadata["episode"])
    starts = [list(s) for s in episode["object_start"]]
    starts[1][:3] = (pos[0] - 0.04 * rot[0][:, 2]).tolist()
    episode["object_start"] = starts
    return dataclasses.replace(plan, metadata={**plan.metadata, "episode": episode})


def test_every_format_of_one_export_gets_the_same_verdict_with_its_plan(
    stack_exports: dict[str, Path], tmp_path: Path
) -> None:
    """Issue 21 item 1: the csv carries no gripper-event metadata; it is read from the manifest
    beside it, so the released objects are placed where the twin had them, as for the other
    formats, instead of guessed. A plan whose recorded start puts object1 in the hand's path
    (the twin had it elsewhere the whole time) shows the difference: with the guess the csv
    fails with hand / object1 collisions, the json passes."""
    from franka_icem.validation.scene import obstacles_from_plan

    base_tl = read_timeline(stack_exports["json"])
    plan = _hand_in_the_way(TWIN_PLAN, base_tl)
    boxes = obstacles_from_plan(plan)  # type: ignore[arg-type]
    reports = {fmt: validate_file(path, CFG, plan=plan, obstacles=boxes)  # type: ignore[arg-type]
               for fmt, path in stack_exports.items()}
    for fmt, report in reports.items():
        assert report.passed, (fmt, report.summary())
        assert report.counts() == reports["json"].counts()
    csv_tl = read_timeline(stack_exports["csv"])
    assert csv_tl.metadata["ik"] == base_tl.metadata["ik"]
    assert any("taken from the export manifest" in n for n in csv_tl.notes)
    # the same csv without its manifest: the objects are guessed, the hand hits object1
    bare = tmp_path / "stack.csv"
    bare.write_bytes(stack_exports["csv"].read_bytes())
    guessed = validate_file(bare, CFG, plan=plan, obstacles=boxes)  # type: ignore[arg-type]
    hits = guessed.of_kind("obstacle_collision")
    assert hits and all("object1" in (v.joint or "") for v in hits)
    # a manifest that lists another version of the file lends it nothing
    (tmp_path / "stack.csv.manifest.json").write_bytes(
        stack_exports["csv"].with_name("stack.csv.manifest.json").read_bytes())
    with open(bare, "a") as fh:
        fh.write("\n")
    stale = read_timeline(bare)
    assert "ik" not in stale.metadata and any("differs" in n for n in stale.notes)


def _shorten_hold(tl: Timeline, action: int, keep: int) -> Timeline:
    """Keep only ``keep`` hold rows of a gripper action (its duration unchanged)."""
    first, last = tl.action_rows[action]
    rows = np.r_[0:first + keep, last + 1:tl.num_rows]
    removed = last + 1 - first - keep
    starts = None
    if tl.action_start_times is not None:
        starts = tuple(s if i <= action else (None if s is None else s - removed * DT)
                       for i, s in enumerate(tl.action_start_times))
    return Timeline(
        t=np.arange(rows.size) * DT, q=tl.q[rows], dq=None if tl.dq is None else tl.dq[rows],
        ddq=None if tl.ddq is None else tl.ddq[rows], joint_names=tl.joint_names,
        segment=tl.segment[rows], gripper_actions=tl.gripper_actions,
        action_rows=tuple((f, e) if i < action else (f, f + keep - 1) if i == action
                          else (f - removed, e - removed) for i, (f, e) in enumerate(tl.action_rows)),
        initial_gripper_width=tl.initial_gripper_width, source=tl.source, metadata=tl.metadata,
        action_start_times=starts,
    )


def _write_timeline(tl: Timeline, path: Path, fmt: str) -> Path:
    from franka_icem.trajectory_io.csv_format import format_csv
    from franka_icem.trajectory_io.libfranka_format import format_libfranka, sidecar_path
    from franka_icem.trajectory_io.ros2_format import format_ros2

    if fmt == "csv":
        path.write_text(format_csv(tl))
    elif fmt == "ros2":
        path.write_text(format_ros2(tl))
    else:
        csv_text, side = format_libfranka(tl, path.name)
        path.write_text(csv_text)
        sidecar_path(path).write_text(side)
    return path


@pytest.mark.parametrize("fmt", ["memory", "csv", "ros2", "libfranka"])
def test_grasp_hold_shorter_than_its_duration(base: Timeline, fmt: str, tmp_path: Path) -> None:
    """Issue 21 item 2: the grasp's hold rows cut to 20 ms while its duration (0.5 s) is kept:
    a consumer streaming the file would move the arm while the hand closes."""
    from franka_icem.errors import TrajectoryFormatError
    from franka_icem.trajectory_io import read_trajectory

    assert base.gripper_actions[0].kind == "grasp" and base.gripper_actions[0].duration == 0.5
    short = _shorten_hold(base, 0, 20)
    first = short.action_rows[0][0]
    if fmt == "memory":
        report = validate_timeline(short, CFG)
    else:
        path = _write_timeline(short, tmp_path / f"short.{'yaml' if fmt == 'ros2' else 'csv'}", fmt)
        report = validate_file(path, CFG)
        with pytest.raises(TrajectoryFormatError, match="hold rows; it needs 499"):
            read_trajectory(path)
    _assert_caught(report, "gripper_hold_too_short", float(base.t[first]))
    (v,) = report.of_kind("gripper_hold_too_short")
    assert v.value == pytest.approx(0.021) and v.bound == pytest.approx(0.5)
    assert validate_timeline(_shorten_hold(base, 0, 499), CFG).passed  # the format's 499 rows pass


@pytest.mark.parametrize("start", [6.0, -5.0, "late", None])
def test_ros2_gripper_start_time_is_checked(exported: Path, base: Timeline, tmp_path: Path,
                                            start: float | str | None) -> None:
    """Issue 21 item 3: docs/formats.md tells ROS users to run each gripper action at its
    ``start_time``; one while the arm still moves (or before the file starts, or one leaving
    the action too little time before the arm moves again) is an error."""
    import yaml

    from franka_icem.errors import TrajectoryFormatError
    from franka_icem.trajectory_io import read_trajectory

    src = tmp_path / "ok.yaml"
    write_trajectory(base.to_trajectory(), src, "ros2")
    assert validate_file(src, CFG).passed
    first, _ = base.action_rows[1]
    rest = float(base.t[first - 1])
    value = rest + 0.01 if start == "late" else start
    text = src.read_text()
    head, body = text.split("\njoint_trajectory:\n", 1)
    data = yaml.safe_load(head)
    assert data["gripper_actions"][1]["start_time"] == pytest.approx(rest)
    if value is None:
        del data["gripper_actions"][1]["start_time"]
    else:
        data["gripper_actions"][1]["start_time"] = value
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data, sort_keys=False) + "joint_trajectory:\n" + body)
    report = validate_file(bad, CFG)
    assert report.kinds() == {"gripper_start_time"}, report.summary()
    (v,) = report.of_kind("gripper_start_time")
    assert v.time == pytest.approx(rest)
    with pytest.raises(TrajectoryFormatError, match=r"gripper_actions\[1\]\.start_time"):
        read_trajectory(bad)


def test_json_segment_start_time_is_checked(base: Timeline, tmp_path: Path) -> None:
    """The json format states each segment's start_time on the timeline; a wrong one is caught."""
    import json

    src = tmp_path / "ok.json"
    write_trajectory(base.to_trajectory(), src, "json")
    data = json.loads(src.read_text())
    data["segments"][2]["start_time"] += 0.25
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    report = validate_file(bad, CFG)
    assert report.kinds() == {"segment_start_time"}
    assert report.of_kind("segment_start_time")[0].time == pytest.approx(base.t[base.segment_rows()[2][0]])


def _cruise_then_brake(v_cruise: float, joint: int, lim: FR3Limits, gap: float) -> Timeline:
    """One segment: joint ``joint`` cruises at ``v_cruise`` towards its upper limit until the
    position-dependent bound there is ``gap`` below dq_max, then brakes at 1.5 times the
    acceleration limit; the other joints stand still."""
    j = joint
    # where the position-dependent upper bound equals dq_max - gap
    room = (lim.dq_max[j] - gap + lim.dq_offset[j]) ** 2 / (2 * lim.ddq_dec[j])
    q_end_cruise = lim.q_max[j] - room
    cruise = np.full(40, v_cruise)
    brake = np.maximum(v_cruise - 1.5 * lim.ddq_max[j] * DT * np.arange(1, 400), 0.0)
    v = np.concatenate([cruise, brake[brake > 0]])
    q = np.tile(HOME_Q, (v.size + 1, 1))
    q[:, j] = q_end_cruise - v_cruise * DT * cruise.size + np.concatenate([[0.0], np.cumsum(v) * DT])
    return Timeline(t=np.arange(q.shape[0]) * DT, q=q, dq=None, ddq=None,
                    joint_names=ARM_JOINT_NAMES, segment=np.zeros(q.shape[0], dtype=np.int64))


@pytest.mark.parametrize("margin", [1.0, 0.9])
def test_position_dependent_velocity_is_checked_above_dq_max(margin: float) -> None:
    """Issue 21 item 4: a joint-2 cruise 3e-8 rad/s over dq_max (inside the velocity check's
    1e-6 relative slack) where the position-dependent bound is 1.5e-4 rad/s lower: the samples
    over dq_max must be checked against that bound too."""
    from franka_icem.validation.kinematic_checks import check_joint_limits

    cfg = ValidationConfig(margin=margin, position_padding=0.0 if margin == 1.0 else 0.02,
                           checks=("kinematics",))
    lim = cfg.joint_limits
    tl = _cruise_then_brake(lim.dq_max[1] + 3e-8, 1, lim, gap=1.5e-4)
    found = check_joint_limits(tl, cfg)
    kinds = {v.kind for v in found if v.joint == "fr3_joint2"}
    assert "velocity" not in kinds  # within the slack of dq_max
    pd = [v for v in found if v.kind == "position_dependent_velocity"]
    assert pd and pd[0].time == pytest.approx(40 * DT)  # where the cruise reaches the tight bound
    assert max(v.value - v.bound for v in pd) == pytest.approx(1.5e-4 + 3e-8, rel=0.05)
    # the same cruise and braking below the bound has nothing to report
    ok = _cruise_then_brake(lim.dq_max[1] - 2e-4, 1, lim, gap=1.5e-4)
    assert not [v for v in check_joint_limits(ok, cfg) if v.kind == "position_dependent_velocity"]
