"""The matched transfer source: upstream episode and twin, cache key, build once and reuse,
bad spellings, and the experiment definition that uses it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import franka_icem.plan_task as plan_task_module
from franka_icem.errors import ConfigError
from franka_icem.experiments import load_experiment
from franka_icem.matched_transfer import (
    MATCHED_UPSTREAMS,
    MatchedSource,
    matched_identity,
    matched_key,
    parse_matched,
    upstream_episode,
    upstream_twin,
)
from franka_icem.plan_task import TaskPlanConfig, plan_task, twin_workspace
from franka_icem.planners import PlannerConfig, load_transfer_library
from franka_icem.planners.transfer import workspace_hash
from franka_icem.tasks import Episode
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv

DEFINITION = Path(__file__).resolve().parents[1] / "docs" / "experiments" / "matched_transfer.toml"

TINY = PlannerConfig(samples=6, elites=3, horizon=4, iterations=1)
"""Planner settings small enough for a test episode of a step or two."""

PAIRS = [(down, up) for down, ups in MATCHED_UPSTREAMS.items() for up in ups]


def _episode(task: str, seed: int) -> Episode:
    return TwinEnv(default_twin(task)).reset(seed)


@pytest.mark.parametrize(("downstream", "upstream"), PAIRS)
def test_upstream_episode_has_the_downstream_object_0_start_and_goal_0(downstream: str,
                                                                      upstream: str) -> None:
    source = parse_matched(f"matched:{upstream}", downstream)
    cfg = default_twin(downstream)
    for seed in (0, 3):
        down = _episode(downstream, seed)
        up = upstream_episode(down, source)
        assert up.task == upstream and up.seed == seed and up.n_objects == 1
        assert_array_equal(up.object_start, down.object_start[:1])
        assert_array_equal(up.object_size, down.object_size[:1])
        assert_array_equal(up.goals, down.goals[:1])
        assert_array_equal(up.gripper_start, down.gripper_start)
        assert up.extras["matched_from"] == {"task": downstream, "seed": seed}
        # the upstream twin takes the episode as it is: block 0 where the downstream's starts
        env = TwinEnv(upstream_twin(cfg, source))
        env.reset_to(up)
        assert_allclose(env.state().objects_pos[0], down.object_start[0, :3], atol=1e-9)
        assert_allclose(env.data.mocap_pos[env._goal_mocap[0]], down.goals[0], atol=1e-12)


@pytest.mark.parametrize(("downstream", "upstream"), PAIRS)
def test_upstream_twin_has_the_downstream_physics_and_workspace(downstream: str, upstream: str) -> None:
    cfg = default_twin(downstream)
    twin = upstream_twin(cfg, MatchedSource(downstream, upstream))
    assert twin.task == upstream and twin.n_objects == 1
    assert twin.physics == cfg.physics and twin.objects[0] == cfg.objects[0]
    assert twin.shelf == cfg.shelf and twin.gripper == cfg.gripper
    assert workspace_hash(twin_workspace(twin)) == workspace_hash(twin_workspace(cfg))
    # the default upstream twin shares the workspace signature and the block, not the physics
    default = default_twin(upstream)
    assert workspace_hash(twin_workspace(default)) == workspace_hash(twin_workspace(cfg))
    assert default.objects[0].size == cfg.objects[0].size


def test_default_pick_and_place_twin_steps_at_another_timestep_than_stack() -> None:
    # why the upstream is planned in the downstream's physics (docs/planners.md)
    pp, stack = default_twin("pick_and_place").physics, default_twin("stack").physics
    assert (pp.timestep, pp.substeps) == (0.002, 20) and (stack.timestep, stack.substeps) == (0.004, 10)
    assert pp.control_dt == pytest.approx(stack.control_dt)


def test_cache_key_changes_with_the_start_and_is_stable_otherwise() -> None:
    source = MatchedSource("stack", "pick_and_place")
    twin = upstream_twin(default_twin("stack"), source)
    request = {"planner": "icem", "reward": "careful"}
    identity = matched_identity(source, twin, request)
    up = upstream_episode(_episode("stack", 0), source)
    key = matched_key(identity, up, seed=0)
    assert len(key) == 16
    assert key == matched_key(matched_identity(source, twin, dict(request)), up, seed=0)
    assert key == matched_key(identity, upstream_episode(_episode("stack", 0), source), seed=0)
    moved = up.object_start.copy()
    moved[0, 0] += 0.001
    assert matched_key(identity, dataclasses.replace(up, object_start=moved), seed=0) != key
    goal = up.goals.copy()
    goal[0, 1] += 0.001
    assert matched_key(identity, dataclasses.replace(up, goals=goal), seed=0) != key
    assert matched_key(identity, up, seed=1) != key
    assert matched_key(matched_identity(source, twin, {**request, "reward": "dense"}), up, seed=0) != key
    other_twin = dataclasses.replace(twin, physics=dataclasses.replace(twin.physics, substeps=20))
    assert matched_key(matched_identity(source, other_twin, request), up, seed=0) != key


def test_matched_source_is_built_once_and_reused(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FRANKA_ICEM_TRAJECTORIES", str(tmp_path))
    real = plan_task_module.matched_upstream_request

    def tiny(source: MatchedSource, seed: int, threads: int = 0) -> TaskPlanConfig:
        req = real(source, seed, threads)
        return dataclasses.replace(req, config=TINY, max_steps=2, rest_time=0.0)

    monkeypatch.setattr(plan_task_module, "matched_upstream_request", tiny)
    upstream_runs: list[Episode | None] = []
    real_plan = plan_task_module.plan_task

    def counting(request: TaskPlanConfig, progress=None, **kwargs):  # type: ignore[no-untyped-def]
        if request.task == "pick_and_place":
            upstream_runs.append(kwargs.get("episode"))
        return real_plan(request, progress, **kwargs)

    monkeypatch.setattr(plan_task_module, "plan_task", counting)
    request = TaskPlanConfig(task="stack", transfer_from="matched:pick_and_place", seed=2, config=TINY,
                             max_steps=1, rest_time=0.0)
    first = plan_task(request).plan.metadata
    assert len(upstream_runs) == 1
    up = upstream_runs[0]
    down = _episode("stack", 2)
    assert up is not None and up.task == "pick_and_place"
    assert_array_equal(up.object_start, down.object_start[:1])
    path = Path(first["transfer_from"])
    assert path.parent == tmp_path / "transfer" / "matched"
    assert path.name.startswith("stack_seed2_pick_and_place_") and path.suffix == ".npz"
    source = first["transfer"]
    assert source["kind"] == "matched" and source["built"] is True
    assert source["library"] == str(path) and source["downstream_seed"] == 2
    assert source["upstream_success"] is False  # 2 tiny steps do not solve it: used anyway
    lib = load_transfer_library(path)
    assert lib.metadata["matched"]["key"] == source["key"] == path.stem.rsplit("_", 1)[1]
    assert_allclose(lib.metadata["matched"]["object_start"], down.object_start[0])
    assert_allclose(lib.metadata["matched"]["goal"], down.goals[0])

    again = plan_task(dataclasses.replace(request, planner_seed=5)).plan.metadata
    assert len(upstream_runs) == 1  # read from the cache, not planned again
    assert again["transfer"]["built"] is False and again["transfer_from"] == str(path)

    plan_task(dataclasses.replace(request, seed=3))  # another episode: another library
    assert len(upstream_runs) == 2
    assert len(list((tmp_path / "transfer" / "matched").glob("*.npz"))) == 2


@pytest.mark.parametrize(
    ("task", "value", "match"),
    [
        ("stack", "matched:push", r"'matched:push': unknown matched source for task 'stack'; "
                                  r"valid: matched:pick_and_place"),
        ("stack", "matched:", r"'matched:': unknown matched source .* valid: matched:pick_and_place"),
        ("shelf2", "matched:stack", r"valid: matched:pick_and_place, matched:shelf1"),
        ("push", "matched:pick_and_place", r"task 'push' has no matched transfer source; matched "
                                           r"sources exist for stack: matched:pick_and_place"),
    ],
)
def test_bad_matched_spellings_are_config_errors(task: str, value: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        TaskPlanConfig(task=task, planner="icem-tl", transfer_from=value).resolved()


def test_a_matched_source_for_another_planner_is_dropped() -> None:
    req = TaskPlanConfig(task="stack", planner="icem", transfer_from="matched:x").resolved()
    assert req.transfer_from is None


def test_plan_command_rejects_a_bad_matched_source() -> None:
    from typer.testing import CliRunner

    from franka_icem.cli import app

    result = CliRunner().invoke(app, ["plan", "--task", "stack", "--transfer-from", "matched:slide",
                                      "--max-steps", "1"])
    assert result.exit_code == 2
    assert "matched:slide" in result.output and "matched:pick_and_place" in result.output


def test_upstream_twin_refuses_another_task_twin() -> None:
    with pytest.raises(ConfigError, match="needs a 'stack' twin"):
        upstream_twin(default_twin("shelf1"), MatchedSource("stack", "pick_and_place"))
    with pytest.raises(ConfigError, match="needs a 'stack' episode"):
        upstream_episode(_episode("shelf1", 0), MatchedSource("stack", "pick_and_place"))


def test_matched_transfer_definition_loads() -> None:
    spec = load_experiment(DEFINITION)
    eps = spec.episodes()
    assert spec.name == "matched_transfer" and len(eps) == 120
    assert {e.task for e in eps} == {"stack"} and {e.max_steps for e in eps} == {250}
    assert {e.seed for e in eps} == set(range(10)) and {e.config.samples for e in eps} == {10, 20, 40}
    assert all(2 * e.config.elites == e.config.samples for e in eps)
    matched = [e for e in eps if e.transfer_from == "matched:pick_and_place"]
    assert len(matched) == 60
    assert {e.config.transfer.alignment for e in matched} == {"stop", "clamp"}
    # one input hash per matched cell, the same for all its seeds: 12 cells of 10 episodes
    assert len({e.cell_id for e in eps}) == 12
    assert len({e.inputs_sha256["transfer"] for e in matched}) == 1
    assert matched[0].inputs_sha256["transfer"].startswith("matched:")
    assert np.all([e.mode == "plan" for e in eps])


def test_a_bad_matched_spelling_in_an_experiment_names_the_cell() -> None:
    from franka_icem.experiments import experiment_from_dict

    with pytest.raises(ConfigError, match=r"\[\[cell\]\] 1: transfer_from 'matched:push': unknown "
                                          r"matched source for task 'stack'"):
        experiment_from_dict({"name": "x", "task": "stack", "cell": [
            {"planner": "icem-tl", "transfer_from": "matched:push"}]}).episodes()
