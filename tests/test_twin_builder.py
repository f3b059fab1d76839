"""Scenes built from a twin description: they compile, step cleanly, share one environment."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from franka_icem.tasks import TASK_NAMES, get_task
from franka_icem.twin.builder import (
    CONTACT_HAND,
    CONTACT_OBJECT,
    CONTACT_STATIC,
    add_environment,
    build_fr3_scene_spec,
    build_twin_spec,
    compile_spec,
    place_episode,
)
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv
from franka_icem.twin.hand import HAND_TCP_OFFSET

TIMESTEPS = {"push": 0.001, "stack": 0.004, "stack3": 0.004, "shelf1": 0.004, "shelf2": 0.004}
"""[s] the shipped twins' physics steps where not 2 ms (scenes/<task>.toml)."""


def _no_warnings(data: mujoco.MjData) -> list[str]:
    return [mujoco.mjtWarning(i).name for i in range(len(data.warning)) if data.warning[i].number > 0]


@pytest.mark.parametrize("name", TASK_NAMES)
def test_twin_compiles_and_steps_without_warnings(name: str) -> None:
    env = TwinEnv(default_twin(name))
    rng = np.random.default_rng(0)
    env.reset(0)
    for _ in range(25):  # one second of random actions
        env.step(rng.uniform(-1.0, 1.0, size=4))
    assert _no_warnings(env.data) == []
    assert np.all(np.isfinite(env.data.qpos))
    # 25 Hz control; push steps at the FR3 replay's 1 ms, the pick-and-place tasks at 4 ms
    assert env.model.opt.timestep == TIMESTEPS.get(name, 0.002)
    assert env.model.opt.timestep * env.substeps == pytest.approx(0.04)
    assert env.model.nu == 4


def test_tcp_is_the_slide_position_and_points_down() -> None:
    env = TwinEnv(default_twin("stack"))
    env.reset(3)
    rng = np.random.default_rng(1)
    for _ in range(10):
        env.step(rng.uniform(-1.0, 1.0, size=4))
        mujoco.mj_forward(env.model, env.data)  # xpos is from before the last step's integration
        assert_allclose(env.data.site("tcp").xpos, env.tcp, atol=1e-12)
    # the hand frame is rotated so that its z axis (the approach) points down, as the FR3 at home
    assert_allclose(env.data.site("tcp").xmat.reshape(3, 3), np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    hand = env.data.body("fr3_hand")
    assert_allclose(hand.xpos, env.tcp + np.array([0.0, 0.0, HAND_TCP_OFFSET]), atol=1e-12)


def test_finger_width_is_the_gap_between_the_pads() -> None:
    cfg = default_twin("push")
    physics = dataclasses.replace(cfg.physics, gripper_mode="proportional")
    env = TwinEnv(dataclasses.replace(cfg, physics=physics))
    env.reset(0)
    for width_action, expected in ((1.0, 0.08), (0.5 / env.gripper_gain, 0.04)):
        for _ in range(10):
            env.step(np.array([0.0, 0.0, 0.0, width_action]))
        assert_allclose(env.finger_width, expected, atol=2e-4)
        assert np.max(np.abs(env.data.qvel[env.finger_dof_idx])) < 1e-3  # settled, no chatter
        m, d = env.model, env.data
        mujoco.mj_forward(m, d)
        pads = [d.geom(f"fr3_{side}finger_pad") for side in ("left", "right")]
        half_y = m.geom("fr3_leftfinger_pad").size[1]
        gap = abs(pads[0].xpos[1] - pads[1].xpos[1]) - 2 * half_y
        assert_allclose(gap, env.finger_width, atol=1e-9)


def test_contact_filtering_and_goal_markers() -> None:
    cfg = default_twin("shelf2")
    env = TwinEnv(cfg)
    m = env.model
    def bits(name: str) -> tuple[int, int]:
        g = m.geom(name)
        return int(g.contype[0]), int(g.conaffinity[0])
    assert bits("table") == CONTACT_STATIC and bits("shelf_layer1") == CONTACT_STATIC
    assert bits("shelf_layer1_post2") == CONTACT_STATIC
    assert bits("object0") == CONTACT_OBJECT and bits("object1") == CONTACT_OBJECT
    assert bits("fr3_leftfinger_pad") == CONTACT_HAND and bits("fr3_hand_collision0") == CONTACT_HAND
    for k in range(2):  # goal markers: mocap bodies that carry only a (never colliding) site
        body = m.body(f"goal{k}")
        assert body.mocapid[0] >= 0
        assert body.geomnum[0] == 0
        assert m.site(f"goal{k}").bodyid[0] == body.id
    # objects resting on the table touch only the table; closed fingers do not touch each other
    env.reset(0)
    for _ in range(5):
        env.step(np.array([0.0, 0.0, 0.0, -1.0]))
    pairs = {tuple(sorted((m.geom(c.geom1).name, m.geom(c.geom2).name)))
             for c in env.data.contact[: env.data.ncon]}
    assert pairs == {("object0", "table"), ("object1", "table")}


def test_goal_markers_move_and_are_saved_in_the_state() -> None:
    env = TwinEnv(default_twin("stack"))
    ep = env.reset(5)
    assert_allclose(env.data.mocap_pos, ep.goals, atol=0)
    state = env.get_state()
    env.set_goals(ep.goals + 0.1)
    env.set_state(state)
    assert_allclose(env.data.mocap_pos, ep.goals, atol=0)


def _environment_geoms(model: mujoco.MjModel) -> dict[str, tuple[np.ndarray, ...]]:
    """World-frame pose and size of every table, shelf and object geom, by name."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = {}
    for i in range(model.ngeom):
        name = model.geom(i).name
        if name == "table" or name.startswith(("shelf_", "object")):
            out[name] = (data.geom_xpos[i].copy(), data.geom_xmat[i].copy(), model.geom_size[i].copy(),
                         model.geom_friction[i].copy(), np.array([model.geom_contype[i],
                                                                  model.geom_conaffinity[i]]))
    return out


@pytest.mark.parametrize("name", ["stack3", "shelf2", "slide"])
def test_twin_uses_exactly_the_shared_environment(name: str) -> None:
    cfg = default_twin(name)
    bare = mujoco.MjSpec()
    add_environment(bare, cfg, n_goals=get_task(name).n_goals)
    twin = _environment_geoms(compile_spec(build_twin_spec(cfg)))
    env = _environment_geoms(compile_spec(bare))
    assert twin.keys() == env.keys() and len(twin) >= 1 + cfg.n_objects
    for key in twin:
        for a, b in zip(twin[key], env[key], strict=True):
            assert_allclose(a, b, atol=0)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_fr3_scene_has_identical_table_objects_and_shelf(name: str) -> None:
    cfg = default_twin(name)
    twin_model = compile_spec(build_twin_spec(cfg))
    fr3_model = compile_spec(build_fr3_scene_spec(cfg))
    twin = _environment_geoms(twin_model)
    fr3 = _environment_geoms(fr3_model)
    assert twin.keys() == fr3.keys()
    for key in twin:
        for a, b in zip(twin[key], fr3[key], strict=True):
            assert_allclose(a, b, atol=1e-12)
    # the same episode lands identically in both scenes, and the FR3 scene steps cleanly
    ep = get_task(name).sample_episode(np.random.default_rng(0), cfg, seed=0)
    data = mujoco.MjData(fr3_model)
    if fr3_model.nkey:
        mujoco.mj_resetDataKeyframe(fr3_model, data, fr3_model.key("home").id)
    place_episode(fr3_model, data, ep)
    mujoco.mj_forward(fr3_model, data)
    for i in range(ep.n_objects):
        assert_allclose(data.body(f"object{i}").xpos, ep.object_start[i, :3], atol=1e-12)
    for _ in range(500):
        mujoco.mj_step(fr3_model, data)
    assert _no_warnings(data) == []


def test_twin_hand_is_the_fr3_model_hand_with_twin_gains() -> None:
    from franka_icem.robot import hand_spec

    cfg = default_twin("push")
    twin = compile_spec(build_twin_spec(cfg))
    hand = hand_spec().compile()
    for name in ("fr3_hand_collision0", "fr3_leftfinger_pad", "fr3_rightfinger_collision0"):
        assert_allclose(twin.geom(name).size, hand.geom(name).size, atol=0)
    for name in ("fr3_finger_joint1", "fr3_finger_joint2"):
        assert twin.joint(name).range.tolist() == [0.0, 0.04]
        assert twin.dof_damping[twin.joint(name).dofadr[0]] == cfg.physics.finger_damping
    act = twin.actuator("fr3_gripper")
    assert act.ctrlrange.tolist() == [0.0, 0.08]
    assert act.gainprm[0] == cfg.physics.gripper_kp
    assert act.forcerange.tolist() == [-cfg.physics.gripper_force, cfg.physics.gripper_force]
    # the slides: integrated-velocity servos on a hand as heavy as the FR3 at its TCP
    ph = cfg.physics
    slide = twin.actuator("twin_z")
    dof = twin.joint("twin_z").dofadr[0]
    mass = twin.dof_armature[dof] + 0.7126
    assert_allclose(mass, ph.tcp_mass[2], atol=1e-3)
    assert_allclose(slide.gainprm[0], ph.tcp_mass[2] * ph.tcp_bandwidth**2)
    assert_allclose(slide.biasprm[2], -2 * ph.tcp_damping_ratio * ph.tcp_bandwidth * ph.tcp_mass[2])
    assert slide.dyntype == mujoco.mjtDyn.mjDYN_INTEGRATOR
    assert slide.ctrlrange.tolist() == [-ph.tcp_max_speed[2], ph.tcp_max_speed[2]]
    servo = dataclasses.replace(cfg, physics=dataclasses.replace(ph, tcp_limits=False))
    old = compile_spec(build_twin_spec(servo))
    proto = old.actuator("twin_z")
    assert proto.gainprm[0] == 2000.0 and proto.biasprm[2] == -100.0
    assert slide.forcerange.tolist() == [-ph.tcp_force[2], ph.tcp_force[2]]
    assert proto.forcerange.tolist() == [-60.0, 60.0]


def test_workspace_floor_keeps_the_fingers_clear_of_the_table() -> None:
    """At the lowest TCP height the twin allows, every hand geom stays farther above the table
    than the clearance the IK and the validator keep, so twin plans convert to the FR3."""
    from franka_icem.ik.config import IKConfig
    from franka_icem.validation.config import ValidationConfig

    clearance = max(IKConfig().collision_margin, ValidationConfig().obstacle_clearance)
    for task in ("push", "stack", "shelf1"):
        cfg = default_twin(task)
        env = TwinEnv(cfg)
        env.reset(0)
        m, d = env.model, env.data
        d.qpos[env.slide_qpos_idx[2]] = cfg.gripper.bounds_low[2]
        mujoco.mj_forward(m, d)
        lowest = np.inf
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if not (name.startswith("fr3_") and m.geom_contype[g]):
                continue
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            pts = d.geom_xpos[g] + (corners * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T
            lowest = min(lowest, float(pts[:, 2].min()))
        assert np.isfinite(lowest)
        assert lowest - cfg.table.top_z >= clearance + 0.004, (task, lowest)


def test_shelf_clearance_copies_stop_the_hand_but_not_the_objects() -> None:
    """Each shelf box has a grown, invisible copy that collides with the hand only: the planned
    hand keeps the clearance the FR3's IK keeps, while objects still rest on the real board."""
    from franka_icem.ik.config import IKConfig
    from franka_icem.twin.builder import CLEARANCE_PREFIX, CONTACT_HAND_ONLY

    cfg = default_twin("shelf1")
    model = compile_spec(build_twin_spec(cfg))
    assert cfg.physics.hand_clearance > IKConfig().collision_margin
    boards = [model.geom(i) for i in range(model.ngeom) if model.geom(i).name.startswith("shelf_")]
    assert boards
    for board in boards:
        ghost = model.geom(CLEARANCE_PREFIX + board.name)
        assert_allclose(ghost.size, board.size + cfg.physics.hand_clearance, atol=1e-12)
        assert_allclose(ghost.pos, board.pos, atol=1e-12)
        assert (int(ghost.contype[0]), int(ghost.conaffinity[0])) == CONTACT_HAND_ONLY
        assert ghost.rgba[3] == 0.0
    ct, ca = CONTACT_HAND_ONLY

    def collide(a: tuple[int, int], b: tuple[int, int]) -> bool:
        return bool((a[0] & b[1]) or (b[0] & a[1]))

    assert collide(CONTACT_HAND, (ct, ca))
    assert not collide(CONTACT_OBJECT, (ct, ca))
    assert not collide(CONTACT_STATIC, (ct, ca))
    # the FR3 scene has none (the real shelf is the real shelf), nor has a twin with it off
    fr3 = compile_spec(build_fr3_scene_spec(cfg))
    assert not [i for i in range(fr3.ngeom) if fr3.geom(i).name.startswith(CLEARANCE_PREFIX)]
    off = dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, hand_clearance=0.0))
    bare = compile_spec(build_twin_spec(off))
    assert not [i for i in range(bare.ngeom) if bare.geom(i).name.startswith(CLEARANCE_PREFIX)]


def test_the_hand_stops_short_of_a_shelf_board_by_the_clearance() -> None:
    """Driving the fingers sideways into a board's edge leaves them ``hand_clearance`` away."""
    cfg = default_twin("shelf1")
    env = TwinEnv(cfg, "shelf1")
    env.reset(0)
    m, d = env.model, env.data
    board = m.geom("shelf_layer2")
    top = float(board.pos[2] + board.size[2])
    y_edge = float(board.pos[1] - board.size[1])
    # TCP 5 mm below the board's top at its x, moving +y towards its near edge
    x = float(board.pos[0])
    d.qpos[env.slide_qpos_idx] = [x, y_edge - 0.12, top - 0.005]
    d.act[env.slide_act_idx] = d.qpos[env.slide_qpos_idx]  # the servo's target goes along
    mujoco.mj_forward(m, d)
    for _ in range(40):
        env.step(np.array([0.0, 1.0, 0.0, 1.0]))
    gap = np.inf
    fromto = np.zeros(6)
    for g in range(m.ngeom):
        name = m.geom(g).name
        if name.startswith("fr3_") and m.geom_contype[g]:
            gap = min(gap, mujoco.mj_geomDistance(m, d, g, board.id, 0.05, fromto))
    assert cfg.physics.hand_clearance - 0.002 < gap < cfg.physics.hand_clearance + 0.002, gap
