"""Tests of the differential-IK building blocks (franka_icem.ik): config, obstacles, gripper
events and both backends on the project's FR3 model."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.errors import ConfigError
from franka_icem.ik import (
    BoxObstacle,
    HandActionConfig,
    IKConfig,
    default_obstacles,
    gripper_events,
    obstacles_from_dicts,
    orientation_error,
)
from franka_icem.ik.mink_backend import OBSTACLE_PREFIX, MinkBackend, build_ik_model
from franka_icem.ik.placo_backend import PlacoBackend, urdf_with_obstacles
from franka_icem.limits import FR3_LIMITS, HOME_Q
from franka_icem.robot import fr3_urdf_path

CONFIG = IKConfig()


@pytest.fixture(scope="module")
def mink_backend() -> MinkBackend:
    return MinkBackend(CONFIG, default_obstacles())


@pytest.fixture(scope="module")
def placo_backend() -> PlacoBackend:
    return PlacoBackend(CONFIG, default_obstacles())


# --- config ------------------------------------------------------------------------------------


def test_config_defaults_and_validation() -> None:
    assert CONFIG.tolerance_pos == 2e-3 and CONFIG.tolerance_rot_deg == 1.0
    assert_allclose(CONFIG.tolerance_rot, np.deg2rad(1.0))
    lo, hi = CONFIG.joint_bounds()
    padded = FR3_LIMITS.with_margin(0.9, 0.02)
    assert_allclose(lo, padded.q_min + 0.05)
    assert_allclose(hi, padded.q_max - 0.05)
    with pytest.raises(ConfigError, match="IK backend must be one of mink, placo"):
        IKConfig(backend="pink")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"min_distance_from_limits must exceed 0\.040"):
        IKConfig(min_distance_from_limits=0.02)  # joint 1's zero-velocity zone is 0.0403 rad
    with pytest.raises(ConfigError, match="tolerance_pos"):
        IKConfig(tolerance_pos=0.0)
    with pytest.raises(ConfigError, match="posture must have 7"):
        IKConfig(posture=(0.0, 1.0))
    with pytest.raises(ConfigError, match="grasp_force"):
        HandActionConfig(grasp_force=100.0)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_target_rotation_points_down_with_yaw(yaw: float) -> None:
    rot = IKConfig(yaw=yaw).target_rotation()
    assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    assert_allclose(rot[:, 2], [0.0, 0.0, -1.0], atol=1e-12)  # TCP z axis straight down
    assert_allclose(np.arctan2(rot[1, 0], rot[0, 0]), yaw, atol=1e-12)


def test_home_pose_has_yaw_zero(mink_backend: MinkBackend) -> None:
    pos, rot = mink_backend.tcp_pose(HOME_Q)
    assert_allclose(pos, [0.3069, 0.0, 0.4869], atol=1e-3)  # fr3.md: 0.307 m ahead, 0.487 m high
    assert orientation_error(rot, CONFIG.target_rotation()) < 1e-6


def test_orientation_error_is_the_rotation_angle() -> None:
    c, s = np.cos(0.3), np.sin(0.3)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    assert_allclose(orientation_error(rz, np.eye(3)), 0.3, atol=1e-12)
    assert orientation_error(np.eye(3), np.eye(3)) == 0.0


# --- obstacles ---------------------------------------------------------------------------------


def test_box_obstacle_distance_and_validation() -> None:
    c, s = np.cos(np.pi / 8), np.sin(np.pi / 8)
    box = BoxObstacle("shelf", pos=(0.5, 0.0, 0.2), half_size=(0.1, 0.2, 0.05), quat=(c, 0.0, 0.0, s))
    pts = np.array([[0.5, 0.0, 0.2], [0.5, 0.0, 0.35], [0.5, 0.0, 0.24]])
    assert_allclose(box.signed_distance(pts), [-0.05, 0.10, -0.01], atol=1e-12)
    assert_allclose(box.rotation() @ box.rotation().T, np.eye(3), atol=1e-12)
    assert BoxObstacle.from_dict(box.to_dict()) == box
    with pytest.raises(ConfigError, match="half_size must be 3 positive"):
        BoxObstacle("bad", pos=(0, 0, 0), half_size=(0.1, 0.0, 0.1))
    with pytest.raises(ConfigError, match="unit quaternion"):
        BoxObstacle("bad", pos=(0, 0, 0), half_size=(0.1, 0.1, 0.1), quat=(1.0, 1.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match="unique"):
        obstacles_from_dicts([box.to_dict(), box.to_dict()])
    table = default_obstacles()[0]
    assert_allclose(table.signed_distance(np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.1]])), [0.0, 0.1],
                    atol=1e-12)


def test_ik_model_carries_obstacles_and_padded_ranges() -> None:
    import mujoco

    obstacles = (*default_obstacles(), BoxObstacle("post", pos=(0.6, 0.3, 0.2), half_size=(0.02, 0.02, 0.2)))
    model = build_ik_model(CONFIG, obstacles)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, OBSTACLE_PREFIX + "post")
    assert gid >= 0
    assert_allclose(model.geom_size[gid], [0.02, 0.02, 0.2])
    padded = CONFIG.limits()
    for i in range(7):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i + 1}")
        assert_allclose(model.jnt_range[jid], [padded.q_min[i], padded.q_max[i]])
    text, base, arm_links = urdf_with_obstacles(fr3_urdf_path().read_text(), obstacles)
    assert base == "fr3_link0"
    assert "fr3_link0" not in arm_links and "fr3_hand" in arm_links and "fr3_link7" in arm_links
    assert f'name="{OBSTACLE_PREFIX}post"' in text and "<visual" not in text


# --- gripper events ----------------------------------------------------------------------------


def _plan(gripper: list[float], width0: float = 0.08) -> CartesianPlan:
    n = len(gripper)
    tcp = np.tile([0.45, 0.0, 0.2], (n + 1, 1))
    width = np.full(n + 1, width0)
    closed = np.asarray(gripper) <= 0
    width[1:][closed] = 0.05  # the twin measured a 5 cm block while closed
    actions = np.zeros((n, 4))
    actions[:, 3] = gripper
    return CartesianPlan(tcp=tcp, gripper=np.asarray(gripper), gripper_width=width, actions=actions,
                         dt=0.04, task="t", success=True)


def test_gripper_events_grasp_then_release() -> None:
    plan = _plan([1, 1, -1, -0.5, -1, -1, 0.3, 1, 1])
    closed, events = gripper_events(plan, HandActionConfig())
    assert not closed
    assert [(e.waypoint, e.close) for e in events] == [(2, True), (6, False)]
    grasp, release = events[0].action, events[1].action
    assert grasp.kind == "grasp" and grasp.width == pytest.approx(0.05) and grasp.force == 20.0
    assert grasp.duration == pytest.approx(0.03 / 0.05 + 0.3)
    assert release.kind == "move" and release.width == 0.08 and release.force == 0.0


def test_gripper_events_debounce_and_empty_close() -> None:
    flicker = _plan([1, -1, 1, 1, -1, -1, -1, 1, 1])
    _, events = gripper_events(flicker, HandActionConfig(min_hold_steps=2))
    assert [(e.waypoint, e.close) for e in events] == [(4, True), (7, False)]
    _, events = gripper_events(flicker, HandActionConfig(min_hold_steps=1))
    assert [e.waypoint for e in events] == [1, 2, 4, 7]
    _, events = gripper_events(flicker, HandActionConfig())  # default: 3 steps (0.12 s) to count
    # the final open holds 2 steps only: in the twin the fingers had not moved yet, no hand call
    assert [(e.waypoint, e.close) for e in events] == [(4, True)]
    empty = _plan([1, -1, -1, -1])
    empty = CartesianPlan(tcp=empty.tcp, gripper=empty.gripper,
                          gripper_width=np.array([0.08, 0.0, 0.0, 0.0, 0.0]),
                          actions=empty.actions, dt=0.04, task="t", success=True)
    _, events = gripper_events(empty, HandActionConfig())
    assert events[0].action.kind == "move" and events[0].action.width == 0.0  # nothing to grasp
    closed, events = gripper_events(_plan([-1, -1], width0=0.0), HandActionConfig())
    assert closed and events == []


def test_grasp_width_is_what_the_fingers_held_not_a_flicker_at_the_end() -> None:
    """The twin holds a 47 mm block, then a one-step open flicker (ignored as a hand call) lets
    the fingers spring open and start closing again before the real release: the grasp's
    expected width is the 47 mm held, not the 15 mm the fingers passed at the end."""
    gripper = [1, 1, -1, -1, -1, -1, -1, -1, 1, -1, -1, 1, 1, 1]
    base = _plan(gripper)
    width = np.array(base.gripper_width)
    width[1:3] = 0.08
    width[3:9] = [0.06, 0.047, 0.047, 0.047, 0.047, 0.047]
    width[9:12] = [0.076, 0.02, 0.015]
    width[12:] = 0.08
    plan = CartesianPlan(tcp=base.tcp, gripper=base.gripper, gripper_width=width,
                         actions=base.actions, dt=0.04, task="t", success=True)
    _, events = gripper_events(plan, HandActionConfig())
    assert [(e.waypoint, e.close) for e in events] == [(2, True), (11, False)]
    assert events[0].action.kind == "grasp"
    assert events[0].action.width == pytest.approx(0.047)


def test_an_empty_hand_that_flickers_inside_its_closed_interval_is_no_grasp() -> None:
    """A stack plan (seed 0, attempt 3) closed the empty hand, flickered it open for one step,
    closed it and then opened it: the fingers read 10, 1, 0.1, then 70 (the flicker), 9.5 mm.
    The median over the interval was 9.5 mm, a "grasp" the FR3 failed (its fingers meet at 0);
    only settled states count, so it is a move to 0."""
    gripper = [1, -1, -1, -1, 1, -1, 1, 1, 1, 1]
    base = _plan(gripper)
    width = np.array(base.gripper_width)
    width[:] = [0.08, 0.08, 0.0104, 0.001, 0.0001, 0.0696, 0.0095, 0.0704, 0.079, 0.08, 0.08]
    plan = CartesianPlan(tcp=base.tcp, gripper=base.gripper, gripper_width=width,
                         actions=base.actions, dt=0.04, task="t", success=True)
    assert float(np.median(width[4:7])) > HandActionConfig().epsilon_inner  # the old rule's grasp
    _, events = gripper_events(plan, HandActionConfig())
    assert [(e.waypoint, e.close) for e in events] == [(1, True), (6, False)]
    assert events[0].action.kind == "move" and events[0].action.width == 0.0


# --- backends ----------------------------------------------------------------------------------


def test_backends_share_forward_kinematics(mink_backend: MinkBackend, placo_backend: PlacoBackend) -> None:
    rng = np.random.default_rng(0)
    lo, hi = CONFIG.joint_bounds()
    for q in rng.uniform(lo, hi, size=(50, 7)):
        p1, r1 = mink_backend.tcp_pose(q)
        p2, r2 = placo_backend.tcp_pose(q)
        assert_allclose(p1, p2, atol=1e-9)
        assert orientation_error(r1, r2) < 1e-9


@pytest.mark.parametrize("name", ["mink", "placo"])
def test_backend_tracks_a_target_continuously(name: str, mink_backend: MinkBackend,
                                              placo_backend: PlacoBackend) -> None:
    backend = mink_backend if name == "mink" else placo_backend
    backend.reset(HOME_Q)
    rot = CONFIG.target_rotation()
    start, _ = backend.tcp_pose(HOME_Q)
    step = backend.solve(start, rot)  # already there: the deadband leaves the arm alone
    assert step.iterations == 0
    assert_allclose(step.q, HOME_Q, atol=0)
    target = start + np.array([0.02, -0.01, -0.03])
    step = backend.solve(target, rot)
    assert step.position_error <= CONFIG.convergence * CONFIG.tolerance_pos
    assert step.orientation_error <= CONFIG.convergence * CONFIG.tolerance_rot
    pos, _ = backend.tcp_pose(step.q)
    assert_allclose(pos, step.position, atol=1e-9)
    assert np.max(np.abs(step.q - HOME_Q)) < 0.2  # a nearby solution, not a jump to another branch
    assert_allclose(backend.q, step.q, atol=0)


@pytest.mark.parametrize("name", ["mink", "placo"])
def test_backend_obstacle_distance(name: str, mink_backend: MinkBackend,
                                   placo_backend: PlacoBackend) -> None:
    backend = mink_backend if name == "mink" else placo_backend
    dist, pair = backend.obstacle_distance(HOME_Q)
    # at home the closest geometry is link 1's capsule, 0.103 m above the table (fixed height)
    assert dist == pytest.approx(0.103, abs=1e-3)
    assert pair.startswith("fr3_link1") and pair.endswith("/table")
    backend.reset(HOME_Q)
    low = backend.solve(np.array([0.45, 0.0, 0.03]), CONFIG.target_rotation())
    for _ in range(10):
        low = backend.solve(np.array([0.45, 0.0, 0.03]), CONFIG.target_rotation())
    dist, pair = backend.obstacle_distance(low.q)
    assert dist == pytest.approx(0.03 - 0.0095, abs=2e-3)  # fingertips 9.5 mm below the TCP
    assert "finger" in pair
    no_obstacles = MinkBackend(CONFIG, ()) if name == "mink" else PlacoBackend(CONFIG, ())
    assert no_obstacles.obstacle_distance(HOME_Q) == (float("inf"), "")
