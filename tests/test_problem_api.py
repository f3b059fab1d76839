"""The generic planning API on a user's own model (issue 20): mocap-driven actions, the per-step
hook, site and body positions inside the batch, per-episode data, a replaceable rollout and the
MPC history. The model is examples/mocap_reach.py's, used through the public API alone."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from franka_icem.errors import ConfigError, PlanningError
from franka_icem.planners import (
    ICEM,
    BatchRollout,
    PlannerConfig,
    ProblemSystem,
    RolloutProblem,
    RolloutStates,
    SimView,
    run_mpc,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mocap_reach.py"


def _example():
    spec = importlib.util.spec_from_file_location("mocap_reach_example", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


ex = _example()
GOAL = ex.Goal(np.array([0.15, -0.1, 0.25]))
CONFIG = PlannerConfig(samples=30, elites=6, horizon=10, threads=1)


def _start_state(problem: RolloutProblem) -> np.ndarray:
    data = mujoco.MjData(problem.model)
    mujoco.mj_forward(problem.model, data)
    state = np.empty(problem.state_size)
    mujoco.mj_getState(problem.model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return state


def test_example_plans_a_mocap_hand_to_a_site_goal() -> None:
    result = ex.main(max_steps=40)
    assert result.success
    assert result.step_distances[-1] < ex.THRESHOLD
    assert result.steps == result.first_success_step  # stopped at the first success


def test_site_and_body_positions_match_mj_forward() -> None:
    problem = ex.make_problem(GOAL)
    seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def apply_action(sim: SimView, action: np.ndarray) -> None:
        seen.append((np.array(sim.qpos), np.array(sim.site_pos("tip")), np.array(sim.body_quat("hand"))))
        ex.apply_action(sim, action)

    probe = RolloutProblem(problem.model, None, None, problem.action_low, problem.action_high,
                           apply_action=apply_action, after_step=ex.after_step,
                           state_reward=ex.reward, sites=("tip",), bodies=("hand",), episode=GOAL)
    rollout = BatchRollout(probe, 6, threads=1)
    actions = np.random.default_rng(0).uniform(-1, 1, (6, 4, 3))
    res = rollout.evaluate(_start_state(probe), actions)
    model, data = probe.model, mujoco.MjData(probe.model)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")

    def fk(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        return data.site_xpos[tip].copy(), data.xquat[hand].copy()

    assert len(seen) == 4
    for qpos, site, quat in seen:  # what the callbacks see: positions at the step's start state
        for i in range(6):
            want_site, want_quat = fk(qpos[i])
            np.testing.assert_allclose(site[i], want_site, atol=1e-12)
            np.testing.assert_allclose(quat[i], want_quat, atol=1e-12)
    for i in range(6):  # what the reward sees: positions after each step
        for t in range(4):
            np.testing.assert_allclose(res.site_pos["tip"][i, t], fk(res.qpos[i, t])[0], atol=1e-12)
    np.testing.assert_allclose(res.rewards, ex.reward(RolloutStates(
        res.qpos, res.qvel, actions, res.site_pos, res.body_pos, GOAL)), atol=0)


def test_mocap_targets_are_per_simulation() -> None:
    problem = ex.make_problem(GOAL)
    rollout = BatchRollout(problem, 3, threads=1)
    actions = np.zeros((3, 5, 3))
    actions[0, :, 0] = 1.0
    actions[1, :, 1] = -1.0
    res = rollout.evaluate(_start_state(problem), actions)
    moved = res.site_pos["tip"][:, -1] - res.site_pos["tip"][2, -1]
    assert moved[0, 0] > 0.1 and abs(moved[0, 1]) < 0.01
    assert moved[1, 1] < -0.1 and abs(moved[1, 0]) < 0.01


def test_after_step_hook_runs_every_control_step_and_its_writes_are_recorded() -> None:
    calls: list[int] = []

    def hook(sim: SimView) -> None:
        calls.append(sim.n)
        sim.qpos[:, 7] = 0.0125

    problem = RolloutProblem(ex.make_problem(GOAL).model, None, None, -np.ones(3), np.ones(3),
                             apply_action=ex.apply_action, after_step=hook, state_reward=ex.reward,
                             sites=("tip",), bodies=("hand",), episode=GOAL)
    res = BatchRollout(problem, 4, threads=1).evaluate(_start_state(problem), np.zeros((4, 7, 3)))
    assert calls == [4] * 7
    np.testing.assert_array_equal(res.qpos[..., 7], 0.0125)


def test_episode_data_is_part_of_the_problem_and_reset_swaps_it() -> None:
    problem = ex.make_problem(GOAL)
    planner = ICEM(problem, CONFIG, seed=0)
    state = _start_state(problem)
    near = planner.rollout.evaluate(state, np.zeros((2, 3, 3))).returns
    far_goal = ex.Goal(np.array([0.5, 0.5, 0.5]))
    planner.reset(episode=far_goal)
    assert planner.problem.episode is far_goal and planner.rollout.problem.episode is far_goal
    far = planner.rollout.evaluate(state, np.zeros((2, 3, 3))).returns
    assert np.all(far < near - 1.0)
    assert problem.episode is GOAL  # the original problem is untouched (frozen)


def test_mpc_result_records_history_and_stop_on_success_is_an_option() -> None:
    problem = ex.make_problem(GOAL)
    stopped = run_mpc(ProblemSystem(problem, success=ex.success, distance=ex.distance),
                      ICEM(problem, CONFIG, seed=1), 40)
    assert stopped.success and stopped.first_success_step == stopped.steps
    full = run_mpc(ProblemSystem(problem, success=ex.success, distance=ex.distance),
                   ICEM(problem, CONFIG, seed=1), 30, stop_on_success=False)
    assert full.steps == 30
    for res in (stopped, full):
        assert res.step_rewards.shape == res.step_success.shape == res.step_distances.shape == (res.steps,)
        np.testing.assert_array_equal(res.step_success, res.step_distances < ex.THRESHOLD)
        # the reward of the executed step is the problem's own: minus the distance after it
        np.testing.assert_allclose(
            res.step_rewards, -res.step_distances - 0.01 * np.square(res.actions).sum(axis=1), atol=1e-12)
    # the same seed plans the same steps up to the first success
    np.testing.assert_array_equal(full.actions[: stopped.steps], stopped.actions)
    assert full.first_success_step == stopped.first_success_step


def test_a_custom_rollout_is_used_and_one_too_small_is_refused() -> None:
    problem = ex.make_problem(GOAL)

    class Counting(BatchRollout):
        calls = 0

        def evaluate(self, *args, **kwargs):  # type: ignore[no-untyped-def]
            Counting.calls += 1
            return super().evaluate(*args, **kwargs)

    rollout = Counting(problem, CONFIG.max_population(), threads=1)
    planner = ICEM(problem, CONFIG, seed=0, rollout=rollout)
    planner.plan(_start_state(problem))
    assert planner.rollout is rollout and Counting.calls == CONFIG.iterations
    with pytest.raises(ConfigError, match="needs"):
        ICEM(problem, CONFIG, rollout=BatchRollout(problem, 5, threads=1))


def test_problem_checks_its_callbacks_and_names() -> None:
    model = ex.make_problem(GOAL).model
    box = (-np.ones(3), np.ones(3))
    with pytest.raises(ConfigError, match="exactly one of action_to_ctrl"):
        RolloutProblem(model, None, ex.reward, *box)
    with pytest.raises(ConfigError, match="exactly one of reward"):
        RolloutProblem(model, None, None, *box, apply_action=ex.apply_action)
    with pytest.raises(ConfigError, match=r"no site 'nose'.*tip"):
        RolloutProblem(model, None, None, *box, apply_action=ex.apply_action, state_reward=ex.reward,
                       sites=("nose",))
    problem = RolloutProblem(model, None, None, *box, apply_action=ex.apply_action,
                             state_reward=ex.reward, bodies=("hand",))
    with pytest.raises(PlanningError, match="site 'tip' is not one of the problem's sites"):
        bad = RolloutProblem(model, None, None, *box,
                             apply_action=lambda sim, a: sim.site_pos("tip"),
                             state_reward=ex.reward, bodies=("hand",))
        BatchRollout(bad, 1, threads=1).evaluate(_start_state(bad), np.zeros((1, 1, 3)))
    with pytest.raises(PlanningError, match="no state field"):
        bad = RolloutProblem(model, None, None, *box, apply_action=lambda sim, a: sim.state("xpos"),
                             state_reward=ex.reward)
        BatchRollout(bad, 1, threads=1).evaluate(_start_state(bad), np.zeros((1, 1, 3)))
    with pytest.raises(ConfigError, match="unknown positions 'later'; valid: current, last_substep"):
        RolloutProblem(model, None, None, *box, apply_action=ex.apply_action, state_reward=ex.reward,
                       positions="later")
    assert problem.needs_positions


def test_last_substep_positions_are_what_mj_step_leaves() -> None:
    problem = ex.make_problem(GOAL)
    lagged = RolloutProblem(problem.model, None, None, problem.action_low, problem.action_high,
                            apply_action=ex.apply_action, state_reward=ex.reward, sites=("tip",),
                            bodies=("hand",), episode=GOAL, positions="last_substep")
    actions = np.random.default_rng(1).uniform(-1, 1, (1, 3, 3))
    res = BatchRollout(lagged, 1, threads=1).evaluate(_start_state(lagged), actions)
    model, data = lagged.model, mujoco.MjData(lagged.model)
    mujoco.mj_forward(model, data)
    hand = model.body("hand").id
    for t in range(3):
        data.mocap_pos[0] = data.xpos[hand] + ex.STEP * actions[0, t]
        data.mocap_quat[0] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_step(model, data, nstep=20)
        np.testing.assert_array_equal(res.qpos[0, t], data.qpos)
        np.testing.assert_array_equal(res.site_pos["tip"][0, t], data.site_xpos[model.site("tip").id])


def test_state_fields_are_the_batch_rows_fields() -> None:
    import mujoco.batch

    from franka_icem.planners.rollout import STATE_FIELDS

    assert set(STATE_FIELDS) == set(mujoco.batch._STATE_FIELDS)
