"""Planning real tasks in the twin: plan_task, the plan command and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from franka_icem.cartesian_plan import load_plan
from franka_icem.cli import app
from franka_icem.errors import ConfigError
from franka_icem.plan_task import TASK_DEFAULTS, PlanResult, TaskPlanConfig, plan_task
from franka_icem.planners import PlannerConfig, save_transfer_library

runner = CliRunner()


def test_icem_solves_reach() -> None:
    result = plan_task(TaskPlanConfig(task="reach", planner="icem", seed=0))
    plan = result.plan
    assert plan.success
    assert plan.num_steps < 30
    goal = np.asarray(result.episode.goals[0])
    assert np.linalg.norm(plan.tcp[-1] - goal) <= 0.05
    assert plan.tcp.shape == (plan.num_steps + 1, 3)
    assert plan.metadata["planner"] == "icem"
    json.dumps(plan.to_dict())  # metadata is JSON-clean


def test_icem_solves_push() -> None:
    # seed 3 with push's default (flat) reward: 26 steps in the 10-seed sweep
    result = plan_task(TaskPlanConfig(task="push", planner="icem", seed=3))
    assert result.plan.success
    # planned steps (the twin moves as fast as the FR3 can follow), then the rest before judging
    assert result.plan.metadata["steps"] < 60
    assert result.plan.num_steps == result.plan.metadata["steps"] + result.plan.metadata["rest_steps"]


def test_same_seed_same_plan() -> None:
    cfg = PlannerConfig(horizon=10, samples=20, elites=5)
    a = plan_task(TaskPlanConfig(task="reach", planner="icem", seed=3, config=cfg, max_steps=6)).plan
    b = plan_task(TaskPlanConfig(task="reach", planner="icem", seed=3, config=cfg, max_steps=6)).plan
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.tcp, b.tcp)


@pytest.mark.slow
def test_icem_beats_random_shooting_on_push_at_equal_budget() -> None:
    # equal budget: iCEM simulates 40 + 40 + 40 (+ a few reused) sequences per step; RS 120
    final = {}
    for name, cfg in (("rs", PlannerConfig(samples=120, horizon=20)),
                      ("icem", PlannerConfig(samples=40, horizon=20))):
        errors = []
        for seed in range(3):
            res = plan_task(TaskPlanConfig(task="push", planner=name, seed=seed, config=cfg,
                                           max_steps=30))
            errors.append(float(np.linalg.norm(
                res.plan.metadata["final_object_error"])))
        final[name] = float(np.mean(errors))
    assert final["icem"] < final["rs"]


def test_icem_tl_runs_on_stack_with_the_shipped_library() -> None:
    res = plan_task(TaskPlanConfig(task="stack", seed=0, max_steps=3))
    assert res.plan.metadata["planner"] == "icem-tl"
    assert res.plan.metadata["transfer_from"].endswith("pick_and_place.npz")
    # 3 planned steps, then the twin comes to rest and holds still for 0.5 s (13 steps)
    rest = res.plan.metadata["rest_steps"]
    assert res.plan.metadata["steps"] == 3 and rest >= 13
    assert res.plan.num_steps == 3 + rest
    assert_allclose(res.plan.actions[3:, :3], 0.0)
    assert not res.plan.success


@pytest.mark.parametrize(
    ("request_kwargs", "match"),
    [
        ({"task": "juggle"}, "unknown task 'juggle'; valid: reach, push"),
        ({"task": "push", "planner": "ppo"}, "unknown planner 'ppo'; valid: rs, cem, icem, icem-tl"),
        ({"task": "push", "planner": "icem-tl"}, "needs --transfer-from"),
        ({"task": "push", "max_steps": 0}, "max_steps must be >= 1"),
    ],
)
def test_bad_requests(request_kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        TaskPlanConfig(**request_kwargs).resolved()


def test_bad_reward_kind() -> None:
    with pytest.raises(ConfigError, match="no reward kind 'fancy'"):
        plan_task(TaskPlanConfig(task="push", planner="icem", reward="fancy", max_steps=1))


def test_missing_transfer_library() -> None:
    with pytest.raises(ConfigError, match="no transfer library for 'nonexistent'"):
        plan_task(TaskPlanConfig(task="stack", transfer_from="nonexistent", max_steps=1))


def test_transfer_library_from_another_workspace_is_rejected(tmp_path: Path) -> None:
    res = plan_task(TaskPlanConfig(task="reach", planner="icem", max_steps=2, record_transfer=True))
    assert res.library is not None
    foreign = type(res.library)(
        task="reach", workspace={**res.library.workspace, "action_scale": 0.1},
        elites=res.library.elites, elite_returns=res.library.elite_returns,
        mean=res.library.mean, std=res.library.std, success=False,
    )
    path = save_transfer_library(foreign, tmp_path / "foreign.npz")
    with pytest.raises(ConfigError, match="another workspace"):
        plan_task(TaskPlanConfig(task="stack", transfer_from=str(path), max_steps=1))


def test_a_library_from_a_twin_with_other_tcp_bounds_transfers() -> None:
    """Only the TCP bounds differ (slide's x bound is 0.63 m, push's 0.68 m): the actions move
    the TCP alike, the library is used, and the plan records the library's bounds."""
    from franka_icem.plan_task import same_action_semantics, twin_workspace
    from franka_icem.twin.config import default_twin

    push, slide = twin_workspace(default_twin("push")), twin_workspace(default_twin("slide"))
    assert push["bounds_high"] != slide["bounds_high"]
    assert same_action_semantics(push, slide)
    assert not same_action_semantics(push, {**slide, "tcp_max_speed": [0.5, 0.8, 0.6]})
    res = plan_task(TaskPlanConfig(task="slide", max_steps=1))
    assert res.plan.metadata["transfer"]["workspace_bounds"]["bounds_high"] == push["bounds_high"]
    assert "gripper" not in res.plan.metadata["transfer"]  # both hands are closed


def test_a_library_from_a_closed_hand_twin_transfers_to_a_binary_hand() -> None:
    """Push and slide keep the hand closed and ignore a[3] (Fetch's block_gripper); stack's hand
    opens and closes. Their TCP channels mean the same, so the paper's Push -> Stack and
    Pick&Place -> Slide transfers run, and the plan says how a[3] reads; two binary hands that
    differ (or any other key) still refuse."""
    from franka_icem.plan_task import gripper_semantics, same_action_semantics, twin_workspace
    from franka_icem.twin.config import default_twin

    push, stack = twin_workspace(default_twin("push")), twin_workspace(default_twin("stack"))
    assert (push["gripper_mode"], stack["gripper_mode"]) == ("closed", "binary")
    assert same_action_semantics(push, stack) and same_action_semantics(stack, push)
    assert not same_action_semantics(push, {**stack, "control_dt": 0.02})
    assert not same_action_semantics(stack, {**stack, "gripper_blocking": not stack["gripper_blocking"]})
    assert gripper_semantics(stack, stack) is None
    assert "ignored" in str(gripper_semantics(stack, push))
    assert "kept as recorded" in str(gripper_semantics(push, stack))
    res = plan_task(TaskPlanConfig(task="stack", transfer_from="push", max_steps=1))
    assert res.plan.metadata["transfer"]["gripper"] == {
        "library": "closed", "twin": "binary", "a3": gripper_semantics(push, stack)}
    res = plan_task(TaskPlanConfig(task="slide", transfer_from="pick_and_place", max_steps=1))
    assert res.plan.metadata["transfer"]["gripper"]["twin"] == "closed"


def test_every_task_has_defaults() -> None:
    from franka_icem.tasks import TASK_NAMES, get_task

    for name in TASK_NAMES:
        d = TASK_DEFAULTS[name]
        assert d.reward in get_task(name).reward_kinds


def test_plan_command_writes_a_plan(tmp_path: Path) -> None:
    out = tmp_path / "reach.plan.json"
    result = runner.invoke(app, ["plan", "--task", "reach", "--planner", "icem", "--quiet",
                                 "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "succeeded" in result.output
    plan = load_plan(out)
    assert plan.success and plan.task == "reach"


def test_plan_command_exits_1_on_failure_and_still_writes(tmp_path: Path) -> None:
    out = tmp_path / "push.plan.json"
    result = runner.invoke(app, ["plan", "--task", "push", "--planner", "icem", "--max-steps", "1",
                                 "--quiet", "-o", str(out)])
    assert result.exit_code == 1
    assert "did not succeed" in result.output
    assert not load_plan(out).success


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--task", "juggle"], "unknown task"),
        (["--task", "push", "--samples", "5", "--elites", "10"], "must not exceed samples"),
        (["--task", "push", "--horizon", "-2"], "horizon"),
        (["--task", "stack", "--transfer-from", "nowhere"], "no transfer library"),
    ],
)
def test_plan_command_bad_input(args: list[str], match: str) -> None:
    result = runner.invoke(app, ["plan", *args, "--quiet"])
    assert result.exit_code == 2
    assert match in result.output


@pytest.mark.slow
def test_default_stack_plan_succeeds_and_exports_a_validated_trajectory(tmp_path: Path) -> None:
    """The README's main job on a fixed seed: iCEM+TL solves stack in the twin, and the plan
    becomes a 1 kHz FR3 trajectory that passes validation."""
    from franka_icem.export.pipeline import export_from_plan

    res = plan_task(TaskPlanConfig(task="stack", seed=0))
    assert res.plan.success, res.plan.metadata["final_object_error"]
    assert res.plan.metadata["planner"] == "icem-tl"
    path = tmp_path / "stack.plan.json"
    from franka_icem.cartesian_plan import save_plan

    save_plan(res.plan, path)
    exported = export_from_plan(path, "csv", tmp_path / "stack.csv")
    assert exported.passed
    assert exported.files[0].is_file() and exported.manifest.is_file()


@pytest.mark.slow
def test_pick_and_place_pipeline_succeeds_on_the_fr3_replay(tmp_path: Path) -> None:
    from franka_icem.pipeline import PipelineConfig, run_pipeline

    result = run_pipeline(TaskPlanConfig(task="pick_and_place", seed=1),
                          PipelineConfig(out_dir=tmp_path, video=False, plots=False))
    assert result.twin_success and result.validated
    assert result.replay is not None
    assert result.fr3_success, result.replay.reasons


@pytest.mark.slow
@pytest.mark.parametrize(("task", "seed"), [("push", 0), ("slide", 0)])
def test_dynamic_task_succeeds_on_the_fr3_replay(task: str, seed: int, tmp_path: Path) -> None:
    """A push and a slide that succeed in the twin succeed on the FR3 replay: the twin moves only
    as the FR3 can, the export keeps the plan's timing, and both plan robustly over 4 scenario
    worlds. Seed 0 of each failed on the FR3 before robust planning (push: 184 mm from the goal,
    slide: 50.3 mm); with it: 11.3 and 39.3 mm; slide with bound_brake and its goals at 0.73-0.79 m
    (session 12): 26.3 mm, arm / twin duration 1.007."""
    from franka_icem.pipeline import PipelineConfig, run_pipeline

    result = run_pipeline(TaskPlanConfig(task=task, seed=seed),
                          PipelineConfig(out_dir=tmp_path, video=False, plots=False, attempts=1))
    assert result.twin_success and result.validated
    assert result.replay is not None
    assert result.fr3_success, result.replay.reasons
    assert result.replay.timing is not None and result.replay.timing["ratio"] < 1.2


@pytest.mark.slow
def test_stack_pipeline_succeeds_on_the_fr3_replay(tmp_path: Path) -> None:
    """Stack with the defaults (iCEM+TL from Pick&Place, staged reward, 250 steps), seed 2: both
    blocks end within 10 mm on the FR3 and nothing unsafe happens (measured: 1.1 and 8.9 mm)."""
    from franka_icem.pipeline import PipelineConfig, run_pipeline

    result = run_pipeline(TaskPlanConfig(task="stack", seed=2),
                          PipelineConfig(out_dir=tmp_path, video=False, plots=False))
    assert result.twin_success and result.validated
    assert result.replay is not None
    assert result.fr3_success, result.replay.reasons
    assert np.all(result.replay.object_errors < 0.02), result.replay.object_errors


@pytest.mark.slow
def test_transfer_score_of_the_shipped_libraries_for_stack() -> None:
    """The paper's criterion dR(U -> D), with the paper's downstream reward (the exact redesigned
    one), on the shipped libraries, over 6 seeds. With the libraries rebuilt for the twin that moves
    as the FR3 can (2026-12-17) it ranks Slide above Pick&Place for Stack (measured: Slide +0.51,
    P&P -0.96), the opposite of the paper and of our earlier, faster twin (P&P +0.15, Slide -0.41):
    the criterion follows the libraries' dynamics, not the tasks' names (docs/results.md). The
    scores are deterministic."""
    from franka_icem.planners import load_transfer_library, resolve_transfer_library
    from franka_icem.transfer_score import transfer_score

    scores = {name: transfer_score(load_transfer_library(resolve_transfer_library(name)), "stack",
                                   range(6), reward="redesigned")
              for name in ("pick_and_place", "slide")}
    assert scores["pick_and_place"].per_seed.shape == (6,)
    assert scores["slide"].mean > 0.0 > scores["pick_and_place"].mean
    # 0.5148 and -0.9577 with the 2 ms stack twin; the 4 ms twin (issue 19) moves them by 0.004,
    # the servo anti-windup (session 10, a hand that pushes against a block turns back sooner)
    # slide's from 0.5168 to 0.5155 and Pick&Place's from -0.9534 to -0.9723; the finger brake
    # (session 11: the libraries' open fingers no longer push or land on the stack blocks) to
    # 0.6627 and -1.0116
    assert scores["slide"].mean == pytest.approx(0.6627, abs=1e-3)
    assert scores["pick_and_place"].mean == pytest.approx(-1.0116, abs=1e-3)


def test_pipeline_attempts_replan_the_same_episode_until_the_fr3_replay_passes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Attempt k plans the same episode (seed) with planner seed seed + k - 1, names its files
    ``_try<k>``, and the pipeline stops at the first attempt that passes every stage."""
    import franka_icem.pipeline as pipeline_module
    from franka_icem.cartesian_plan import CartesianPlan
    from franka_icem.pipeline import PipelineConfig, PipelineResult, run_pipeline
    from franka_icem.tasks import Episode

    calls: list[tuple[int, int | None, str]] = []

    def fake_attempt(req, config, name, progress, announce):  # type: ignore[no-untyped-def]
        calls.append((req.seed, req.planner_seed, name))
        success = len(calls) == 2
        plan = CartesianPlan(tcp=np.zeros((2, 3)), gripper=np.ones(1), gripper_width=np.full(2, 0.08),
                             actions=np.zeros((1, 4)), dt=0.04, task=req.task, success=success,
                             metadata={"planner_seed": req.planner_seed})
        episode = Episode(task=req.task, seed=req.seed, gripper_start=np.zeros(3),
                          gripper_start_width=0.08, object_start=np.zeros((0, 7)),
                          object_size=np.zeros((0, 3)), goals=np.zeros((1, 3)))
        planned = PlanResult(plan=plan, episode=episode)
        result = PipelineResult(plan=planned, plan_path=tmp_path / f"{name}.plan.json",
                                files=[tmp_path / f"{name}.plan.json"])
        if success:  # pretend every later stage passed as well
            monkeypatch.setattr(PipelineResult, "passed", property(lambda self: True))
        return result, None

    monkeypatch.setattr(pipeline_module, "_attempt", fake_attempt)
    result = run_pipeline(TaskPlanConfig(task="reach", seed=4),
                          PipelineConfig(out_dir=tmp_path, video=False, plots=False, attempts=3))
    assert calls == [(4, 4, "reach_seed4"), (4, 5, "reach_seed4_try2")]
    assert result.attempt == 2
    assert len(result.earlier) == 1 and "attempt 1 (planner seed 4): failed at planning" in result.earlier[0]
    assert [p.name for p in result.files] == ["reach_seed4.plan.json", "reach_seed4_try2.plan.json"]
    with pytest.raises(ConfigError, match="attempts must be >= 1"):
        PipelineConfig(out_dir=tmp_path, attempts=0)


def test_a_task_name_means_the_shipped_library_even_beside_a_folder_of_that_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 21 item 15: a folder called ``push`` in the working directory (the output folder of
    an earlier ``pipeline --task push -o push``) does not shadow the shipped push library."""
    from franka_icem.paths import project_root
    from franka_icem.planners import resolve_transfer_library

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("FRANKA_ICEM_TRAJECTORIES", raising=False)
    (tmp_path / "push").mkdir()
    (tmp_path / "slide").write_text("not a library")
    shipped = project_root() / "trajectories" / "transfer"
    assert resolve_transfer_library("push") == shipped / "push.npz"
    assert resolve_transfer_library("slide") == shipped / "slide.npz"
    with pytest.raises(ConfigError, match=r"'push' is a directory \(read as a path"):
        resolve_transfer_library("push/")
    with pytest.raises(ConfigError, match=r"'mine\.npz' does not exist \(read as a path"):
        resolve_transfer_library("mine.npz")
    with pytest.raises(ConfigError, match=r"no transfer library for 'juggle' \(read as a library name"):
        resolve_transfer_library("juggle")
    library = tmp_path / "lib" / "custom.npz"
    library.parent.mkdir()
    library.write_bytes((shipped / "push.npz").read_bytes())
    assert resolve_transfer_library(str(library)) == library


def test_robust_plan_reports_its_scenario_worlds(tmp_path: Path) -> None:
    """`plan --robust K` ranks over K worlds and says in how many of the K - 1 scenario worlds the
    plan solves the task; the plan's metadata carries the same count."""
    out = tmp_path / "push.plan.json"
    res = runner.invoke(app, ["plan", "--task", "push", "--seed", "0", "--max-steps", "2", "--robust", "3",
                              "--samples", "8", "--elites", "2", "--horizon", "4", "--threads", "1",
                              "-o", str(out)])
    assert res.exit_code == 1, res.output  # 2 steps do not solve push
    assert "scenario worlds" in res.output
    meta = load_plan(out).metadata
    assert meta["robust"] == {"trials": 3, "worlds": 2, "worlds_solved": 0}
    assert meta["planner_config"]["robust_trials"] == 3
    bad = runner.invoke(app, ["plan", "--task", "push", "--robust", "0", "-o", str(out)])
    assert bad.exit_code == 2 and "robust" in bad.output
