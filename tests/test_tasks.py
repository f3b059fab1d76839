"""Task suite: registry, seeded sampling and its rules, rewards (the paper's formula), success."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from franka_icem.errors import ConfigError
from franka_icem.tasks import (
    TASK_NAMES,
    Episode,
    RedesignedRewardConfig,
    StateBatch,
    get_task,
    redesigned_reward,
    redesigned_reward_terms,
)
from franka_icem.twin.config import default_twin

RNG_SEEDS = range(150)


def states(
    tcp: np.ndarray,
    objects: np.ndarray,
    width: float | np.ndarray = 0.08,
    linvel: np.ndarray | None = None,
) -> StateBatch:
    """A StateBatch from positions; leading shape from ``tcp`` (..., 3)."""
    tcp = np.asarray(tcp, dtype=float)
    objects = np.asarray(objects, dtype=float)
    lead = tcp.shape[:-1]
    n = objects.shape[-2]
    objects = np.broadcast_to(objects, (*lead, n, 3))
    quat = np.zeros((*lead, n, 4))
    quat[..., 0] = 1.0
    return StateBatch(
        tcp=tcp,
        finger_width=np.broadcast_to(np.asarray(width, dtype=float), lead).copy(),
        objects_pos=objects,
        objects_quat=quat,
        objects_linvel=np.zeros((*lead, n, 3)) if linvel is None else np.broadcast_to(linvel, (*lead, n, 3)),
        tcp_vel=np.zeros((*lead, 3)),
    )


def episode(goals: np.ndarray, n_obj: int, task: str = "stack") -> Episode:
    size = np.full((n_obj, 3), 0.05)
    start = np.zeros((n_obj, 7))
    start[:, 3] = 1.0
    return Episode(task=task, seed=None, gripper_start=np.array([0.5, 0.0, 0.15]),
                   gripper_start_width=0.08, object_start=start, object_size=size, goals=goals)


# --- registry --------------------------------------------------------------------------------


def test_registry_names_and_unknown_task() -> None:
    assert TASK_NAMES == ("reach", "push", "slide", "pick_and_place", "stack", "stack3", "shelf1",
                          "shelf2")
    for name in TASK_NAMES:
        task = get_task(name)
        assert task.name == name and task.description and task.default_episode_length > 0
        assert task.reward_kinds[0] == "dense" and "sparse" in task.reward_kinds
    for name in ("stack", "stack3", "shelf1", "shelf2"):
        assert {"redesigned", "redesigned_smooth"} <= set(get_task(name).reward_kinds)
    with pytest.raises(ConfigError, match="unknown task 'nope'; valid: reach, push, slide"):
        get_task("nope")


def test_unknown_reward_kind_lists_kinds() -> None:
    task = get_task("push")
    cfg = default_twin("push")
    ep = task.sample_episode(np.random.default_rng(0), cfg)
    s = states(np.zeros(3), ep.object_start[:, :3])
    with pytest.raises(ConfigError, match="valid kinds: dense, sparse, shaped"):
        task.reward(s, ep, "redesigned")


# --- sampling --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", TASK_NAMES)
def test_same_seed_same_episode(name: str) -> None:
    cfg = default_twin(name)
    task = get_task(name)
    a = task.sample_episode(np.random.default_rng(7), cfg, seed=7)
    b = task.sample_episode(np.random.default_rng(7), cfg, seed=7)
    c = task.sample_episode(np.random.default_rng(8), cfg, seed=8)
    assert_allclose(a.object_start, b.object_start, atol=0)
    assert_allclose(a.goals, b.goals, atol=0)
    assert a.layers == b.layers
    assert not np.array_equal(a.goals, c.goals)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_sampling_rules_hold(name: str) -> None:
    cfg = default_twin(name)
    task = get_task(name)
    s = cfg.sampling
    grip = np.array(cfg.gripper.start[:2])
    in_air = 0
    for seed in RNG_SEEDS:
        ep = task.sample_episode(np.random.default_rng(seed), cfg, seed=seed)
        assert ep.goals.shape == (task.n_goals, 3)
        xy = ep.object_start[:, :2]
        for i, obj in enumerate(cfg.objects):
            assert obj.start_low is not None and obj.start_high is not None
            assert np.all(xy[i] >= obj.start_low) and np.all(xy[i] <= obj.start_high)
            assert_allclose(ep.object_start[i, 2], cfg.table.top_z + obj.half_height, atol=1e-12)
            assert np.linalg.norm(xy[i] - grip) >= s.min_gripper_distance
            for j in range(i):
                need = max(s.min_object_distance,
                           obj.footprint_radius + cfg.objects[j].footprint_radius)
                assert np.linalg.norm(xy[i] - xy[j]) >= need
                assert not np.all(np.abs(xy[i] - xy[j]) < s.object_keepout)  # no neighbour under the hand
            if cfg.shelf is not None:
                for layer in cfg.shelf.layers:
                    assert not layer.contains_xy(xy[i], margin=-obj.footprint_radius)
        if name == "reach":
            g = ep.goals[0]
            assert np.linalg.norm(g - ep.gripper_start) >= s.min_goal_distance
            assert np.all(g >= cfg.gripper.bounds_low) and np.all(g <= cfg.gripper.bounds_high)
        elif name.startswith("shelf"):
            assert len(ep.layers) == task.n_objects and len(set(ep.layers)) == task.n_objects
            assert cfg.shelf is not None
            tops = [cfg.shelf.layers[k].top_z for k in ep.layers]
            assert tops == sorted(tops)  # object 0 on the lowest chosen layer
            for i, k in enumerate(ep.layers):
                layer = cfg.shelf.layers[k]
                assert layer.contains_xy(ep.goals[i, :2], margin=cfg.objects[i].footprint_radius)
                assert_allclose(ep.goals[i, 2], layer.top_z + cfg.objects[i].half_height, atol=1e-12)
        else:
            assert cfg.goals is not None
            g0 = ep.goals[0]
            assert np.all(g0[:2] >= cfg.goals.low) and np.all(g0[:2] <= cfg.goals.high)
            for i in range(cfg.n_objects):
                assert np.linalg.norm(xy[i] - g0[:2]) >= s.min_goal_distance
                assert not np.all(np.abs(xy[i] - g0[:2]) < s.goal_keepout)
            rest = cfg.table.top_z + cfg.objects[0].half_height
            in_air += int(g0[2] > rest + 1e-9)
            if name.startswith("stack"):
                assert_allclose(ep.goals[:, :2], np.broadcast_to(g0[:2], ep.goals[:, :2].shape), atol=0)
                assert_allclose(np.diff(ep.goals[:, 2]), 0.05, atol=1e-12)  # 5 cm blocks
                assert_allclose(g0[2], rest, atol=1e-12)
    if name == "pick_and_place":
        assert 0.35 < in_air / len(RNG_SEEDS) < 0.65  # half of the goals in the air
    elif name != "reach":
        assert in_air == 0 or name.startswith("shelf")


def test_the_multi_block_scenes_keep_a_neighbour_from_under_the_grasping_hand() -> None:
    """object_keepout: with the scenes' (0.07, 0.14), no block starts under the hand housing's or
    a finger's footprint while the hand grasps another (stack3 seed 2 had block 2 76 mm beside
    block 0 in y, and the finger brake stopped the scripted grasp on block 2's top)."""
    for name in ("stack", "stack3", "shelf2"):
        assert default_twin(name).sampling.object_keepout == (0.07, 0.14), name
    assert default_twin("pick_and_place").sampling.object_keepout == (0.0, 0.0)


def test_impossible_separation_raises() -> None:
    from dataclasses import replace

    cfg = default_twin("stack")
    tight = replace(cfg, sampling=replace(cfg.sampling, min_object_distance=0.5, max_tries=50))
    with pytest.raises(ConfigError, match="cannot place 2 object"):
        get_task("stack").sample_episode(np.random.default_rng(0), tight)


def test_episode_validates_shapes() -> None:
    with pytest.raises(ConfigError, match="gripper_start must have shape"):
        Episode(task="push", seed=0, gripper_start=np.zeros(2), gripper_start_width=0.08,
                object_start=np.zeros((1, 7)), object_size=np.ones((1, 3)), goals=np.zeros((1, 3)))
    with pytest.raises(ConfigError, match="NaN"):
        Episode(task="push", seed=0, gripper_start=np.zeros(3), gripper_start_width=0.08,
                object_start=np.zeros((1, 7)), object_size=np.ones((1, 3)),
                goals=np.array([[np.nan, 0, 0]]))


# --- redesigned reward -----------------------------------------------------------------------


def paper_reward(p0: np.ndarray, p1: np.ndarray, g0: np.ndarray, g1: np.ndarray, grip: np.ndarray,
                 eps: float) -> float:
    """The paper's formula, written out term by term for one state."""
    d0 = np.linalg.norm(p0 - g0)
    d1 = np.linalg.norm(p1 - g1)
    near = 1.0 if d0 < eps else 0.0
    r_base = -d0 + near * (-d1)
    active = p1 if near else p0
    r_gripper = -np.linalg.norm(grip - active)
    r_lift = near * (-0.5 * abs(p1[2] - g1[2]) + 0.8 * max(p1[2] - p0[2], 0.0))
    return float(r_base + r_lift + r_gripper)


HAND_MADE = [
    # (object 0, object 1, gripper): far from the goal; near the goal; block 1 held above block 0
    ([0.45, 0.10, 0.025], [0.60, -0.10, 0.025], [0.50, 0.0, 0.15]),
    ([0.51, 0.01, 0.025], [0.60, -0.10, 0.025], [0.60, -0.10, 0.03]),
    ([0.50, 0.00, 0.025], [0.52, 0.01, 0.16], [0.52, 0.01, 0.16]),
    ([0.50, 0.00, 0.025], [0.50, 0.00, 0.075], [0.45, 0.0, 0.30]),
    ([0.53, 0.03, 0.025], [0.50, 0.00, 0.075], [0.50, 0.0, 0.08]),  # d0 = 0.042: near
    ([0.54, 0.03, 0.025], [0.50, 0.00, 0.075], [0.50, 0.0, 0.08]),  # d0 = 0.050: not near
]
GOALS = np.array([[0.50, 0.00, 0.025], [0.50, 0.00, 0.075]])


@pytest.mark.parametrize("eps", [0.05, 0.02])
def test_redesigned_reward_matches_paper_formula(eps: float) -> None:
    cfg = RedesignedRewardConfig(near_threshold=eps)
    for p0, p1, grip in HAND_MADE:
        objs = np.array([p0, p1])
        got = redesigned_reward(objs, np.array(grip), GOALS, cfg)
        want = paper_reward(objs[0], objs[1], GOALS[0], GOALS[1], np.array(grip), eps)
        assert_allclose(got, want, atol=1e-12)


def test_redesigned_reward_batched_and_via_task() -> None:
    objs = np.array([[p0, p1] for p0, p1, _ in HAND_MADE])  # (6, 2, 3)
    grips = np.array([g for _, _, g in HAND_MADE])
    want = np.array([paper_reward(o[0], o[1], GOALS[0], GOALS[1], g, 0.05) for o, g in zip(objs, grips,
                                                                                          strict=True)])
    # as an (n, h) population: 2 x 3
    got = redesigned_reward(objs.reshape(2, 3, 2, 3), grips.reshape(2, 3, 3), GOALS)
    assert got.shape == (2, 3)
    assert_allclose(got.reshape(-1), want, atol=1e-12)
    task = get_task("stack")
    via_task = task.reward(states(grips.reshape(2, 3, 3), objs.reshape(2, 3, 2, 3)), episode(GOALS, 2),
                           "redesigned")
    assert_allclose(via_task.reshape(-1), want, atol=1e-12)


def test_redesigned_terms_and_fixed_active_object() -> None:
    p0, p1, grip = HAND_MADE[1]  # object 0 near its goal: object 1 active
    objs, grip = np.array([p0, p1]), np.array(grip)
    terms = redesigned_reward_terms(objs, grip, GOALS)
    assert_allclose(terms.gates, [1.0, 1.0])
    assert_allclose(terms.active_weights, [0.0, 1.0])
    assert_allclose(terms.gripper, -np.linalg.norm(grip - objs[1]), atol=1e-12)
    fixed = redesigned_reward_terms(objs, grip, GOALS, RedesignedRewardConfig(active=0))
    assert_allclose(fixed.gripper, -np.linalg.norm(grip - objs[0]), atol=1e-12)
    assert_allclose(fixed.base, terms.base, atol=0)
    with pytest.raises(ConfigError, match="active object 2 does not exist"):
        redesigned_reward_terms(objs, grip, GOALS, RedesignedRewardConfig(active=2))
    with pytest.raises(ConfigError, match="near_threshold must be > 0"):
        RedesignedRewardConfig(near_threshold=0.0)


def test_redesigned_chain_for_three_blocks() -> None:
    goals = np.array([[0.5, 0.0, 0.025], [0.5, 0.0, 0.075], [0.5, 0.0, 0.125]])
    objs = np.array([[0.5, 0.0, 0.025], [0.51, 0.0, 0.075], [0.4, 0.1, 0.025]])  # 0 and 1 near
    grip = np.array([0.4, 0.1, 0.05])
    t = redesigned_reward_terms(objs, grip, goals)
    d = np.linalg.norm(objs - goals, axis=-1)
    assert_allclose(t.gates, [1, 1, 1])
    assert_allclose(t.base, -d.sum(), atol=1e-12)
    lift = (-0.5 * abs(objs[1, 2] - goals[1, 2]) + 0.8 * max(objs[1, 2] - objs[0, 2], 0)
            - 0.5 * abs(objs[2, 2] - goals[2, 2]) + 0.8 * max(objs[2, 2] - objs[1, 2], 0))
    assert_allclose(t.lift, lift, atol=1e-12)
    assert_allclose(t.active_weights, [0, 0, 1])
    objs[1] = [0.6, 0.1, 0.025]  # block 1 no longer near: block 2's terms switch off
    t = redesigned_reward_terms(objs, grip, goals)
    assert_allclose(t.gates, [1, 1, 0])
    assert_allclose(t.active_weights, [0, 1, 0])


def test_exact_reward_has_a_cliff_the_smooth_variant_does_not() -> None:
    # object 0 moves across the near threshold along x; object 1 far away
    xs = np.linspace(0.44, 0.56, 241)
    objs = np.zeros((xs.size, 2, 3))
    objs[:, 0] = np.stack([xs, np.zeros_like(xs), np.full_like(xs, 0.025)], axis=-1)
    objs[:, 1] = [0.35, -0.12, 0.025]
    grip = objs[:, 0] + np.array([0.0, 0.0, 0.01])  # holding object 0
    exact = redesigned_reward(objs, grip, GOALS)
    smooth = redesigned_reward(objs, grip, GOALS, RedesignedRewardConfig(smooth=True))
    assert np.max(np.abs(np.diff(exact))) > 0.1  # the cliff at d0 = 0.05
    assert np.max(np.abs(np.diff(smooth))) < 0.03
    # the smooth variant rewards reaching the near zone instead of punishing it
    assert smooth[np.argmin(np.abs(xs - 0.5))] > smooth[0]
    assert exact[np.argmin(np.abs(xs - 0.5))] < exact[0]


# --- dense rewards and success ----------------------------------------------------------------


@pytest.mark.parametrize("name", ["push", "slide", "pick_and_place", "stack", "stack3", "shelf1",
                                  "shelf2"])
def test_dense_reward_improves_as_object_nears_goal(name: str) -> None:
    cfg = default_twin(name)
    task = get_task(name)
    ep = task.sample_episode(np.random.default_rng(3), cfg)
    alphas = np.linspace(0.0, 1.0, 11)
    start = ep.object_start[:, :3]
    for i in range(task.n_objects):  # one object at a time along its line to the goal
        objs = np.repeat(start[None], alphas.size, axis=0)
        objs[:, i] = start[i] + alphas[:, None] * (ep.goals[i] - start[i])
        tcp = objs[:, i] + np.array([0.0, 0.0, 0.01])
        for kind in ("dense", "shaped"):
            if kind not in task.reward_kinds:
                continue
            r = task.reward(states(tcp, objs), ep, kind)
            assert r.shape == (alphas.size,)
            assert np.all(np.diff(r) > 0), (kind, i, r)


def test_reach_reward_and_success() -> None:
    task = get_task("reach")
    ep = task.sample_episode(np.random.default_rng(0), default_twin("reach"))
    g = ep.goals[0]
    tcp = g + np.array([[0.0, 0.0, 0.049], [0.0, 0.051, 0.0], [0.0, 0.0, 0.0]])
    s = states(tcp, np.zeros((0, 3)))
    assert_allclose(task.reward(s, ep), [-0.049, -0.051, 0.0], atol=1e-12)
    assert task.success(s, ep).tolist() == [True, False, True]
    assert_allclose(task.reward(s, ep, "sparse"), [0.0, -1.0, 0.0])


def test_single_object_success_threshold() -> None:
    task = get_task("pick_and_place")
    goals = np.array([[0.5, 0.0, 0.2]])
    ep = episode(goals, 1, "pick_and_place")
    objs = np.array([[[0.5, 0.0, 0.249]], [[0.5, 0.0, 0.251]]])
    s = states(np.array([[0.5, 0, 0.25], [0.5, 0, 0.25]]), objs, width=0.05,
               linvel=np.array([[0.3, 0.0, 0.0]]))
    assert task.success(s, ep).tolist() == [True, False]  # held and moving still counts (Fetch)


def test_stack_success_needs_rest_and_release() -> None:
    task = get_task("stack")
    ep = episode(GOALS, 2)
    tower = GOALS + np.array([0.003, -0.002, 0.0])
    far_tcp = np.array([0.5, 0.0, 0.3])
    near_tcp = GOALS[1] + np.array([0.0, 0.0, 0.005])
    assert task.success(states(far_tcp, tower, width=0.0), ep)  # closed but far: released
    assert task.success(states(near_tcp, tower, width=0.08), ep)  # open at the block: released
    assert not task.success(states(near_tcp, tower, width=0.05), ep)  # still holding block 1
    moving = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    assert not task.success(states(far_tcp, tower, linvel=moving), ep)
    off = tower.copy()
    off[1] = [0.56, 0.0, 0.025]  # block 1 beside the tower on the table
    assert not task.success(states(far_tcp, off), ep)


def test_rewards_work_over_arbitrary_leading_dims() -> None:
    cfg = default_twin("stack")
    task = get_task("stack")
    ep = task.sample_episode(np.random.default_rng(1), cfg)
    rng = np.random.default_rng(0)
    tcp = rng.uniform(0.0, 0.5, size=(4, 5, 3))
    objs = rng.uniform(0.0, 0.5, size=(4, 5, 2, 3))
    s = states(tcp, objs)
    for kind in task.reward_kinds:
        r = task.reward(s, ep, kind)
        assert r.shape == (4, 5)
        flat = task.reward(states(tcp.reshape(20, 3), objs.reshape(20, 2, 3)), ep, kind)
        assert_allclose(r.reshape(-1), flat, atol=0)
    assert task.success(s, ep).shape == (4, 5)


def test_flat_reward_charges_a_block_that_leaves_the_table() -> None:
    """push's ``flat`` reward: ``shaped`` on a block at rest; a block lifted 12 mm (10 mm beyond
    the slack) costs 20 /m * 0.01 m = 0.2 more; a tipping block (3 rad/s about x) 0.3 * 2 = 0.6."""
    import dataclasses

    task = get_task("push")
    goal = np.array([[0.6, 0.0, 0.025]])
    ep = episode(goal, 1, task="push")
    ep = dataclasses.replace(ep, object_start=np.array([[0.5, 0.0, 0.025, 1.0, 0.0, 0.0, 0.0]]))
    flat = states([0.45, 0.0, 0.03], [[0.5, 0.0, 0.025]])
    lifted = states([0.45, 0.0, 0.03], [[0.5, 0.0, 0.037]])
    assert task.reward(flat, ep, "flat") == pytest.approx(task.reward(flat, ep, "shaped"))
    drop = float(task.reward(lifted, ep, "shaped") - task.reward(lifted, ep, "flat"))
    assert drop == pytest.approx(0.2, abs=1e-9)
    tipping = dataclasses.replace(flat, objects_angvel=np.array([[3.0, 0.0, 0.0]]))
    spinning = dataclasses.replace(flat, objects_angvel=np.array([[0.0, 0.0, 3.0]]))  # a yaw turn is fine
    assert float(task.reward(flat, ep, "flat") - task.reward(tipping, ep, "flat")) == pytest.approx(0.6)
    assert task.reward(spinning, ep, "flat") == pytest.approx(task.reward(flat, ep, "flat"))
