"""TwinEnv: Fetch action mapping, vectorised helpers, state save/restore, determinism."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from franka_icem.errors import ConfigError
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import STATE_SPEC, TwinEnv


@pytest.fixture(scope="module")
def env() -> TwinEnv:
    return TwinEnv(default_twin("stack"))


def test_attributes(env: TwinEnv) -> None:
    assert env.substeps == 10 and env.control_dt == pytest.approx(0.04)  # stack steps at 4 ms
    assert_allclose(env.action_low, -np.ones(4)) and assert_allclose(env.action_high, np.ones(4))
    assert env.nq == 3 + 2 + 7 * 2 and env.nv == 3 + 2 + 6 * 2 and env.nu == 4
    assert env.state_size == mujoco.mj_stateSize(env.model, STATE_SPEC)
    assert env.object_qpos_idx.shape == (2, 7) and env.object_dof_idx.shape == (2, 6)


def _variant(task: str = "stack", **physics: object) -> TwinEnv:
    cfg = default_twin(task)
    return TwinEnv(dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, **physics)))


@pytest.fixture(scope="module")
def free_hand() -> TwinEnv:
    """The stack twin whose hand may close on nothing (to test the gripper mapping alone)."""
    return _variant(grasp_needs_object=False)


def test_action_to_ctrl_fetch_convention(free_hand: TwinEnv) -> None:
    env = free_hand
    env.reset(0)
    q, v, c0 = env.data.qpos.copy(), env.data.qvel.copy(), env.data.ctrl.copy()

    def a2c(action: list[float], qpos: np.ndarray = q, ctrl: np.ndarray = c0) -> np.ndarray:
        return env.action_to_ctrl(qpos, v, ctrl, np.array(action))

    assert env.gripper_binary  # default: any a[3] > 0 opens fully, as the FR3 export does
    assert a2c([1.0, -0.5, 0.2, 0.05])[env.gripper_ctrl_idx] == 0.08
    assert a2c([0, 0, 0, 1e-6])[env.gripper_ctrl_idx] == 0.08
    for a3 in (0.0, -0.3, -1.0):  # any a[3] <= 0 closes fully
        assert a2c([0, 0, 0, a3])[env.gripper_ctrl_idx] == 0.0
    assert a2c([0, 0, 0, 5.0])[env.gripper_ctrl_idx] == 0.08
    # proportional mode: 0.08 * clip(gain * a[3], 0, 1)
    prop = _variant("push", gripper_mode="proportional", gripper_gain=4.0)
    prop.reset(0)
    d = prop.data
    width = prop.action_to_ctrl(d.qpos, d.qvel, d.ctrl, np.array([0, 0, 0, 0.05]))[prop.gripper_ctrl_idx]
    assert_allclose(width, 0.016, atol=1e-15)
    # closed mode (Fetch's block_gripper): the fingers stay closed whatever a[3] says
    push = TwinEnv(default_twin("push"))
    push.reset(0)
    assert push.gripper_closed and push.finger_width == 0.0
    d = push.data
    assert push.action_to_ctrl(d.qpos, d.qvel, d.ctrl, np.array([0, 0, 0, 1.0]))[push.gripper_ctrl_idx] == 0.0


def test_prototype_position_servo_targets() -> None:
    """tcp_limits off: slide targets are the current TCP + 0.05 a[:3], clipped to the workspace."""
    env = _variant(tcp_limits=False)
    env.reset(0)
    d = env.data
    ctrl = env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, np.array([1.0, -0.5, 0.2, 1.0]))
    assert_allclose(ctrl[env.slide_ctrl_idx], env.tcp + 0.05 * np.array([1.0, -0.5, 0.2]), atol=1e-15)
    q_edge = d.qpos.copy()
    q_edge[env.slide_qpos_idx] = env.bounds_high - 0.01
    c = env.action_to_ctrl(q_edge, d.qvel, d.ctrl, np.array([3.0, 3.0, 3.0, 1.0]))
    assert_allclose(c[env.slide_ctrl_idx], env.bounds_high, atol=0)


def test_commanded_velocity_stays_inside_the_fr3_bounds(env: TwinEnv) -> None:
    """Each step the commanded TCP velocity keeps to the speed ellipsoid, changes by at most the
    acceleration ellipsoid times the control period, and can stop at the workspace bounds."""
    rng = np.random.default_rng(1)
    vmax, a = env.tcp_max_speed, env.tcp_max_accel
    dv_max = a * env.control_dt
    v_prev = rng.uniform(-1.0, 1.0, size=(500, 3)) * vmax / np.sqrt(3.0)
    request = rng.uniform(-3.0, 3.0, size=(500, 3))
    centre = np.broadcast_to(0.5 * (env.bounds_low + env.bounds_high), (500, 3))
    v = env.commanded_velocity(centre, v_prev, request)  # far from the bounds: nothing to brake for
    assert np.all(np.linalg.norm(v / vmax, axis=1) <= 1.0 + 1e-12)
    assert np.all(np.linalg.norm((v - v_prev) / dv_max, axis=1) <= 1.0 + 1e-12)
    # anywhere: never faster towards a bound than lets the TCP stop there
    tcp = rng.uniform(env.bounds_low, env.bounds_high, size=(500, 3))
    v = env.commanded_velocity(tcp, v_prev, request)
    room_hi, room_lo = env.bounds_high - tcp, tcp - env.bounds_low
    assert np.all(v <= np.sqrt(2 * a * room_hi) + 1e-12) and np.all(-v <= np.sqrt(2 * a * room_lo) + 1e-12)
    # a small request from rest is met exactly, in its direction
    small = np.array([[0.01, -0.02, 0.005]])
    assert_allclose(env.commanded_velocity(centre[:1], np.zeros((1, 3)), small), small, atol=1e-15)


def test_twin_tcp_moves_only_as_the_fr3_can(env: TwinEnv) -> None:
    """Stepped with full actions, reversals included, the TCP keeps under the speed bound and its
    acceleration averaged over two control steps under the acceleration bound (x: 0.55 m/s,
    2 m/s^2), where the prototype servo reached 0.83 m/s and 74 m/s^2. (Over one step the
    servo's catching up after a reversal reaches 1.6 times the bound.)"""
    env.reset(0)
    m, d = env.model, env.data
    vx, v_step = [], [0.0]
    for k in range(30):
        a = np.array([1.0 if (k // 8) % 2 == 0 else -1.0, 0.0, 0.0, 1.0])
        d.ctrl[:] = env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, a)
        for _ in range(env.substeps):
            mujoco.mj_step(m, d)
            vx.append(d.qvel[env.slide_dof_idx[0]])
        v_step.append(d.qvel[env.slide_dof_idx[0]])
    v = np.array(v_step)
    assert max(np.abs(vx)) <= env.tcp_max_speed[0] * 1.02
    assert np.max(np.abs(v[2:] - v[:-2])) / (2 * env.control_dt) <= env.tcp_max_accel[0] * 1.1
    assert np.max(np.abs(np.diff(v))) / env.control_dt <= env.tcp_max_accel[0] * 1.7


def test_the_hand_closes_only_around_an_object(env: TwinEnv) -> None:
    """grasp_needs_object: a close command with nothing between the fingers never reaches them
    (no hand call that grasps nothing); with a block between them it does."""
    ep = env.reset(0)
    d = env.data
    close = np.array([0.0, 0.0, 0.0, -1.0])
    assert not env.object_between_fingers(d.qpos)
    assert env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, close)[env.gripper_ctrl_idx] == 0.08
    q = d.qpos.copy()
    q[env.slide_qpos_idx] = ep.object_start[0, :3] + np.array([0.0, 0.0, 0.005])
    assert env.object_between_fingers(q)
    assert env.action_to_ctrl(q, d.qvel, d.ctrl, close)[env.gripper_ctrl_idx] == 0.0
    q[env.slide_qpos_idx] = ep.object_start[0, :3] + np.array([0.0, 0.07, 0.0])  # beside it
    assert not env.object_between_fingers(q)


def test_a_close_with_only_the_pads_edge_at_the_block_never_reaches_the_hand(env: TwinEnv) -> None:
    """grasp_needs_object asks for the pads' centre to face the object (within its half extent
    in x and its half height in z): stack3 seed 8 of session 10 closed with block 1's centre
    35 mm off in x, inside the centres-between-the-fingers window (36 mm), and closed on
    nothing beside the block."""
    ep = env.reset(0)
    d = env.data
    close = np.array([0.0, 0.0, 0.0, -1.0])
    block = ep.object_start[0, :3]
    half = env._object_half[0]
    q = d.qpos.copy()
    for offset, grasps in (((0.0, 0.0, 0.0), True), ((0.017, 0.015, -0.01), True),
                           ((half[0] - 1e-4, 0.0, 0.0), True), ((0.035, 0.0, 0.0), False),
                           ((0.0, 0.0, half[2] + 0.005), False)):
        q[env.slide_qpos_idx] = block - np.array(offset)
        assert env.objects_graspable(q)[0] == grasps, offset
        width = env.action_to_ctrl(q, d.qvel, d.ctrl, close)[env.gripper_ctrl_idx]
        assert width == (0.0 if grasps else 0.08), offset
    q[env.slide_qpos_idx] = block - np.array([0.035, 0.0, 0.0])
    assert env.object_between_fingers(q)  # the wider window still counts it as between


def _descend_open_hand(env: TwinEnv, dy: float) -> tuple[float, float]:
    """The open hand 8 cm above block 0, offset ``dy`` in y, driven down at full action for 1 s:
    the lowest finger bottom's height above the block's top [m] and how far the block moved."""
    ep = env.reset(0)
    d = env.data
    block = ep.object_start[0, :3].copy()
    d.qpos[env.slide_qpos_idx] = block + np.array([0.0, dy, 0.08])
    d.act[env.slide_act_idx] = d.qpos[env.slide_qpos_idx]
    mujoco.mj_forward(env.model, d)
    top = block[2] + env._object_half[0, 2]
    lowest = np.inf
    for _ in range(25):
        env.step(np.array([0.0, 0.0, -1.0, 1.0]))
        lowest = min(lowest, env.tcp[2] - 0.0095 - top)  # the pads reach 9.5 mm below the TCP
    return float(lowest), float(np.linalg.norm(d.qpos[env.object_qpos_idx[0, :3]] - block))


def test_an_open_finger_does_not_land_on_a_free_block() -> None:
    """finger_brake: the open hand driven down at full action with one finger over block 0's
    edge (30 mm off in y: the pad overlaps the block by 15 mm) stops above the block's top;
    without the brake the pad lands on it (stack3 seed 0, stack seed 3 of session 10). Centred,
    the fingers go down beside the block as before."""
    env = _variant(finger_brake=True)
    assert env.finger_braked
    gap, moved = _descend_open_hand(env, 0.03)
    assert 0.0 < gap < 0.003 and moved < 1e-3
    gap_off, _ = _descend_open_hand(_variant(finger_brake=False), 0.03)
    assert gap_off < 0.0  # landed on the block
    centred, moved = _descend_open_hand(env, 0.0)
    assert centred < -0.02 and moved < 1e-3


def _push_with_open_finger(env: TwinEnv) -> float:
    """The open hand lowered beside block 0 (the block between its fingers, 10 mm off-centre in
    y), then driven along -y at full action for 1 s: how far the block moved [m]."""
    ep = env.reset(0)
    d = env.data
    block = ep.object_start[0, :3].copy()
    d.qpos[env.slide_qpos_idx] = block + np.array([0.0, 0.01, 0.0])
    d.act[env.slide_act_idx] = d.qpos[env.slide_qpos_idx]
    mujoco.mj_forward(env.model, d)
    for _ in range(25):
        env.step(np.array([0.0, 1.0, 0.0, 1.0]))
    return float(np.linalg.norm(d.qpos[env.object_qpos_idx[0, :3]] - block))


def test_an_open_finger_does_not_push_a_free_block() -> None:
    """finger_brake works along every axis: the open hand driven sideways into the block
    between its fingers stops 2 mm short; without the brake the pad pushes the block away
    (stack seed 3 with the brake on the descent alone: the pad pushed block 0 to its goal
    without a grasp, a contact the rules reject, and MPC hovered for 168 steps)."""
    assert _push_with_open_finger(_variant(finger_brake=True)) < 1e-3
    assert _push_with_open_finger(_variant(finger_brake=False)) > 0.05


def test_finger_brake_caps_only_the_motion_towards_a_free_object(env: TwinEnv) -> None:
    """The cap: v T + v^2 / (2 a) <= gap - 2 mm above the top for a finger box over the
    object; nothing for motion away, a finger clear of it, a held object; off for the pushing
    tasks."""
    ep = env.reset(0)
    q = env.data.qpos.copy()
    block = ep.object_start[0, :3].copy()
    top = block[2] + env._object_half[0, 2]
    v = np.array([0.0, 0.0, -0.6])
    q[env.slide_qpos_idx] = block + np.array([0.0, 0.03, 0.05])
    capped = env.finger_brake(q, v)[2]
    gap = q[env.slide_qpos_idx[2]] - 0.0003 - 0.0092 - top - 0.002  # the pad's bottom, less 2 mm
    a, lag = env.tcp_max_accel[2], env._stop_delay
    assert_allclose(-capped * lag + capped**2 / (2 * a), gap, rtol=1e-9)
    assert_allclose(env.finger_brake(q, np.array([0.2, 0.1, 0.4])), [0.2, 0.1, 0.4], atol=0)
    q_beside = q.copy()
    q_beside[env.slide_qpos_idx] = block  # centred, the pads beside the block, 15 mm from it
    assert_allclose(env.finger_brake(q_beside, v), v, atol=0)
    sideways = env.finger_brake(q_beside, np.array([0.0, -0.5, 0.0]))[1]  # the +y pad towards it
    assert_allclose(-sideways * lag + sideways**2 / (2 * env.tcp_max_accel[1]), 0.015 - 0.002, rtol=1e-6)
    q_wide = q.copy()
    q_wide[env.slide_qpos_idx] = block + np.array([0.0, 0.015, 0.05])  # pads clear of it
    assert_allclose(env.finger_brake(q_wide, v), v, atol=0)
    held = np.ones(env.cfg.n_objects, dtype=bool)
    assert_allclose(env.finger_brake(q, v, held), v, atol=0)
    assert not _variant("push").finger_braked and not _variant(finger_brake=False).finger_braked


def test_blocking_hand_holds_the_arm_while_the_fingers_move(free_hand: TwinEnv) -> None:
    env = free_hand
    env.reset(0)
    assert env.gripper_blocking  # default in binary mode
    d = env.data
    up = np.array([0.0, 0.0, 1.0, 1.0])
    # the command changes (open -> close): a[:3] is ignored, no velocity is commanded
    close = np.array([0.0, 0.0, 1.0, -1.0])
    ctrl = env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, close)
    assert_allclose(ctrl[env.slide_ctrl_idx], 0.0, atol=0)
    # the same command as before moves the arm up
    assert env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, up)[env.slide_ctrl_idx][2] > 0.0
    # stepping: the TCP stays put until the fingers have closed, then rises
    start = env.tcp
    held = 0
    for _ in range(10):
        before = env.tcp
        env.step(close)
        if np.linalg.norm(env.tcp - before) < 1e-3:
            held += 1
        else:
            break
    assert 2 <= held <= 8, held  # the fingers take a few 40 ms steps to close
    assert env.finger_width < 0.005  # closed on nothing
    assert np.linalg.norm(env.tcp[:2] - start[:2]) < 1e-3 and env.tcp[2] > start[2] + 0.002
    # opening blocks the same way: the rising arm coasts to rest (a few mm)
    before = env.tcp
    for _ in range(3):
        env.step(up)
    assert np.linalg.norm(env.tcp - before) < 8e-3
    # a moving arm comes to rest before the new command reaches the fingers
    for _ in range(6):
        env.step(np.array([0.0, 0.0, -1.0, 1.0]))
    assert np.linalg.norm(env.data.qvel[env.slide_dof_idx]) > 0.1
    width = env.finger_width
    v_before = np.linalg.norm(d.ctrl[env.slide_ctrl_idx])
    ctrl = env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, close)
    assert ctrl[env.gripper_ctrl_idx] == 0.08 and np.linalg.norm(ctrl[env.slide_ctrl_idx]) < v_before
    env.step(close)
    assert env.finger_width == pytest.approx(width, abs=1e-3)  # not started yet
    closing_speeds = []
    for _ in range(15):
        before = env.finger_width
        env.step(close)
        if env.finger_width < before - 1e-4:  # the fingers moved in this step
            closing_speeds.append(float(np.linalg.norm(env.data.qvel[env.slide_dof_idx])))
    assert env.finger_width < 0.005 and closing_speeds and max(closing_speeds) < 0.01
    # switched off: the arm moves on the step the command changes
    free = _variant(gripper_blocking=False, grasp_needs_object=False)
    free.reset(0)
    assert not free.gripper_blocking
    z = free.tcp[2]
    free.step(close)
    assert free.tcp[2] > z + 0.002


def test_a_hand_call_runs_to_completion(free_hand: TwinEnv) -> None:
    """A command issued while the fingers still move never reaches them (libfranka's hand
    calls block): close, then 'open' at once, closes fully and only then opens."""
    env = free_hand
    env.reset(0)
    assert env.gripper_command == 1.0
    env.step(np.array([0.0, 0.0, 0.0, -1.0]))  # at rest: the close starts
    assert env.gripper_command == -1.0
    widths = []
    for _ in range(3):  # the fingers are moving: 'open' is ignored, the arm holds
        env.step(np.array([0.0, 0.0, 1.0, 1.0]))
        widths.append(env.finger_width)
        if env.gripper_command == 1.0:
            break
    assert min(widths) < 0.001, widths  # closed all the way before the open started
    for _ in range(4):
        env.step(np.array([0.0, 0.0, 0.0, 1.0]))
    assert env.gripper_command == 1.0 and env.finger_width > 0.07


def test_action_to_ctrl_vectorised(env: TwinEnv) -> None:
    rng = np.random.default_rng(0)
    env.reset(0)
    q = np.tile(env.data.qpos, (6, 5, 1))
    q[..., env.slide_qpos_idx] += rng.uniform(-0.05, 0.05, size=(6, 5, 3))
    v = np.tile(env.data.qvel, (6, 5, 1))
    v[..., env.finger_dof_idx] = rng.uniform(-0.02, 0.02, size=(6, 5, 2))  # some still moving
    c = np.tile(env.data.ctrl, (6, 5, 1))
    a = rng.uniform(-1.2, 1.2, size=(6, 5, 4))
    batch = env.action_to_ctrl(q, v, c, a)
    assert batch.shape == (6, 5, env.nu)
    blocked = 0
    for i in range(6):
        for j in range(5):
            one = env.action_to_ctrl(q[i, j], v[i, j], c[i, j], a[i, j])
            assert_allclose(batch[i, j], one, atol=0)
            blocked += bool(np.all(one[env.slide_ctrl_idx] == 0.0))
    assert 0 < blocked < 30


def test_decode_matches_data_and_is_vectorised(env: TwinEnv) -> None:
    rng = np.random.default_rng(1)
    qs, vs = [], []
    env.reset(2)
    for _ in range(8):
        env.step(rng.uniform(-1, 1, size=4))
        qs.append(env.data.qpos.copy())
        vs.append(env.data.qvel.copy())
        s = env.state()
        assert_allclose(s.tcp, env.tcp, atol=0)
        assert_allclose(s.finger_width, env.finger_width, atol=1e-15)
        for i in range(2):
            assert_allclose(s.objects_pos[i], env.data.joint(f"object{i}_joint").qpos[:3], atol=0)
            assert_allclose(s.objects_linvel[i], env.data.joint(f"object{i}_joint").qvel[:3], atol=0)
    q = np.array(qs).reshape(2, 4, -1)
    v = np.array(vs).reshape(2, 4, -1)
    batch = env.decode(q, v)
    assert batch.shape == (2, 4) and batch.objects_pos.shape == (2, 4, 2, 3)
    flat = [env.decode(qq, vv) for qq, vv in zip(qs, vs, strict=True)]
    assert_allclose(batch.objects_pos.reshape(8, 2, 3), [f.objects_pos for f in flat], atol=0)
    assert_allclose(batch.tcp.reshape(8, 3), [f.tcp for f in flat], atol=0)
    with pytest.raises(ConfigError, match="decode needs qpos"):
        env.decode(q[..., :-1], v)


def test_state_roundtrip_is_deterministic(env: TwinEnv) -> None:
    env.reset(4)
    rng = np.random.default_rng(2)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, size=4))
    saved = env.get_state()
    actions = rng.uniform(-1, 1, size=(10, 4))
    for a in actions:
        env.step(a)
    first = env.get_state()
    env.set_state(saved)
    for a in actions:
        env.step(a)
    assert_allclose(env.get_state(), first, atol=0)
    with pytest.raises(ConfigError, match="state must have shape"):
        env.set_state(saved[:-1])


def test_same_seed_same_start(env: TwinEnv) -> None:
    a = env.reset(11)
    s1 = env.get_state()
    env.step(np.ones(4))
    b = env.reset(11)
    assert_allclose(env.get_state(), s1, atol=0)
    assert_allclose(a.goals, b.goals, atol=0)
    assert env.episode is b


def test_step_rejects_bad_actions(env: TwinEnv) -> None:
    env.reset(0)
    with pytest.raises(ConfigError, match="4 finite numbers"):
        env.step(np.zeros(3))
    with pytest.raises(ConfigError, match="4 finite numbers"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))


def test_env_for_another_compatible_task() -> None:
    cfg = default_twin("push")
    env = TwinEnv(cfg, "pick_and_place")  # same one-object table
    assert env.task.name == "pick_and_place"
    with pytest.raises(ConfigError, match="task 'stack' needs exactly 2 object"):
        TwinEnv(cfg, "stack")


def test_no_hand_call_grasps_nothing() -> None:
    """Gripper hygiene at the plan level: a plan that asks to close on nothing and reopen (as a
    planner's stray samples do) records no hand call, so its trajectory makes none; the same
    close around a block is one grasp."""
    from franka_icem.cartesian_plan import CartesianPlan
    from franka_icem.ik.config import HandActionConfig
    from franka_icem.ik.plan_to_path import gripper_events

    env = TwinEnv(default_twin("stack"))
    ep = env.reset(0)

    def record(actions: list[np.ndarray]) -> CartesianPlan:
        tcp, width, applied = [env.tcp], [env.finger_width], []
        for a in actions:
            env.step(a)
            tcp.append(env.tcp)
            width.append(env.finger_width)
            applied.append(env.gripper_command)
        return CartesianPlan(tcp=np.array(tcp), gripper=np.array(applied), gripper_width=np.array(width),
                             actions=np.array(actions), dt=env.control_dt, task="stack", success=False)

    flicker = [np.array([0.0, 0.0, 0.0, -1.0])] * 8 + [np.array([0.0, 0.0, 0.0, 1.0])] * 8
    plan = record(flicker)
    assert np.all(plan.gripper == 1.0) and np.min(plan.gripper_width) > 0.079
    assert gripper_events(plan, HandActionConfig())[1] == []
    # around a block the close goes through: one grasp event
    env.reset(0)
    block = ep.object_start[0, :3]
    env.data.qpos[env.slide_qpos_idx] = block
    env.data.act[env.slide_act_idx] = block
    mujoco.mj_forward(env.model, env.data)
    plan = record([np.array([0.0, 0.0, 0.0, -1.0])] * 10)
    events = gripper_events(plan, HandActionConfig())[1]
    assert len(events) == 1 and events[0].close and events[0].action.kind == "grasp"


def test_the_housing_keeps_its_clearance_from_free_objects(env: TwinEnv) -> None:
    """Driven straight down onto a block with open fingers (as a careless grasp or a press on
    the tower would), the commanded velocity stops the hand housing 6 mm above it; the contact
    rule's 5 mm holds with a millimetre to spare."""
    from franka_icem.twin.contact_monitor import ContactMonitor

    ep = env.reset(0)
    d = env.data
    block = ep.object_start[0, :3]
    start = block + np.array([0.0, 0.0, 0.06])
    d.qpos[env.slide_qpos_idx] = start
    d.act[env.slide_act_idx] = start
    mujoco.mj_forward(env.model, d)
    mon = ContactMonitor(env.model, "stack", 2)
    for k in range(40):
        env.step(np.array([0.0, 0.0, -1.0, 1.0]), after_substep=lambda data, k=k: mon.update(data, k))
    rec = mon.record()
    assert 0.005 < rec.distance < 0.0075, rec.describe()
    # a held block is no obstacle of its own hand: the cap leaves it alone
    q = d.qpos.copy()
    q[env.finger_qpos_idx] = 0.02
    assert env.objects_held(q)[0]
    v = np.array([0.0, 0.0, -0.5])
    assert env.housing_brake(q, v)[2] == -0.5
    q[env.finger_qpos_idx] = 0.04  # open: the block is free, and the housing is at its clearance
    assert env.housing_brake(q, v)[2] > -0.1


def test_the_hand_sets_objects_down_and_does_not_drop_them(env: TwinEnv) -> None:
    """release_height: an open command is ignored while a held block hangs more than 10 mm above
    its support (table, another block, a board), and obeyed once it rests on it."""
    ep = env.reset(0)
    d = env.data
    q = d.qpos.copy()
    block = ep.object_start[0, :3].copy()
    q[env.finger_qpos_idx] = 0.024  # closed on the block
    c = d.ctrl.copy()
    c[env.gripper_ctrl_idx] = 0.0  # the hand's last command: closed
    open_ = np.array([0.0, 0.0, 0.0, 1.0])
    for lift, obeyed in ((0.0, True), (0.008, True), (0.03, False)):
        q[env.object_qpos_idx[0, :3]] = block + np.array([0.0, 0.0, lift])
        q[env.slide_qpos_idx] = block + np.array([0.0, 0.0, lift])
        assert env.objects_held(q)[0]
        assert env.held_objects_supported(q) == obeyed
        width = env.action_to_ctrl(q, d.qvel, c, open_)[env.gripper_ctrl_idx]
        assert width == (0.08 if obeyed else 0.0), lift
    # on top of the other block counts as supported
    other = ep.object_start[1, :3]
    q[env.object_qpos_idx[0, :3]] = other + np.array([0.0, 0.0, 0.052])
    q[env.slide_qpos_idx] = q[env.object_qpos_idx[0, :3]]
    assert env.held_objects_supported(q)


def _finger_slide_on_set_down(env: TwinEnv) -> tuple[float, float]:
    """Grasp block 0, lift it 12 cm, drive down at full action until it has long rested on the
    table: how far the fingers slid down the block [m], and the block's height error [m]."""
    ep = env.reset(0)
    d = env.data
    block = ep.object_start[0, :3].copy()
    d.qpos[env.slide_qpos_idx] = block
    d.act[env.slide_act_idx] = block
    mujoco.mj_forward(env.model, d)
    for a in [[0, 0, 0, -1.0]] * 8 + [[0, 0, 1.0, -1.0]] * 8:
        env.step(np.array(a))
    z_block = env.object_qpos_idx[0, 2]
    before = d.qpos[env.slide_qpos_idx[2]] - d.qpos[z_block]
    for _ in range(30):
        env.step(np.array([0.0, 0.0, -1.0, -1.0]))
    after = d.qpos[env.slide_qpos_idx[2]] - d.qpos[z_block]
    return float(before - after), float(d.qpos[z_block] - block[2])


def test_the_hand_does_not_press_a_held_block_into_its_support() -> None:
    """setdown_brake: a held block driven down at full action lands on the table and the fingers
    stay where they grasped it (without the brake they slide 4 mm down it, as the fingers did in
    the shelf2 plans whose housing then ended 4.86 mm above the released block)."""
    slide, height = _finger_slide_on_set_down(_variant(setdown_brake=True))
    assert abs(slide) < 0.001 and abs(height) < 0.001
    slide_off, height_off = _finger_slide_on_set_down(_variant(setdown_brake=False))
    assert slide_off > 0.003 and abs(height_off) < 0.001


def test_setdown_brake_caps_only_the_descent_of_a_held_object(env: TwinEnv) -> None:
    """The cap: v T + v^2 / (2 a) <= gap to the support under a held block (a board whose
    footprint it overlaps counts); nothing for a free block, an upward or sideways velocity."""
    ep = env.reset(0)
    q = env.data.qpos.copy()
    block = ep.object_start[0, :3].copy()
    gap = 0.02
    q[env.object_qpos_idx[0, :3]] = block + np.array([0.0, 0.0, gap])
    q[env.slide_qpos_idx] = q[env.object_qpos_idx[0, :3]]
    q[env.finger_qpos_idx] = 0.024  # closed on it
    v = np.array([0.3, -0.2, -0.6])
    capped = env.setdown_brake(q, v)
    a, lag = env.tcp_max_accel[2], env._stop_delay
    assert_allclose(capped[:2], v[:2], atol=0)
    assert_allclose(-capped[2] * lag + capped[2] ** 2 / (2 * a), gap, rtol=1e-9)
    assert_allclose(env.setdown_brake(q, np.array([0.0, 0.0, 0.4])), [0.0, 0.0, 0.4], atol=0)
    q_rest = q.copy()
    q_rest[env.object_qpos_idx[0, 2]] = block[2]
    assert env.setdown_brake(q_rest, v)[2] == 0.0  # resting: no push down at all
    q_free = q.copy()
    q_free[env.finger_qpos_idx] = 0.04  # open: the block is not held
    assert_allclose(env.setdown_brake(q_free, v), v, atol=0)
    # off for the pushing tasks' closed hand and when switched off
    assert not _variant("push").setdown_braked and not _variant(setdown_brake=False).setdown_braked
    shelf = TwinEnv(default_twin("shelf1"))
    ep = shelf.reset(0)
    board = shelf.cfg.shelf.layers[0]
    qs = shelf.data.qpos.copy()
    half = shelf._object_half[0]
    # the block's centre just beyond the board's edge, its footprint still over it
    x = board.center[0] + 0.5 * board.size[0] + 0.5 * half[0]
    centre = np.array([x, board.center[1], board.top_z + half[2] + 0.01])
    qs[shelf.object_qpos_idx[0, :3]] = centre
    qs[shelf.slide_qpos_idx] = centre
    qs[shelf.finger_qpos_idx] = 0.024
    down = shelf.setdown_brake(qs, np.array([0.0, 0.0, -0.6]))[2]
    a, lag = shelf.tcp_max_accel[2], shelf._stop_delay
    assert_allclose(-down * lag + down ** 2 / (2 * a), 0.01, rtol=1e-6)


def _turn_back_after_a_block(env: TwinEnv) -> np.ndarray:
    """Drive the open hand at full speed into the front of shelf1's lowest board for 1 s (its
    housing stops at the board's clearance copy), then ask for full speed away: how far [m] it
    has come back after each of the next 6 control steps."""
    env.reset(0)
    d = env.data
    start = np.array([0.455, 0.02, 0.06])
    d.qpos[env.slide_qpos_idx] = start
    d.act[env.slide_act_idx] = start
    d.qpos[env.object_qpos_idx[0, :3]] = [0.36, -0.25, 0.025]  # the block out of the way
    mujoco.mj_forward(env.model, d)
    for _ in range(25):
        env.step(np.array([0.0, 1.0, 0.0, 1.0]))
    blocked = env.tcp[1]
    back = []
    for _ in range(6):
        env.step(np.array([0.0, -1.0, 0.0, 1.0]))
        back.append(blocked - env.tcp[1])
    return np.array(back)


def test_a_blocked_hand_turns_back_at_once() -> None:
    """target_lead (anti-windup): a hand held against an obstacle keeps neither a target that ran
    on nor a command it could not follow, so it turns back within three steps of a reversed
    request; without it the target is 0.27 m ahead and the hand stands still."""
    back = _turn_back_after_a_block(_variant("shelf1"))
    assert back[1] < 1e-6 < back[2] and back[5] > 0.005, back  # the 3rd step moves it
    stuck = _turn_back_after_a_block(_variant("shelf1", target_lead=0.0))
    assert np.all(np.abs(stuck) < 1e-4), stuck


def test_anti_windup_leaves_free_motion_alone() -> None:
    """Random full actions with reversals in free space (the reach twin, up to the workspace
    bounds): the TCP path with anti-windup is the one without, exactly."""
    paths = []
    for lead in (0.003, 0.0):
        env = _variant("reach", target_lead=lead)
        rng = np.random.default_rng(3)
        env.reset(3)
        path = []
        for t in range(80):
            if t % 2 == 0:
                a = rng.uniform(-1, 1, 4) if t % 4 else rng.choice([-1.0, 1.0], size=4)
            env.step(a)
            path.append(env.tcp.copy())
        paths.append(np.array(path))
    assert_allclose(paths[0], paths[1], atol=0)


def _drive_into_x_bound(env: TwinEnv) -> tuple[np.ndarray, np.ndarray]:
    """Full +x action from the start for 40 steps: (TCP x per step, x acceleration per step)."""
    env.reset(0)
    xs = []
    for _ in range(40):
        env.step(np.array([1.0, 0.0, 0.0, 0.0]))
        xs.append(env.tcp[0])
    v = np.diff(np.array(xs)) / env.control_dt
    return np.array(xs), np.diff(v) / env.control_dt


def test_bound_brake_stops_at_the_workspace_bound_within_the_accel_bound() -> None:
    """bound_brake: driven at full speed into its x bound, the slide twin's TCP decelerates at no
    more than tcp_max_accel (the old rule: 5.2 m/s^2 against 2.0) and still ends within 1 mm of
    the bound, never past it. Off, it is the session-11 rule."""
    on = _variant("slide", bound_brake=True)
    off = _variant("slide", bound_brake=False)
    assert default_twin("slide").physics.bound_brake and not default_twin("stack").physics.bound_brake
    a_max = on.tcp_max_accel[0]
    x_on, acc_on = _drive_into_x_bound(on)
    x_off, acc_off = _drive_into_x_bound(off)
    bound = on.bounds_high[0]
    assert np.max(np.abs(acc_on)) <= 1.02 * a_max
    assert np.max(np.abs(acc_off)) > 2.0 * a_max  # the corner the FR3 export had to slow for
    assert np.max(x_on) <= bound + 1e-4 and x_on[-1] > bound - 1e-3
    assert np.max(x_on) > 0.62 and np.max(np.abs(np.diff(x_on[:10]) - np.diff(x_off[:10]))) < 1e-12


def test_perturb_states_moves_only_free_objects_a_little() -> None:
    """Robust planning's variations: objects away from the fingers move by at most two stds in xy
    and turn about z by at most two stds; an object at the fingers, the hand and the rest of the
    state stay as they are."""
    from franka_icem.tasks import get_task
    from franka_icem.twin.env import PERTURB_POSITION_STD, PERTURB_YAW_STD

    env = TwinEnv(default_twin("stack"), get_task("stack"))
    env.reset(0)
    # put the TCP on object 1, so it counts as at the fingers
    state = env.get_state()
    nq = env.model.nq
    qpos = state[1:1 + nq]
    qpos[env.slide_qpos_idx] = qpos[env.object_qpos_idx[1, :3]]
    state[1:1 + nq] = qpos
    out = env.perturb_states(np.repeat(state[None], 50, axis=0), np.random.default_rng(0))
    assert out.shape == (50, state.size)
    q = out[:, 1:1 + nq]
    shift = q[:, env.object_qpos_idx[0, :2]] - qpos[env.object_qpos_idx[0, :2]]
    assert np.all(np.abs(shift) <= 2 * PERTURB_POSITION_STD + 1e-12)
    assert np.std(shift) > 0.3 * PERTURB_POSITION_STD
    quat = q[:, env.object_qpos_idx[0, 3:]]
    assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    yaw = 2.0 * np.arctan2(quat[:, 3], quat[:, 0])  # the start quaternion is the identity
    assert np.all(np.abs(yaw) <= 2 * PERTURB_YAW_STD + 1e-12) and np.std(yaw) > 0.3 * PERTURB_YAW_STD
    assert_allclose(q[:, env.object_qpos_idx[0, 2]], qpos[env.object_qpos_idx[0, 2]], atol=0)  # height kept
    held = qpos[env.object_qpos_idx[1]]
    assert_allclose(q[:, env.object_qpos_idx[1]], np.repeat(held[None], 50, 0), atol=0)
    rest = np.ones(state.size, dtype=bool)
    rest[1 + env.object_qpos_idx[0]] = False
    assert_allclose(out[:, rest], np.repeat(state[None, rest], 50, axis=0), atol=0)
    with pytest.raises(ConfigError, match="states must have shape"):
        env.perturb_states(state, np.random.default_rng(0))


def test_decode_states_reads_qpos_and_qvel_out_of_state_vectors(env: TwinEnv) -> None:
    env.reset(1)
    env.step(np.array([0.5, -0.3, 0.2, 1.0]))
    batch = env.decode_states(np.repeat(env.get_state()[None], 3, axis=0))
    now = env.state()
    assert batch.tcp.shape == (3, 3)
    assert_allclose(batch.tcp, np.repeat(now.tcp[None], 3, axis=0), atol=0)
    assert_allclose(batch.objects_pos, np.repeat(now.objects_pos[None], 3, axis=0), atol=0)
    assert_allclose(batch.tcp_vel, np.repeat(now.tcp_vel[None], 3, axis=0), atol=0)
    with pytest.raises(ConfigError, match="states must have shape"):
        env.decode_states(env.get_state())
