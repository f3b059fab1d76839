"""End to end: CartesianPlan -> JointPath (both IK backends) -> 1 kHz JointTrajectory.

Every trajectory is checked on its samples: inside position, velocity (including the
position-dependent limit), acceleration and jerk limits, at rest at the start and end of every
segment, starting exactly at the start configuration, and its forward kinematics follows the
plan's TCP path within the tolerance (2 mm, 1 deg) at every 1 ms sample.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from franka_icem.cartesian_plan import CartesianPlan, load_plan, save_plan
from franka_icem.cli import app
from franka_icem.errors import ConfigError, IKError
from franka_icem.ik import (
    BoxObstacle,
    IKConfig,
    TrackingError,
    default_obstacles,
    orientation_error,
    plan_to_joint_path,
)
from franka_icem.ik.mink_backend import MinkBackend
from franka_icem.ik.placo_backend import PlacoBackend
from franka_icem.joint_path import JointPath, load_joint_path
from franka_icem.joint_trajectory import JointTrajectory, load_trajectory_json
from franka_icem.limits import HOME_Q
from franka_icem.timing import RetimeConfig, check_trajectory, retime

PLANS = Path(__file__).parent / "data" / "plans"
TASKS = ("reach", "push", "slide", "pick_and_place", "stack", "shelf")
HARD = sorted(p.name.removesuffix(".plan.json") for p in PLANS.glob("hard_*.plan.json"))
CONFIG = IKConfig()
RETIME = RetimeConfig()


@functools.cache
def backend(name: str) -> MinkBackend | PlacoBackend:
    cls = MinkBackend if name == "mink" else PlacoBackend
    return cls(IKConfig(backend=name), default_obstacles())  # type: ignore[arg-type]


@functools.cache
def plan(name: str) -> CartesianPlan:
    return load_plan(PLANS / f"{name}.plan.json")


@functools.cache
def converted(name: str, ik: str) -> tuple[JointPath, JointTrajectory]:
    path = plan_to_joint_path(plan(name), IKConfig(backend=ik), backend=backend(ik))  # type: ignore[arg-type]
    return path, retime(path, RETIME)


def _segment_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point (N, 3) to the polyline through ``poly`` (M, 3)."""
    if poly.shape[0] == 1:
        return np.asarray(np.linalg.norm(points - poly[0], axis=1))
    a, ab = poly[:-1], np.diff(poly, axis=0)
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    out = np.empty(points.shape[0])
    for start in range(0, points.shape[0], 2000):
        p = points[start:start + 2000, None, :]
        t = np.clip(np.einsum("nmj,mj->nm", p - a[None], ab) / ab2, 0.0, 1.0)
        d = np.linalg.norm(p - a[None] - t[..., None] * ab[None], axis=2)
        out[start:start + 2000] = d.min(axis=1)
    return out


def assert_trajectory_follows(path: JointPath, traj: JointTrajectory, source: CartesianPlan,
                              start_q: np.ndarray = HOME_Q) -> None:
    """The sample-level acceptance test shared by every end-to-end case."""
    check = check_trajectory(traj, RETIME.envelope())
    assert check.passed, check.summary()
    assert_allclose(traj.segments[0].q[0], start_q, atol=0)
    for seg in traj.segments:
        assert np.all(np.isfinite(seg.q)) and np.all(np.isfinite(seg.dq)) and np.all(np.isfinite(seg.ddq))
        for arr in (seg.dq, seg.ddq):
            assert_allclose(arr[[0, -1]], 0.0, atol=1e-12)
    fk = backend("mink")
    rot_target = CONFIG.target_rotation()
    for p_seg, t_seg in zip(path.segments, traj.segments, strict=True):
        assert_allclose(t_seg.q[-1], p_seg.q[-1], atol=1e-12)
        if p_seg.kind == "move":
            continue
        poses = [fk.tcp_pose(q) for q in t_seg.q]
        pos = np.array([p for p, _ in poses])
        rot_err = np.array([orientation_error(r, rot_target) for _, r in poses])
        targets = p_seg.tcp_target
        dist = _segment_distance(pos, targets)
        assert dist.max() <= CONFIG.tolerance_pos, f"a sample leaves the plan by {dist.max() * 1e3:.2f} mm"
        assert rot_err.max() <= CONFIG.tolerance_rot + 1e-6
        waypoints = np.unique(np.round(p_seg.plan_index[np.abs(p_seg.plan_index % 1) < 1e-9]).astype(int))
        reach = _segment_distance(source.tcp[waypoints], pos)  # every plan waypoint is passed
        assert reach.max() <= CONFIG.tolerance_pos, f"waypoint missed by {reach.max() * 1e3:.2f} mm"


# --- every task, both backends -----------------------------------------------------------------


@pytest.mark.parametrize("ik", ["mink", "placo"])
@pytest.mark.parametrize("task", TASKS)
def test_task_plan_converts_within_limits_and_tolerance(task: str, ik: str) -> None:
    path, traj = converted(task, ik)
    source = plan(task)
    assert_trajectory_follows(path, traj, source)
    report = path.metadata["ik"]["tracking"]
    assert report["passed"] and report["waypoints"] == source.tcp.shape[0]
    assert report["max_position_error_m"] <= CONFIG.tolerance_pos
    assert report["min_obstacle_distance_m"] > 0.0
    assert path.metadata["plan_sha256"] == source.sha256()
    # segments: the start move, then one follow segment per stretch between gripper events
    assert path.segments[0].kind == "move"
    assert all(s.kind == "follow" for s in path.segments[1:])
    assert len(traj.gripper_actions) == len(traj.segments) - 1


def test_pick_and_place_gripper_actions() -> None:
    path, traj = converted("pick_and_place", "mink")
    kinds = [(a.kind, round(a.width, 3)) for a in traj.gripper_actions]
    assert kinds == [("move", 0.08), ("grasp", 0.05), ("move", 0.08)]  # open, grasp, release
    grasp = traj.gripper_actions[1]
    assert grasp.force == CONFIG.gripper.grasp_force and grasp.duration > 0.3
    # the arm is at rest where the gripper acts: the grasp waypoint ends segment 1
    events = path.metadata["ik"]["events"]
    assert [e["close"] for e in events] == [True, False]
    assert path.segments[1].plan_index[-1] == events[0]["waypoint"]


def test_push_closes_at_the_first_step() -> None:
    path, traj = converted("push", "mink")
    assert path.metadata["ik"]["events"][0]["waypoint"] == 0
    first = traj.gripper_actions[0]
    assert first.kind == "move" and first.width == 0.0  # closing on nothing: move to 0
    assert len(path.segments) == 2


@pytest.mark.parametrize("task", TASKS)
def test_backends_agree(task: str) -> None:
    """mink on the MJCF and placo on the URDF solve the same problem: same configurations."""
    a, _ = converted(task, "mink")
    b, _ = converted(task, "placo")
    assert len(a.segments) == len(b.segments)
    for sa, sb in zip(a.segments, b.segments, strict=True):
        assert_allclose(sa.q[-1], sb.q[-1], atol=1e-3)
        if sa.q.shape == sb.q.shape:  # same refinement: compare every waypoint (measured <= 2e-4)
            assert_allclose(sa.q, sb.q, atol=1e-3)
    ra, rb = a.metadata["ik"]["tracking"], b.metadata["ik"]["tracking"]
    assert_allclose(ra["max_position_error_m"], rb["max_position_error_m"], atol=3e-4)


# --- hard cases (data files) -------------------------------------------------------------------


@pytest.mark.parametrize("ik", ["mink", "placo"])
@pytest.mark.parametrize("name", HARD)
def test_hard_case(name: str, ik: str) -> None:
    source = plan(name)
    case = source.metadata["case"]
    if case["expect"] == "error":
        with pytest.raises(TrackingError, match=case["match"]) as info:
            plan_to_joint_path(source, IKConfig(backend=ik), backend=backend(ik))  # type: ignore[arg-type]
        message = str(info.value)
        assert "plan waypoint" in message and "target [" in message  # names waypoint and target
        assert info.value.waypoint is not None
        assert np.all(np.isfinite(source.tcp[info.value.waypoint]))
        return
    path, traj = converted(name, ik)
    assert_trajectory_follows(path, traj, source)
    if "max_min_singular_value" in case:
        qs = np.concatenate([s.q for s in path.segments])
        assert _min_singular_value(qs) < case["max_min_singular_value"]
    if "joint" in case:
        j = case["joint"]
        lo, hi = CONFIG.joint_bounds()
        end = traj.segments[-1].q[-1, j]
        assert min(end - lo[j], hi[j] - end) < case["within"]
        # near the limit the position-dependent velocity limit is what holds the joint back
        q, dq = traj.segments[-1].q, traj.segments[-1].dq
        _, up_v = RETIME.envelope().velocity_bounds(q)
        near = hi[j] - q[:, j] < 0.1
        assert np.all(dq[near, j] <= up_v[near, j] + 1e-9)
        assert np.max(up_v[near, j]) < RETIME.envelope().dq_max[j]


def _min_singular_value(qs: np.ndarray) -> float:
    import mujoco

    model = backend("mink").model
    data = mujoco.MjData(model)
    mb = backend("mink")
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    best = np.inf
    for q in qs:
        data.qpos[:] = mb._q_full
        data.qpos[mb._qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jp, jr, site)
        jac = np.vstack([jp, jr])[:, mb._dofadr]
        best = min(best, float(np.linalg.svd(jac, compute_uv=False)[-1]))
    return best


# --- fuzzing -----------------------------------------------------------------------------------


def random_plan(rng: np.random.Generator) -> CartesianPlan:
    """A random reachable pick-and-place-like path: waypoints in the task box, moves of at most
    2 cm per step, random gripper flips, planner-like jitter."""
    pts = [np.array([0.3069, 0.0, 0.4869])]
    grip: list[float] = []
    state = 1.0
    for _ in range(int(rng.integers(2, 6))):
        goal = rng.uniform([0.35, -0.2, 0.03], [0.65, 0.2, 0.45])
        n = int(np.ceil(np.linalg.norm(goal - pts[-1]) / rng.uniform(0.005, 0.02)))
        for k in range(1, n + 1):
            pts.append(pts[-1] + (goal - pts[-1]) / (n - k + 1) + rng.normal(0, 2e-4, 3))
            grip.append(state * rng.uniform(0.2, 1.0))
        if rng.random() < 0.6:
            state = -state
    tcp = np.array(pts)
    g = np.array(grip)
    width = np.concatenate([[0.08], np.where(g > 0, 0.08, 0.05)])
    actions = np.zeros((g.size, 4))
    actions[:, 3] = g
    return CartesianPlan(tcp=tcp, gripper=g, gripper_width=width, actions=actions, dt=0.04,
                         task="fuzz", success=True)


@pytest.mark.parametrize("seed", range(5))
def test_fuzz_random_reachable_paths(seed: int) -> None:
    source = random_plan(np.random.default_rng(seed))
    ik = "mink" if seed % 2 == 0 else "placo"
    path = plan_to_joint_path(source, IKConfig(backend=ik), backend=backend(ik))  # type: ignore[arg-type]
    traj = retime(path, RETIME)
    assert_trajectory_follows(path, traj, source)


# --- start configuration and bad input ---------------------------------------------------------


def test_custom_start_configuration() -> None:
    start = HOME_Q + np.array([0.4, 0.2, -0.3, 0.3, 0.2, -0.2, 0.5])
    source = plan("reach")
    path = plan_to_joint_path(source, CONFIG, start_q=start, backend=backend("mink"))
    traj = retime(path, RETIME)
    assert_trajectory_follows(path, traj, source, start_q=start)
    move = path.segments[0]
    assert move.kind == "move" and move.q.shape[0] > 2
    assert_allclose(move.q[0], start, atol=0)
    assert path.metadata["ik"]["start_q"] == start.tolist()
    assert traj.segments[0].duration > 0.2


def test_start_move_into_an_obstacle_fails() -> None:
    start = HOME_Q + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    mid = 0.5 * (start + HOME_Q)
    pos, _ = backend("mink").tcp_pose(mid)
    post = BoxObstacle("post", pos=tuple(pos), half_size=(0.03, 0.03, 0.03))  # type: ignore[arg-type]
    with pytest.raises(IKError, match=r"start move .* hits an obstacle \(.*/post"):
        plan_to_joint_path(plan("reach"), CONFIG, start_q=start, obstacles=(*default_obstacles(), post))


def test_bad_start_q() -> None:
    with pytest.raises(ConfigError, match="7 finite joint angles"):
        plan_to_joint_path(plan("reach"), CONFIG, start_q=[0.0, 1.0], backend=backend("mink"))
    bad = HOME_Q.copy()
    bad[3] = 0.0
    with pytest.raises(ConfigError, match=r"fr3_joint4 = 0.0000 rad lies outside"):
        plan_to_joint_path(plan("reach"), CONFIG, start_q=bad, backend=backend("mink"))


def test_single_pose_plan_is_just_the_start_move() -> None:
    tcp = np.array([[0.5, 0.1, 0.2]])
    source = CartesianPlan(tcp=tcp, gripper=np.zeros(0), gripper_width=np.array([0.08]),
                           actions=np.zeros((0, 4)), dt=0.04, task="t", success=True)
    path = plan_to_joint_path(source, CONFIG, backend=backend("mink"))
    assert len(path.segments) == 1 and path.gripper_actions == ()
    traj = retime(path, RETIME)
    pos, _ = backend("mink").tcp_pose(traj.segments[0].q[-1])
    assert np.linalg.norm(pos - tcp[0]) <= CONFIG.tolerance_pos


def test_long_plan_1000_steps() -> None:
    source = plan("long_stack_1000")
    assert source.num_steps == 1000
    path, traj = converted("long_stack_1000", "mink")
    assert_trajectory_follows(path, traj, source)
    # the initial open, then three grasps and three releases
    assert [a.kind for a in traj.gripper_actions] == ["move"] + ["grasp", "move"] * 3


# --- CLI ---------------------------------------------------------------------------------------


def test_cli_ik_and_retime(tmp_path: Path) -> None:
    plan_file = save_plan(plan("pick_and_place"), tmp_path / "pp.plan.json")
    runner = CliRunner()
    res = runner.invoke(app, ["ik", str(plan_file), "--ik", "placo"])
    assert res.exit_code == 0, res.output
    path_file = tmp_path / "pp.path.json"
    assert path_file.is_file() and "max error" in res.output
    path = load_joint_path(path_file)
    assert path.metadata["ik"]["backend"] == "placo"
    res = runner.invoke(app, ["retime", str(path_file), "-o", str(tmp_path / "out.json"),
                              "--speed-scale", "0.3"])
    assert res.exit_code == 0, res.output
    traj = load_trajectory_json(tmp_path / "out.json")
    assert check_trajectory(traj, RETIME.envelope()).passed
    assert traj.metadata["retime"]["config"]["speed_scale"] == 0.3
    assert "check passed" in res.output


def test_cli_reports_a_bad_plan(tmp_path: Path) -> None:
    plan_file = save_plan(plan("hard_unreachable"), tmp_path / "far.plan.json")
    res = CliRunner().invoke(app, ["ik", str(plan_file)])
    assert res.exit_code == 2
    output = " ".join(res.output.split())  # rich wraps long lines
    assert "plan waypoint 96" in output and "outside the FR3's reachable workspace" in output
    obstacles = tmp_path / "obstacles.json"
    obstacles.write_text(json.dumps([{"name": "t", "pos": [0, 0, -1], "half_size": [1, 1, 0]}]))
    res = CliRunner().invoke(app, ["ik", str(plan_file), "--obstacles", str(obstacles)])
    assert res.exit_code == 2 and "half_size must be 3 positive numbers" in " ".join(res.output.split())


def _grazing_plan_and_wall(gap: float) -> tuple[CartesianPlan, BoxObstacle]:
    """A straight TCP line in +x at z = 0.2 m, and a wall beside it whose face lies ``gap`` [m]
    from the hand's collision box (half width 0.105 m) as the hand passes it."""
    n = 30
    tcp = np.column_stack([np.linspace(0.40, 0.60, n), np.zeros(n), np.full(n, 0.20)])
    source = CartesianPlan(tcp=tcp, gripper=np.ones(n - 1), gripper_width=np.full(n, 0.08),
                           actions=np.zeros((n - 1, 4)), dt=0.04, task="t", success=True)
    face = 0.105 + gap
    wall = BoxObstacle("wall", pos=(0.55, face + 0.02, 0.2), half_size=(0.03, 0.02, 0.1))
    return source, wall


def test_clearance_wins_over_tracking_within_the_obstacle_tolerance() -> None:
    """A plan grazing a wall 2 mm from the hand: the IK keeps its clearance and misses those
    waypoints by a few mm (reported as held back); with no obstacle tolerance it refuses."""
    source, wall = _grazing_plan_and_wall(0.002)
    obstacles = (*default_obstacles(), wall)
    path = plan_to_joint_path(source, CONFIG, obstacles=obstacles)
    tracking = path.metadata["ik"]["tracking"]
    held = tracking["held_back_waypoints"]
    assert held and tracking["passed"]
    assert CONFIG.tolerance_pos < tracking["max_position_error_m"] <= CONFIG.obstacle_tolerance_pos
    assert tracking["min_obstacle_distance_m"] > 0.0
    strict = IKConfig(obstacle_tolerance_pos=CONFIG.tolerance_pos)
    with pytest.raises(TrackingError, match="held back by the obstacle constraint"):
        plan_to_joint_path(source, strict, obstacles=obstacles)
    # far from the wall nothing is held back
    clear_plan, far_wall = _grazing_plan_and_wall(0.03)
    far = plan_to_joint_path(clear_plan, CONFIG, obstacles=(*default_obstacles(), far_wall))
    assert far.metadata["ik"]["tracking"]["held_back_waypoints"] == []
    assert far.metadata["ik"]["tracking"]["max_position_error_m"] <= CONFIG.tolerance_pos
    with pytest.raises(ConfigError, match="obstacle_tolerance_pos"):
        IKConfig(obstacle_tolerance_pos=1e-3)
