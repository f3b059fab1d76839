"""Tests of the time parameterisation (franka_icem.timing) on synthetic joint paths."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from franka_icem.errors import ConfigError, TimeParameterizationError
from franka_icem.gripper import GripperAction
from franka_icem.joint_path import JointPath, PathSegment, load_joint_path, save_joint_path
from franka_icem.joint_trajectory import (
    SAMPLE_PERIOD,
    JointTrajectory,
    TrajectorySegment,
    load_trajectory_json,
    save_trajectory_json,
)
from franka_icem.limits import FR3_LIMITS, HOME_Q
from franka_icem.timing import (
    RetimeConfig,
    check_samples,
    check_trajectory,
    moving_average,
    path_deviation,
    retime,
    retime_segment,
    ruckig_move,
    toppra_reference,
)

ENV = RetimeConfig().envelope()


def _segment(q: np.ndarray, kind: str = "follow") -> PathSegment:
    m = q.shape[0]
    return PathSegment(q=q, kind=kind, tcp_target=np.full((m, 3), np.nan),  # type: ignore[arg-type]
                       plan_index=np.linspace(0.0, 1.0, m))


def random_path(rng: np.random.Generator, m: int = 200, amplitude: float = 0.6) -> np.ndarray:
    """A smooth random joint path from HOME_Q that stays 0.1 rad inside the envelope."""
    s = np.linspace(0.0, 1.0, m)[:, None]
    freq = rng.uniform(0.5, 2.5, size=(3, 7))
    phase = rng.uniform(0, 2 * np.pi, size=(3, 7))
    amp = rng.uniform(0.2, 1.0, size=(3, 7)) * amplitude / 3
    q = sum(amp[i] * (np.sin(2 * np.pi * freq[i] * s + phase[i]) - np.sin(phase[i])) for i in range(3))
    q = HOME_Q + q
    return np.clip(q, ENV.q_min + 0.1, ENV.q_max - 0.1)


def _rest(seg: TrajectorySegment) -> None:
    for arr in (seg.dq, seg.ddq):
        assert_allclose(arr[0], 0.0, atol=1e-12)
        assert_allclose(arr[-1], 0.0, atol=1e-12)


# --- the checker itself ----------------------------------------------------------------------


def _move_samples() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    goal = HOME_Q + np.array([0.4, -0.2, 0.3, 0.2, -0.5, 0.3, 0.8])
    return ruckig_move(HOME_Q, goal, max_velocity=ENV.dq_max * 0.5,
                       max_acceleration=ENV.ddq_max * 0.5, max_jerk=ENV.dddq_max * 0.5)


def test_checker_passes_a_ruckig_move_and_reports_peaks() -> None:
    q, dq, ddq = _move_samples()
    res = check_samples(q, dq, ddq, ENV)
    assert res.passed, res.summary()
    assert_allclose(res.peak_ratio["velocity"], np.max(np.abs(dq) / ENV.dq_max), rtol=0.01)
    assert_allclose(res.peak_ratio["jerk"], 0.5, atol=1e-6)


@pytest.mark.parametrize("quantity", ["jerk_fd", "velocity_fd", "position", "rest_start",
                                      "position_dependent_velocity", "not_finite", "consistency"])
def test_checker_catches_each_violation(quantity: str) -> None:
    q, dq, ddq = (a.copy() for a in _move_samples())
    k = q.shape[0] // 2
    if quantity == "jerk_fd":
        q[k:, 0] += 6e-6  # a 6 urad step: third difference 6e-6 / (1 ms)^3 = 6000 rad/s^3
    elif quantity == "velocity_fd":
        q[k:, 1] += 0.01  # 10 rad/s for one sample
    elif quantity == "position":
        q[:, 3] = ENV.q_max[3] + 0.01
    elif quantity == "rest_start":
        dq[0, 2] = 0.1
    elif quantity == "position_dependent_velocity":
        q[:, 0] = ENV.q_max[0] - 0.01  # inside the zone where upper(q) = 0
        dq[:] = 0.0
        dq[k, 0] = 0.05
    elif quantity == "not_finite":
        ddq[k, 4] = np.nan
    elif quantity == "consistency":
        dq[k] *= 2.0
    res = check_samples(q, dq, ddq, ENV)
    assert not res.passed
    assert quantity in {v.quantity for v in res.violations}, res.summary()


def test_checker_catches_a_jump_between_segments() -> None:
    q, dq, ddq = _move_samples()
    a = TrajectorySegment(q=q, dq=dq, ddq=ddq)
    b = TrajectorySegment(q=q + 1e-6, dq=dq, ddq=ddq)
    traj = JointTrajectory(segments=(a, b), gripper_actions=(GripperAction("move", 0.04),))
    res = check_trajectory(traj, ENV)
    assert [v.quantity for v in res.violations] == ["join"] * 7


# --- ruckig moves ------------------------------------------------------------------------------


def test_ruckig_move_is_straight_exact_and_whole_milliseconds() -> None:
    goal = HOME_Q + np.array([0.4, -0.2, 0.3, 0.2, -0.5, 0.3, 0.8])
    q, dq, ddq = _move_samples()
    assert_allclose(q[0], HOME_Q, atol=0)
    assert_allclose(q[-1], goal, atol=1e-15)
    direction = (goal - HOME_Q) / np.linalg.norm(goal - HOME_Q)
    offsets = (q - HOME_Q) - ((q - HOME_Q) @ direction)[:, None] * direction
    assert np.max(np.linalg.norm(offsets, axis=1)) < 1e-9  # phase-synchronised: a straight line
    assert np.all(np.abs(dq) <= ENV.dq_max * 0.5 + 1e-9)
    assert np.all(np.abs(ddq) <= ENV.ddq_max * 0.5 + 1e-9)


# --- toppra + jerk filter ----------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_fuzz_follow_segments_hold_every_limit(seed: int) -> None:
    """Seeded random smooth paths: no NaN, every sample inside the envelope, at rest at both ends,
    exactly at the path's ends, close to the toppra path."""
    rng = np.random.default_rng(seed)
    q_path = random_path(rng, m=int(rng.integers(20, 400)), amplitude=float(rng.uniform(0.1, 1.5)))
    config = RetimeConfig(speed_scale=float(rng.uniform(0.2, 0.9)),
                          accel_scale=float(rng.uniform(0.2, 0.9)),
                          jerk_scale=float(rng.uniform(0.2, 0.9)))
    seg, timing = retime_segment(_segment(q_path), config)
    assert np.all(np.isfinite(seg.q)) and np.all(np.isfinite(seg.dq)) and np.all(np.isfinite(seg.ddq))
    res = check_samples(seg.q, seg.dq, seg.ddq, config.envelope())
    assert res.passed, res.summary()
    assert res.peak_ratio["jerk"] <= config.jerk_scale + 1e-6
    _rest(seg)
    assert_allclose(seg.q[0], q_path[0], atol=0)
    assert_allclose(seg.q[-1], q_path[-1], atol=0)
    assert timing.max_path_deviation <= config.max_path_deviation


def test_moving_average_jerk_bound_and_derivatives() -> None:
    q_path = random_path(np.random.default_rng(7), m=300, amplitude=1.0)
    ref = toppra_reference(q_path, ENV, speed_scale=0.8, accel_scale=0.8, grid_step=0.004,
                           min_gridpoints=50, max_gridpoints=6000)
    jmax = ENV.dddq_max * 0.3
    q, dq, ddq, window = moving_average(ref, max_jerk=jmax)
    assert window >= SAMPLE_PERIOD
    jerk_fd = np.diff(q, 3, axis=0) / SAMPLE_PERIOD**3
    assert np.max(np.abs(jerk_fd) / jmax) <= 1.0 + 1e-6
    # derivatives are exact: central differences agree to O(dt^2 * jerk)
    v_c = (q[2:] - q[:-2]) / (2 * SAMPLE_PERIOD)
    assert_allclose(dq[1:-1], v_c, atol=jmax.max() * SAMPLE_PERIOD**2)
    a_c = (dq[2:] - dq[:-2]) / (2 * SAMPLE_PERIOD)
    assert_allclose(ddq[1:-1], a_c, atol=jmax.max() * SAMPLE_PERIOD)
    # it follows toppra's path closely and ends exactly at rest
    ref_q, _, _ = ref.sample()
    assert np.max(path_deviation(q, ref_q, round(window / SAMPLE_PERIOD) + 2)) < 1e-4
    assert q.shape[0] == ref_q.shape[0] + round(window / SAMPLE_PERIOD)


def test_straight_follow_and_ruckig_move_agree() -> None:
    """Two time-parameterisation backends on one straight path: toppra + jerk filter and ruckig."""
    goal = HOME_Q + np.array([0.5, 0.3, -0.4, 0.4, 0.6, -0.3, 1.0])
    line = np.linspace(HOME_Q, goal, 50)
    config = RetimeConfig()
    f, tf = retime_segment(_segment(line, "follow"), config)
    m, tm = retime_segment(_segment(line, "move"), config)
    for seg in (f, m):
        assert check_samples(seg.q, seg.dq, seg.ddq, config.envelope()).passed
    # ruckig is time-optimal with a jerk limit; toppra without one, then the average adds W
    assert_allclose(tf.duration, tm.duration, rtol=0.15)
    assert_allclose(f.q[-1], m.q[-1], atol=0)


def test_position_dependent_velocity_limit_near_joint_limit() -> None:
    """A path that ends 0.06 rad before joint 1's upper limit slows down as the limit demands."""
    end = HOME_Q.copy()
    end[0] = ENV.q_max[0] - 0.06
    start = end.copy()
    start[0] -= 1.2
    line = np.linspace(start, end, 40)
    config = RetimeConfig(speed_scale=1.0, accel_scale=1.0, jerk_scale=1.0)
    seg, _ = retime_segment(_segment(line), config)
    lo, up = ENV.velocity_bounds(seg.q)
    assert np.all(seg.dq <= up + 1e-9) and np.all(seg.dq >= lo - 1e-9)
    near = seg.q[:, 0] > ENV.q_max[0] - 0.08
    assert np.any(near)
    assert np.max(seg.dq[near, 0]) < 0.3 * ENV.dq_max[0]  # far below dq_max because of the limit
    assert check_samples(seg.q, seg.dq, seg.ddq, ENV).passed


def test_path_into_the_zero_velocity_zone_fails_loudly() -> None:
    end = HOME_Q.copy()
    end[0] = ENV.q_max[0] - 0.005  # upper(q) = 0 within dq_offset^2 / (2 ddq_dec) = 0.04 rad
    start = end.copy()
    start[0] -= 0.5
    with pytest.raises(TimeParameterizationError, match="fr3_joint1 towards its position limit"):
        retime_segment(_segment(np.linspace(start, end, 20)))


def test_waypoint_outside_envelope_is_named() -> None:
    q = np.linspace(HOME_Q, HOME_Q + 0.1, 10)
    q[6, 3] = ENV.q_max[3] + 0.01
    with pytest.raises(TimeParameterizationError, match="waypoint 6: fr3_joint4"):
        retime_segment(_segment(q))


def test_crooked_move_is_rejected() -> None:
    q = np.linspace(HOME_Q, HOME_Q + 0.3, 10)
    q[4, 2] += 0.01
    with pytest.raises(TimeParameterizationError, match="waypoint 4 lies"):
        retime_segment(_segment(q, "move"))


# --- retime over a whole path ------------------------------------------------------------------


def test_retime_path_with_gripper_actions_and_idle_segment() -> None:
    rng = np.random.default_rng(11)
    p1 = random_path(rng, m=120)
    move = np.linspace(HOME_Q, p1[0], 10)
    p2 = p1[-1] + (random_path(rng, m=80) - HOME_Q) * 0.5
    p2 = np.clip(p2, ENV.q_min + 0.1, ENV.q_max - 0.1)
    p2[0] = p1[-1]
    idle = np.repeat(p2[-1:], 2, axis=0)  # two gripper actions back to back
    segments = (_segment(move, "move"), _segment(p1), _segment(p2), _segment(idle))
    actions = (
        GripperAction("move", 0.08, duration=0.5),
        GripperAction("grasp", 0.02, force=20.0, duration=1.0),
        GripperAction("move", 0.08, duration=0.5),
    )
    path = JointPath(segments=segments, gripper_actions=actions, metadata={"source": "test"})
    traj = retime(path)
    assert len(traj.segments) == 4
    assert traj.gripper_actions == actions
    assert traj.segments[3].num_samples == 1
    res = check_trajectory(traj, ENV)
    assert res.passed, res.summary()
    for seg in traj.segments:
        _rest(seg)
    for a, b in zip(traj.segments[:-1], traj.segments[1:], strict=True):
        assert_allclose(b.q[0], a.q[-1], atol=0)
    assert traj.metadata["source"] == "test"
    assert [s["kind"] for s in traj.metadata["retime"]["segments"]] == ["move", "follow", "follow",
                                                                        "follow"]
    assert traj.duration > 2.0


def test_retime_rejects_disjoint_segments() -> None:
    a = _segment(np.linspace(HOME_Q, HOME_Q + 0.1, 5))
    b = _segment(np.linspace(HOME_Q + 0.2, HOME_Q + 0.3, 5))
    path = JointPath(segments=(a, b), gripper_actions=(GripperAction("move", 0.05),))
    with pytest.raises(TimeParameterizationError, match="segment 1 starts"):
        retime(path)


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="speed_scale"):
        RetimeConfig(speed_scale=0.0)
    with pytest.raises(ConfigError, match="attempt_shrink"):
        RetimeConfig(attempt_shrink=1.0)
    assert RetimeConfig(margin=1.0, position_padding=0.0).envelope() is FR3_LIMITS


# --- JSON round trips --------------------------------------------------------------------------


def test_joint_path_and_trajectory_json_round_trip(tmp_path) -> None:  # type: ignore[no-untyped-def]
    q = np.linspace(HOME_Q, HOME_Q + 0.2, 6)
    tgt = np.full((6, 3), np.nan)
    tgt[2:] = [0.4, 0.0, 0.2]
    seg = PathSegment(q=q, kind="follow", tcp_target=tgt, plan_index=np.arange(6.0))
    path = JointPath(segments=(seg,), gripper_actions=(GripperAction("grasp", 0.0, force=30.0),),
                     initial_gripper_width=0.07, metadata={"plan_sha256": "abc"})
    back = load_joint_path(save_joint_path(path, tmp_path / "p.path.json"))
    assert_allclose(back.segments[0].q, q, atol=0)
    assert_allclose(back.segments[0].tcp_target, tgt, atol=0)  # NaN rows survive as null
    assert back.gripper_actions == path.gripper_actions
    assert back.initial_gripper_width == 0.07 and back.metadata == path.metadata

    traj = retime(path)
    again = load_trajectory_json(save_trajectory_json(traj, tmp_path / "t.json"))
    assert_allclose(again.segments[0].q, traj.segments[0].q, atol=0)
    assert_allclose(again.segments[0].ddq, traj.segments[0].ddq, atol=0)
    assert again.gripper_actions == traj.gripper_actions
    assert again.metadata["retime"]["segments"][0]["kind"] == "follow"


# --- plan timing ---------------------------------------------------------------------------------
def _scripted_push_path():  # type: ignore[no-untyped-def]
    from franka_icem.ik import IKConfig, plan_to_joint_path
    from tests import replay_cases as rc

    plan = rc.scripted_twin_plan("push", 0)
    return plan, plan_to_joint_path(plan, IKConfig())


def test_plan_timing_keeps_the_twins_pace() -> None:
    """The default export follows the plan's own timing: the arm motion takes at most 1.1 x the
    twin's time (measured on the scripted push: 1.03, the conservative timing 1.25), and the
    commanded joints pass the plan's waypoints at about the twin's times."""
    from franka_icem.timing import plan_waypoints, timing_summary

    plan, path = _scripted_push_path()
    assert path.plan_dt == pytest.approx(plan.dt)
    faithful = retime(path, RetimeConfig())
    conservative = retime(path, RetimeConfig(timing="optimal"))
    fast, slow = timing_summary(faithful.metadata), timing_summary(conservative.metadata)
    assert fast is not None and fast["timing"] == "plan" and slow is not None and slow["timing"] == "optimal"
    assert 1.0 <= fast["ratio"] <= 1.1 and fast["ratio"] < slow["ratio"]
    assert fast["plan_duration"] == pytest.approx(plan.num_steps * plan.dt)
    # time-faithful: the follow segment's joint positions at the plan's control steps (shifted by
    # how much longer the segment is) stay within 0.05 rad of the IK's waypoints
    seg = faithful.segments[1]
    q_wp, t_wp = plan_waypoints(path.segments[1], plan.dt)
    scale = (seg.q.shape[0] - 1) * 1e-3 / t_wp[-1]
    rows = np.minimum(np.round(t_wp * scale / 1e-3).astype(int), seg.q.shape[0] - 1)
    assert np.max(np.abs(seg.q[rows] - q_wp)) < 0.05


def test_plan_timing_is_recorded_per_segment_and_limits_still_hold() -> None:
    from franka_icem.timing import check_trajectory

    _, path = _scripted_push_path()
    traj = retime(path)
    segments = traj.metadata["retime"]["segments"]
    assert [s["timing"] for s in segments] == ["move", "plan"]
    assert segments[0]["time_scale"] is None and segments[1]["time_scale"] >= 1.0
    assert check_trajectory(traj, RetimeConfig().envelope()).passed
    # a path without plan timing is timed as fast as its limits allow, as before
    untimed = JointPath(segments=path.segments, gripper_actions=path.gripper_actions,
                        initial_gripper_width=path.initial_gripper_width)
    assert [s["timing"] for s in retime(untimed).metadata["retime"]["segments"]] == ["move", "optimal"]


def test_plan_speed_slows_the_whole_plan() -> None:
    from franka_icem.timing import timing_summary

    _, path = _scripted_push_path()
    half = timing_summary(retime(path, RetimeConfig(plan_speed=0.5)).metadata)
    assert half is not None and half["ratio"] >= 2.0


def test_plan_timed_reference_rejects_bad_times() -> None:
    from franka_icem.timing.toppra_segment import plan_timed_reference

    q = np.tile(HOME_Q, (3, 1))
    with pytest.raises(TimeParameterizationError, match="strictly increasing"):
        plan_timed_reference(q, np.array([0.0, 0.1, 0.1]), FR3_LIMITS, speed_scale=1.0, accel_scale=1.0,
                             plan_speed=1.0, grid_period=0.004, min_gridpoints=10, max_gridpoints=100)
    with pytest.raises(ConfigError, match="timing must be 'plan' or 'optimal'"):
        RetimeConfig(timing="fast")
