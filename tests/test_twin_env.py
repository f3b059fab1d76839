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
    assert env.substeps == 20 and env.control_dt == pytest.approx(0.04)
    assert_allclose(env.action_low, -np.ones(4)) and assert_allclose(env.action_high, np.ones(4))
    assert env.nq == 3 + 2 + 7 * 2 and env.nv == 3 + 2 + 6 * 2 and env.nu == 4
    assert env.state_size == mujoco.mj_stateSize(env.model, STATE_SPEC)
    assert env.object_qpos_idx.shape == (2, 7) and env.object_dof_idx.shape == (2, 6)


def test_action_to_ctrl_fetch_convention(env: TwinEnv) -> None:
    env.reset(0)
    q, v, c0 = env.data.qpos.copy(), env.data.qvel.copy(), env.data.ctrl.copy()
    tcp = env.tcp

    def a2c(action: list[float], qpos: np.ndarray = q, ctrl: np.ndarray = c0) -> np.ndarray:
        return env.action_to_ctrl(qpos, v, ctrl, np.array(action))

    ctrl = a2c([1.0, -0.5, 0.2, 0.05])
    assert_allclose(ctrl[env.slide_ctrl_idx], tcp + 0.05 * np.array([1.0, -0.5, 0.2]), atol=1e-15)
    assert env.gripper_binary  # default: any a[3] > 0 opens fully, as the FR3 export does
    assert ctrl[env.gripper_ctrl_idx] == 0.08
    assert a2c([0, 0, 0, 1e-6])[env.gripper_ctrl_idx] == 0.08
    for a3 in (0.0, -0.3, -1.0):  # any a[3] <= 0 closes fully
        assert a2c([0, 0, 0, a3])[env.gripper_ctrl_idx] == 0.0
    assert a2c([0, 0, 0, 5.0])[env.gripper_ctrl_idx] == 0.08
    # proportional mode: 0.08 * clip(gain * a[3], 0, 1)
    cfg = default_twin("push")
    prop = TwinEnv(dataclasses.replace(cfg, physics=dataclasses.replace(
        cfg.physics, gripper_mode="proportional", gripper_gain=4.0)))
    prop.reset(0)
    d = prop.data
    width = prop.action_to_ctrl(d.qpos, d.qvel, d.ctrl, np.array([0, 0, 0, 0.05]))[prop.gripper_ctrl_idx]
    assert_allclose(width, 0.016, atol=1e-15)
    # targets are clipped to the workspace, actions to [-1, 1]
    q_edge = q.copy()
    q_edge[env.slide_qpos_idx] = env.bounds_high - 0.01
    c = a2c([3.0, 3.0, 3.0, 1.0], qpos=q_edge)
    assert_allclose(c[env.slide_ctrl_idx], env.bounds_high, atol=0)


def test_blocking_hand_holds_the_arm_while_the_fingers_move(env: TwinEnv) -> None:
    env.reset(0)
    assert env.gripper_blocking  # default in binary mode
    d = env.data
    up = np.array([0.0, 0.0, 1.0, 1.0])
    # the command changes (open -> close): a[:3] is ignored, the targets hold the current TCP
    close = np.array([0.0, 0.0, 1.0, -1.0])
    ctrl = env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, close)
    assert_allclose(ctrl[env.slide_ctrl_idx], env.tcp, atol=0)
    # the same command as before moves the arm
    assert_allclose(env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, up)[env.slide_ctrl_idx],
                    env.tcp + np.array([0, 0, 0.05]), atol=1e-15)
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
    assert np.linalg.norm(env.tcp[:2] - start[:2]) < 1e-3 and env.tcp[2] > start[2] + 0.01
    # opening blocks the same way: the rising arm coasts to rest (a few mm), not 3 x 29 mm
    before = env.tcp
    for _ in range(3):
        env.step(up)
    assert np.linalg.norm(env.tcp - before) < 5e-3
    # a moving arm comes to rest before the new command reaches the fingers
    for _ in range(4):
        env.step(np.array([0.0, 0.0, -1.0, 1.0]))
    assert np.linalg.norm(env.data.qvel[env.slide_dof_idx]) > 0.1
    width = env.finger_width
    ctrl = env.action_to_ctrl(d.qpos, d.qvel, d.ctrl, close)
    assert ctrl[env.gripper_ctrl_idx] == 0.08 and np.all(ctrl[env.slide_ctrl_idx] == env.tcp)
    env.step(close)
    assert env.finger_width == pytest.approx(width, abs=1e-3)  # not started yet
    for _ in range(3):
        env.step(close)
    assert env.finger_width < 0.02 and np.linalg.norm(env.data.qvel[env.slide_dof_idx]) < 0.01
    # switched off: the arm moves on the step the command changes
    cfg = default_twin("stack")
    free = TwinEnv(dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, gripper_blocking=False)))
    free.reset(0)
    assert not free.gripper_blocking
    z = free.tcp[2]
    free.step(close)
    assert free.tcp[2] > z + 0.01


def test_a_hand_call_runs_to_completion(env: TwinEnv) -> None:
    """A command issued while the fingers still move never reaches them (libfranka's hand
    calls block): close, then 'open' at once, closes fully and only then opens."""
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
            blocked += bool(np.all(one[env.slide_ctrl_idx] == q[i, j, env.slide_qpos_idx]))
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
