"""Robustness trials (issue 16): the envelope, its draws, the delays in the replay, the score.

The trajectories are the replay tests' scripted pick-and-place plans (tests/replay_cases.py)
through the project's IK and retiming, and the scripted stack policy's twin plan. The fragile
one is a place that only just reaches its goal: the same trajectory with the goal moved so the
block ends 49.8 mm from it (threshold 50 mm); the ~1-2 mm a real table moves the block decides.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from franka_icem.cartesian_plan import CartesianPlan, save_plan
from franka_icem.cli import app
from franka_icem.errors import ConfigError
from franka_icem.export.manifest import load_manifest, manifest_path, record_in_manifest
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.replay import ReplayConfig, replay_trajectory
from franka_icem.robustness import (
    FAILURE_KINDS,
    draw_perturbation,
    failure_kinds,
    perturb_scene,
    replay_trial,
    score_robustness,
)
from franka_icem.scene.config import RobustnessEnvelope
from franka_icem.tasks import Episode
from franka_icem.trajectory_io import write_trajectory
from franka_icem.twin import default_twin, parse_twin
from tests import replay_cases as rc

ROOT = Path(__file__).resolve().parents[1]
FRAGILE_GOAL_SHIFT = 0.0517
"""[m] goal moved along x: the good place then ends 49.8 mm from it (threshold 50 mm)."""


@functools.cache
def good() -> tuple[CartesianPlan, JointTrajectory]:
    cfg = rc.twin()
    plan = rc.pick_place_plan(cfg, rc.episode(cfg))
    return plan, rc.trajectory(plan)


def fragile_episode() -> Episode:
    ep = rc.episode(rc.twin())
    return dataclasses.replace(ep, goals=ep.goals + np.array([FRAGILE_GOAL_SHIFT, 0.0, 0.0]))


def _twin_data(extra: str = "") -> dict:
    text = (ROOT / "scenes" / "pick_and_place.toml").read_text() + "\n" + extra
    return tomllib.loads(text)


# --- the envelope --------------------------------------------------------------------------------
def test_the_robustness_table_is_read_with_documented_defaults() -> None:
    assert rc.twin().robustness == RobustnessEnvelope()
    cfg = parse_twin(_twin_data("[robustness]\nobject_position = 0.004\ngripper_delay = 0.1\n"), "t.toml")
    assert cfg.robustness.object_position == 0.004 and cfg.robustness.gripper_delay == 0.1
    assert cfg.robustness.friction == RobustnessEnvelope().friction
    with pytest.raises(ConfigError, match=r"robustness\.frictoin"):
        parse_twin(_twin_data("[robustness]\nfrictoin = 0.1\n"), "t.toml")
    with pytest.raises(ConfigError, match=r"robustness\.mass.*-0\.1.*\[0, 0\.9\]"):
        parse_twin(_twin_data("[robustness]\nmass = -0.1\n"), "t.toml")
    with pytest.raises(ConfigError, match="relative"):
        RobustnessEnvelope(friction=1.0)


def test_draws_are_reproducible_and_inside_the_envelope() -> None:
    cfg = default_twin("stack")
    env = cfg.robustness
    a = draw_perturbation(env, cfg, seed=3, trial=7)
    b = draw_perturbation(env, cfg, seed=3, trial=7)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert a.to_dict() != draw_perturbation(env, cfg, seed=3, trial=8).to_dict()
    assert a.to_dict() != draw_perturbation(env, cfg, seed=4, trial=7).to_dict()
    draws = [draw_perturbation(env, cfg, 0, t) for t in range(200)]
    offset = np.array([d.object_offset for d in draws])
    assert offset.shape == (200, 2, 2) and np.all(np.abs(offset) <= env.object_position)
    assert np.abs(offset).max() > 0.8 * env.object_position  # it does fill the envelope
    assert np.all(np.abs([d.object_yaw for d in draws]) <= env.object_yaw)
    assert np.all(np.abs([d.object_size for d in draws]) <= env.object_size)
    assert np.all(np.abs(np.array([d.object_mass for d in draws]) - 1.0) <= env.mass)
    assert np.all(np.abs(np.array([d.table_friction for d in draws]) - 1.0) <= env.friction)
    assert np.all(np.abs([d.table_height for d in draws]) <= env.table_height)
    delays = np.array([d.gripper_delay for d in draws])
    assert np.all((delays >= 0.0) & (delays <= env.gripper_delay))
    lags = np.array([d.tracking_delay for d in draws])
    assert np.all((lags >= 0) & (lags <= env.tracking_delay + 1e-12))
    assert_allclose(lags * 1000.0, np.round(lags * 1000.0), atol=1e-9)  # whole 1 ms samples


def test_perturb_scene_moves_the_table_with_what_stands_on_it() -> None:
    cfg = default_twin("shelf1")
    ep = _shelf_episode(cfg)
    p = dataclasses.replace(draw_perturbation(cfg.robustness, cfg, 0, 0), table_height=0.002,
                            object_yaw=np.full(cfg.n_objects, 0.03))
    new_cfg, new_ep = perturb_scene(cfg, ep, p)
    assert new_cfg.table.center[2] == pytest.approx(cfg.table.center[2] + 0.002)
    assert cfg.shelf is not None and new_cfg.shelf is not None
    for old, new in zip(cfg.shelf.layers, new_cfg.shelf.layers, strict=True):
        assert new.center[2] == pytest.approx(old.center[2] + 0.002)
    for i, obj in enumerate(new_cfg.objects):
        assert_allclose(obj.size, np.asarray(cfg.objects[i].size) + p.object_size[i])
        assert obj.mass == pytest.approx(cfg.objects[i].mass * p.object_mass[i])
        assert_allclose(new_ep.object_start[i, :2], ep.object_start[i, :2] + p.object_offset[i])
        assert new_ep.object_start[i, 2] == pytest.approx(ep.object_start[i, 2] + 0.002
                                                          + 0.5 * p.object_size[i, 2])
        # turned about z by 0.03 rad: w, z of the unit quaternion of a block that started square
        yaw0 = 2.0 * np.arctan2(ep.object_start[i, 6], ep.object_start[i, 3])
        yaw1 = 2.0 * np.arctan2(new_ep.object_start[i, 6], new_ep.object_start[i, 3])
        assert yaw1 - yaw0 == pytest.approx(0.03)
    assert_allclose(new_ep.goals[:, :2], ep.goals[:, :2])
    assert_allclose(new_ep.goals[:, 2], ep.goals[:, 2] + 0.002)


def _shelf_episode(cfg) -> Episode:  # type: ignore[no-untyped-def]
    from franka_icem.twin import TwinEnv

    return TwinEnv(cfg).reset(0)


def test_a_zero_envelope_is_the_plain_replay() -> None:
    plan, traj = good()
    cfg = dataclasses.replace(rc.twin(), robustness=RobustnessEnvelope(
        object_position=0.0, object_yaw=0.0, object_size=0.0, friction=0.0, mass=0.0, table_height=0.0,
        gripper_delay=0.0, tracking_delay=0.0))
    plain = replay_trajectory(traj, plan, rc.twin())
    trial, _, p = replay_trial(traj, plan, cfg, seed=5, trial=2)
    assert p.gripper_delay == 0.0 and p.table_height == 0.0
    assert trial.passed and plain.passed
    assert_allclose(trial.object_errors, plain.object_errors, atol=1e-9)


# --- the delays in the replay ----------------------------------------------------------------------
def test_tracking_and_gripper_delays_shift_the_replay() -> None:
    plan, traj = good()
    base = replay_trajectory(traj, plan, rc.twin())
    late = replay_trajectory(traj, plan, rc.twin(), ReplayConfig(tracking_delay=0.003, gripper_delay=0.05))
    assert base.recording is not None and late.recording is not None
    # the arm lags its command by 3 ms: the tracking error grows by about 3 ms of motion
    assert late.tcp_tracking_max > base.tcp_tracking_max + 0.5e-3
    # every hand call starts (and is judged) 50 ms later
    for a, b in zip(base.gripper, late.gripper, strict=True):
        assert b.t_start - a.t_start == pytest.approx(0.05, abs=1.5e-3)
        assert b.t_end - a.t_end == pytest.approx(0.05, abs=1.5e-3)
    with pytest.raises(ConfigError, match="gripper_delay"):
        ReplayConfig(gripper_delay=-0.01)


# --- the score -------------------------------------------------------------------------------------
def test_failure_kinds_name_what_went_wrong() -> None:
    plan, traj = good()
    assert failure_kinds(replay_trajectory(traj, plan, rc.twin())) == ()
    shifted = rc.pick_place_plan(rc.twin(), rc.episode(rc.twin()), shift=(0.05, 0.0, 0.0))
    kinds = failure_kinds(replay_trajectory(rc.trajectory(shifted), shifted, rc.twin()))
    assert kinds and set(kinds) <= set(FAILURE_KINDS)
    assert "off_goal" not in kinds or kinds == ("off_goal",)
    nearly = replay_trajectory(traj, plan, rc.twin(), episode=dataclasses.replace(
        rc.episode(rc.twin()), goals=rc.episode(rc.twin()).goals + np.array([0.06, 0.0, 0.0])))
    assert failure_kinds(nearly) == ("off_goal",)


@pytest.mark.slow
def test_a_place_that_only_just_reaches_its_goal_scores_low_a_good_one_high() -> None:
    plan, traj = good()
    cfg = rc.twin()
    fragile = fragile_episode()
    nominal = replay_trajectory(traj, plan, cfg, episode=fragile)
    assert nominal.passed, nominal.summary()  # it does succeed on the exact twin...
    assert 0.045 < nominal.object_errors[0] < 0.05
    low = score_robustness(traj, plan, cfg, trials=12, seed=0, episode=fragile)
    assert low.rate <= 0.75, low.summary()  # ...but not on a table a millimetre off
    assert set(low.failures) == {"off_goal"}
    worst = low.worst
    assert worst is not None and not worst.passed and worst.error_ratio > 1.0
    high = score_robustness(traj, plan, cfg, trials=12, seed=0)
    assert high.rate >= 0.9, high.summary()
    lo, hi = high.interval
    assert lo < high.rate <= hi


def test_the_same_seed_gives_the_same_score_with_any_number_of_workers() -> None:
    plan, traj = good()
    cfg = rc.twin()
    fragile = fragile_episode()

    def trials(report) -> list[dict]:  # type: ignore[no-untyped-def]
        return [{k: v for k, v in r.to_dict().items() if k != "wall_time"} for r in report.results]

    one = score_robustness(traj, plan, cfg, trials=4, seed=11, workers=1, episode=fragile)
    two = score_robustness(traj, plan, cfg, trials=4, seed=11, workers=2, episode=fragile)
    assert two.workers == 2
    assert trials(one) == trials(two)
    assert one.summary()["score"] == two.summary()["score"]
    other = score_robustness(traj, plan, cfg, trials=4, seed=12, workers=1, episode=fragile)
    assert trials(other) != trials(one)
    with pytest.raises(ConfigError, match="trials"):
        score_robustness(traj, plan, cfg, trials=0)
    with pytest.raises(ConfigError, match="workers"):
        score_robustness(traj, plan, cfg, trials=1, workers=-1)


@pytest.mark.slow
def test_the_default_stack_trajectory_scores_high() -> None:
    plan = rc.scripted_twin_plan("stack", 0)
    assert plan.success
    report = score_robustness(rc.trajectory(plan), plan, default_twin("stack"), trials=10, seed=0, workers=2)
    assert report.rate >= 0.9, report.summary()


# --- the CLI and the manifest ------------------------------------------------------------------------
def _exported(tmp_path: Path) -> Path:
    from franka_icem.export.pipeline import export_from_plan

    plan, _ = good()
    plan_path = save_plan(plan, tmp_path / "pp.plan.json")
    return Path(export_from_plan(plan_path, "csv", tmp_path / "pp.csv").files[0])


def test_cli_scores_records_in_the_manifest_and_reproduces_a_trial(tmp_path: Path) -> None:
    csv = _exported(tmp_path)
    runner = CliRunner()
    res = runner.invoke(app, ["robustness", str(csv), "-n", "3", "-j", "1", "--seed", "2", "--json",
                              "--report", str(tmp_path / "rob.json")])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["trials"] == 3 and data["successes"] == 3 and data["score"] == 1.0
    assert data["manifest"] == str(manifest_path(csv))
    assert json.loads((tmp_path / "rob.json").read_text())["results"] == data["results"]
    recorded = load_manifest(manifest_path(csv))["robustness"]
    assert recorded["score"] == 1.0 and recorded["seed"] == 2 and "recorded" in recorded
    assert recorded["worst_trial"]["reproduce"] == f"--seed 2 --trial {recorded['worst_trial']['trial']}"
    # one trial in detail: the same table and outcome as in the run
    res = runner.invoke(app, ["robustness", str(csv), "--seed", "2", "--trial", "1", "--json"])
    assert res.exit_code == 0, res.output
    one = json.loads(res.output)
    assert one["perturbation"] == data["results"][1]["perturbation"]
    assert_allclose(one["object_errors"], data["results"][1]["object_errors"])
    # the table view
    res = runner.invoke(app, ["robustness", str(csv), "-n", "2", "-j", "1", "-q", "--no-record"])
    assert res.exit_code == 0, res.output
    assert "2/2 = 100%" in res.output and "Reproduce with --seed 0 --trial" in res.output
    assert "score recorded" not in res.output


def test_cli_rejects_bad_input(tmp_path: Path) -> None:
    csv = _exported(tmp_path)
    runner = CliRunner()
    for args, needle in ((["--min-score", "1.5"], "--min-score 1.5"),
                         (["--video", str(tmp_path / "v.mp4")], "--trial"),
                         (["-n", "0"], "trials must be an integer in [1, "),
                         (["--trial", "-1"], "--trial -1")):
        res = runner.invoke(app, ["robustness", str(csv), "-q", *args])
        assert res.exit_code == 2, (args, res.output)
        assert needle in res.output, (args, res.output)
    res = runner.invoke(app, ["robustness", str(tmp_path / "missing.csv")])
    assert res.exit_code == 2 and "missing.csv" in res.output


def test_a_score_is_recorded_only_for_the_bytes_the_manifest_lists(tmp_path: Path) -> None:
    csv = _exported(tmp_path)
    assert record_in_manifest(csv, "robustness", {"score": 0.5}) == manifest_path(csv)
    before = manifest_path(csv).read_text()
    other = tmp_path / "other.csv"
    write_trajectory(good()[1], other, "csv")
    assert record_in_manifest(other, "robustness", {"score": 1.0}) is None  # no manifest
    csv.write_text(csv.read_text() + "\n")  # edited after the export: not the listed bytes
    assert record_in_manifest(csv, "robustness", {"score": 1.0}) is None
    assert manifest_path(csv).read_text() == before


def test_the_envelope_is_not_part_of_the_scene_a_plan_was_made_in(tmp_path: Path) -> None:
    """A plan recorded before the [robustness] table existed (or with another envelope) still
    replays in its twin file, and a recorded twin keeps its envelope."""
    from franka_icem.replay import twin_for_plan
    from franka_icem.replay.sources import twin_from_record

    plan, _ = good()
    twin = rc.twin()
    record = json.loads(json.dumps(dataclasses.asdict(twin), default=str))
    old = dict(record)
    old.pop("robustness")
    old_plan = dataclasses.replace(plan, metadata={**plan.metadata, "twin": old})
    _, path, notes = twin_for_plan(old_plan)
    assert path == twin.source and not any("differs" in n for n in notes), notes
    record["robustness"]["gripper_delay"] = 0.2
    assert twin_from_record(record).robustness.gripper_delay == 0.2
    assert twin_from_record(old).robustness == RobustnessEnvelope()


def test_pipeline_scores_records_and_plans_again_below_min_robustness(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``pipeline --robustness N --min-robustness R``: the passing trajectory is scored and the
    score recorded in its manifest; an attempt below R fails at "robustness" and the next one
    plans again. The first attempt's score is made 0 here (a reach trajectory is robust)."""
    import franka_icem.robustness as robustness
    from franka_icem.pipeline import PipelineConfig, run_pipeline
    from franka_icem.plan_task import TaskPlanConfig

    real = robustness.score_file
    calls: list[Path] = []

    def first_fails(path, **kwargs):  # type: ignore[no-untyped-def]
        report = real(path, **kwargs)
        calls.append(Path(path))
        if len(calls) == 1:
            failed = tuple(dataclasses.replace(r, passed=False, kinds=("off_goal",)) for r in report.results)
            report = dataclasses.replace(report, results=failed)
        return report

    monkeypatch.setattr(robustness, "score_file", first_fails)
    result = run_pipeline(TaskPlanConfig(task="reach", seed=1), PipelineConfig(
        out_dir=tmp_path, video=False, plots=False, attempts=2, robustness=2, min_robustness=0.9,
        robustness_workers=1))
    assert [p.name for p in calls] == ["reach_seed1.csv", "reach_seed1_try2.csv"]
    assert result.attempt == 2 and result.passed and result.failed_stage is None
    assert "failed at robustness: score 0/2 below 90%" in result.earlier[0]
    assert result.robustness is not None and result.robustness.rate == 1.0
    assert load_manifest(manifest_path(tmp_path / "reach_seed1_try2.csv"))["robustness"]["score"] == 1.0
    assert load_manifest(manifest_path(tmp_path / "reach_seed1.csv"))["robustness"]["score"] == 0.0  # kept
    with pytest.raises(ConfigError, match="min_robustness needs robustness trials"):
        PipelineConfig(out_dir=tmp_path, min_robustness=0.5)
    runner = CliRunner()
    res = runner.invoke(app, ["pipeline", "--task", "reach", "--min-robustness", "0.5", "-o", str(tmp_path)])
    assert res.exit_code == 2 and "--robustness N" in res.output
