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
    q = env.data.qpos.copy()
    tcp = env.tcp
    ctrl = env.action_to_ctrl(q, np.array([1.0, -0.5, 0.2, 0.05]))
    assert_allclose(ctrl[env.slide_ctrl_idx], tcp + 0.05 * np.array([1.0, -0.5, 0.2]), atol=1e-15)
    assert env.gripper_binary  # default: any a[3] > 0 opens fully, as the FR3 export does
    assert ctrl[env.gripper_ctrl_idx] == 0.08
    assert env.action_to_ctrl(q, np.array([0, 0, 0, 1e-6]))[env.gripper_ctrl_idx] == 0.08
    for a3 in (0.0, -0.3, -1.0):  # any a[3] <= 0 closes fully
        assert env.action_to_ctrl(q, np.array([0, 0, 0, a3]))[env.gripper_ctrl_idx] == 0.0
    assert env.action_to_ctrl(q, np.array([0, 0, 0, 5.0]))[env.gripper_ctrl_idx] == 0.08
    # proportional mode: 0.08 * clip(gain * a[3], 0, 1)
    cfg = default_twin("push")
    prop = TwinEnv(dataclasses.replace(cfg, physics=dataclasses.replace(
        cfg.physics, gripper_mode="proportional", gripper_gain=4.0)))
    prop.reset(0)
    assert_allclose(prop.action_to_ctrl(prop.data.qpos, np.array([0, 0, 0, 0.05]))[prop.gripper_ctrl_idx],
                    0.016, atol=1e-15)
    # targets are clipped to the workspace, actions to [-1, 1]
    q_edge = q.copy()
    q_edge[env.slide_qpos_idx] = env.bounds_high - 0.01
    c = env.action_to_ctrl(q_edge, np.array([3.0, 3.0, 3.0, 0.0]))
    assert_allclose(c[env.slide_ctrl_idx], env.bounds_high, atol=0)


def test_action_to_ctrl_vectorised(env: TwinEnv) -> None:
    rng = np.random.default_rng(0)
    q = np.tile(env.data.qpos, (6, 5, 1))
    q[..., env.slide_qpos_idx] += rng.uniform(-0.05, 0.05, size=(6, 5, 3))
    a = rng.uniform(-1.2, 1.2, size=(6, 5, 4))
    batch = env.action_to_ctrl(q, a)
    assert batch.shape == (6, 5, env.nu)
    for i in range(6):
        for j in range(5):
            assert_allclose(batch[i, j], env.action_to_ctrl(q[i, j], a[i, j]), atol=0)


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
