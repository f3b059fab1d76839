"""The Fetch benchmark against gymnasium-robotics itself: our reset, goals and steps must equal
the gym env's (its own classes, run on mujoco 4 with one shim: mujoco 4 returns joint types as
numpy ints, which gym's ``in (mjJNT_HINGE, mjJNT_SLIDE)`` check does not recognise), and the
planner's batched rollout of a Fetch problem must step as gym steps."""

from __future__ import annotations

import numpy as np
import pytest

gym_robotics = pytest.importorskip("gymnasium_robotics", reason="the fetch extra is not installed")

from franka_icem.errors import ConfigError  # noqa: E402
from franka_icem.fetch import (  # noqa: E402
    FETCH_TASK_NAMES,
    FETCH_TASKS,
    FetchEnv,
    FetchPlanConfig,
    plan_fetch,
)
from franka_icem.planners import BatchRollout, PlannerConfig  # noqa: E402


class _IntJointTypes:
    """A model whose ``jnt_type`` is a list of Python ints (gym's check works on those)."""

    def __init__(self, model):  # type: ignore[no-untyped-def]
        self._m = model

    def __getattr__(self, key):  # type: ignore[no-untyped-def]
        value = getattr(self._m, key)
        return [int(x) for x in value] if key == "jnt_type" else value


@pytest.fixture(scope="module")
def gym_env():  # type: ignore[no-untyped-def]
    import gymnasium as gym
    from gymnasium_robotics.utils import mujoco_utils

    patched = {}
    for name in ("set_joint_qpos", "get_joint_qpos", "set_joint_qvel", "get_joint_qvel"):
        orig = getattr(mujoco_utils, name)
        patched[name] = orig
        shim = (lambda o: lambda model, *a, **k: o(_IntJointTypes(model), *a, **k))(orig)
        setattr(mujoco_utils, name, shim)
    gym.register_envs(gym_robotics)
    envs = {}

    def make(task: str):  # type: ignore[no-untyped-def]
        if task not in envs:
            envs[task] = gym.make(FETCH_TASKS[task].gym_id).unwrapped
        return envs[task]

    yield make
    for name, orig in patched.items():
        setattr(mujoco_utils, name, orig)


@pytest.mark.parametrize("task", FETCH_TASK_NAMES)
def test_reset_and_steps_equal_the_gym_env(gym_env, task: str) -> None:  # type: ignore[no-untyped-def]
    gym = gym_env(task)
    ours = FetchEnv(task)
    np.testing.assert_array_equal(ours.initial_gripper_xpos, gym.initial_gripper_xpos)
    assert ours.height_offset == gym.height_offset
    rng = np.random.default_rng(7)
    for seed in (0, 1, 2, 3, 4):
        obs, _ = gym.reset(seed=seed)
        episode = ours.reset(seed)
        np.testing.assert_array_equal(episode.goal, gym.goal)
        np.testing.assert_array_equal(ours.achieved_goal(), obs["achieved_goal"])
        np.testing.assert_array_equal(ours.data.qpos, gym.data.qpos)
        for _ in range(15):
            action = rng.uniform(-1.2, 1.2, 4)  # out-of-box actions are clipped by both
            obs, reward, _, _, info = gym.step(action.astype(np.float32).astype(np.float64))
            ours.step(action.astype(np.float32).astype(np.float64))
            np.testing.assert_array_equal(ours.data.qpos, gym.data.qpos)
            np.testing.assert_array_equal(ours.data.qvel, gym.data.qvel)
            np.testing.assert_array_equal(ours.data.mocap_pos, gym.data.mocap_pos)
            np.testing.assert_array_equal(ours.achieved_goal(), obs["achieved_goal"])
            assert ours.is_success() == bool(info["is_success"])
            assert ours.metrics().reward == pytest.approx(-np.linalg.norm(obs["achieved_goal"] - gym.goal))
            assert (reward == -1.0) == (ours.distance() > FETCH_TASKS[task].distance_threshold)


@pytest.mark.parametrize("task", FETCH_TASK_NAMES)
def test_batched_rollout_steps_like_the_env(task: str) -> None:
    env = FetchEnv(task)
    env.reset(3)
    problem = env.problem("dense")
    actions = np.random.default_rng(0).uniform(-1, 1, (2, 10, 4))
    res = BatchRollout(problem, 2, threads=1).evaluate(env.get_state(), actions)
    for i in range(2):  # exact: positions are taken when gym takes them (after mj_forward on
        env.reset(3)    # Push and Slide, as mj_step left them on Pick&Place)
        for t in range(10):
            env.step(actions[i, t])
            np.testing.assert_array_equal(res.qpos[i, t], env.data.qpos)
            np.testing.assert_array_equal(res.site_pos["object0"][i, t], env.achieved_goal())
            np.testing.assert_array_equal(res.site_pos["robot0:grip"][i, t], env.grip_pos())
        assert res.rewards[i, -1] == -env.distance()


def test_plan_fetch_runs_a_few_steps_and_records_history() -> None:
    cfg = PlannerConfig(samples=12, elites=4, horizon=5, iterations=2, threads=1)
    res = plan_fetch(FetchPlanConfig(task="fetch_push", planner="icem", config=cfg, seed=0, max_steps=3))
    assert res.actions.shape == (3, 4) and res.step_distances.shape == (3,)
    assert res.final_distance == pytest.approx(res.step_distances[-1])
    assert res.success == bool(res.step_success[-1])
    with pytest.raises(ConfigError, match="unknown Fetch task"):
        FetchPlanConfig(task="fetch_reach")


def test_experiment_cli_runs_a_fetch_task(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import csv

    from typer.testing import CliRunner

    from franka_icem.cli import app
    from franka_icem.experiments import load_experiment

    spec = tmp_path / "fetch.toml"
    spec.write_text('name = "fetch_smoke"\nseeds = 0\ntask = ["fetch_push", "fetch_slide"]\n'
                    'planner = "icem"\nsamples = 12\nelites = 4\nhorizon = 5\niterations = 2\n'
                    'max_steps = 2\n')
    episodes = load_experiment(spec).episodes()
    assert [e.task for e in episodes] == ["fetch_push", "fetch_slide"]
    assert all(e.is_fetch and e.max_steps == 2 and "model:robot.xml" in e.inputs_sha256 for e in episodes)
    out = tmp_path / "fetch.csv"
    res = CliRunner().invoke(app, ["experiment", str(spec), "-o", str(out), "--workers", "1",
                                   "--threads", "1"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert [(r["task"], r["status"], r["steps"]) for r in rows] == [
        ("fetch_push", "ok", "2"), ("fetch_slide", "ok", "2")]
    assert all(float(r["final_error_max_m"]) > 0.05 for r in rows)  # 2 steps do not solve them
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\nmode = "pipeline"\ntask = "fetch_push"\n')
    with pytest.raises(ConfigError, match="mode 'plan' only"):
        load_experiment(bad).episodes()


def test_transfer_build_records_a_fetch_library(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from typer.testing import CliRunner

    from franka_icem.cli import app
    from franka_icem.fetch import fetch_workspace
    from franka_icem.planners import load_transfer_library
    from franka_icem.planners.transfer import workspace_hash

    out = tmp_path / "push.npz"
    args = ["transfer", "build", "--task", "fetch_push", "--elites", "4", "--max-steps", "1", "-o", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "did not succeed" in res.output
    res = CliRunner().invoke(app, [*args, "--allow-failure"])
    assert res.exit_code == 0, res.output
    lib = load_transfer_library(out)
    assert lib.num_steps == 1 and lib.elites.shape[1:] == (4, 30, 4)
    assert lib.workspace_id == workspace_hash(fetch_workspace(FETCH_TASKS["fetch_slide"]))
    assert lib.workspace_id != workspace_hash(fetch_workspace(FETCH_TASKS["fetch_pick_and_place"]))
    res = CliRunner().invoke(app, ["transfer", "build", "--task", "fetch_reach"])
    assert res.exit_code == 2 and "fetch_push" in res.output
