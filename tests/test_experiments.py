"""Experiments: grid definitions, the parallel runner, resuming, the results file, Ray, the report."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from franka_icem.cli import app
from franka_icem.errors import ConfigError
from franka_icem.experiments import (
    COLUMNS,
    ExperimentSpec,
    ResultsFile,
    ResultsFileError,
    RunnerConfig,
    aggregate,
    cells_from_rows,
    experiment_from_dict,
    load_experiment,
    parse_seeds,
    read_results,
    run_episode,
    run_experiment,
    wilson_interval,
    write_report,
)
from franka_icem.experiments.episode import episode_row
from franka_icem.experiments.figures import FIGURES
from franka_icem.experiments.options import ExperimentOptions, prepare_experiment
from franka_icem.experiments.results import rewrite_results
from franka_icem.paths import project_root

ROOT = Path(__file__).resolve().parent.parent
DEFINITIONS = ROOT / "docs" / "experiments"
runner = CliRunner()

# A tiny grid: 2 tasks x 2 planners x 2 seeds, a few short control steps each.
TINY: dict[str, Any] = {
    "name": "tiny", "task": ["reach", "push"], "planner": ["icem", "cem"], "seeds": "0-1",
    "samples": 16, "elites": 4, "horizon": 5, "max_steps": 4,
}
OUTCOME = ("status", "success", "steps", "first_success_step", "final_error_max_m", "final_errors_m",
           "physics_steps", "rollouts")


def _outcomes(path: Path) -> dict[str, tuple[str, ...]]:
    return {r["episode_id"]: tuple(r[k] for k in OUTCOME) for r in read_results(path)}


@pytest.fixture(scope="module")
def tiny_local(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny grid run once on the local pool (2 workers x 1 thread)."""
    path = tmp_path_factory.mktemp("tiny") / "results.csv"
    summary = run_experiment(experiment_from_dict(TINY).episodes(), path, RunnerConfig(workers=2, threads=1))
    assert summary.ran == 8 and summary.errors == 0
    return path


# --- grid definitions ----------------------------------------------------------------------------

def test_parse_seeds() -> None:
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("0-2, 7,9") == (0, 1, 2, 7, 9)
    assert parse_seeds(3) == (3,)
    assert parse_seeds([5, 1]) == (5, 1)
    for bad, match in (("4-2", "end is below the start"), ("a-b", "bad seed range"), ("-1", "bad seed range"),
                       ([], "name no seed"), ("1,1", "repeat a seed"), (True, "must be integers"),
                       ([-2], ">= 0")):
        with pytest.raises(ConfigError, match=match):
            parse_seeds(bad)


def test_cartesian_grid_cells_and_per_task_tables(tmp_path: Path) -> None:
    spec_file = tmp_path / "exp.toml"
    spec_file.write_text("""
name = "demo"
seeds = "0-2"
task = ["stack", "slide"]
samples = [40, 100]
max_steps = { stack = 150, slide = 50 }
transfer_from = { stack = "pick_and_place", slide = "push" }

[settings]
iterations = 2

[[cell]]
planner = "icem"
reward = "dense"
label = "iCEM N={samples}"

[[cell]]
task = "stack"
planner = "icem-tl"
reward = ["staged", "redesigned"]
label = "{planner_name} {reward}"
[cell.settings.transfer]
alignment = "clamp"
""")
    eps = load_experiment(spec_file).episodes()
    # cell 1: 2 tasks x 2 sample sizes x 3 seeds; cell 2: stack x 2 samples x 2 rewards x 3 seeds
    assert len(eps) == 12 + 12
    assert len({e.episode_id for e in eps}) == len(eps)
    first = eps[0]
    assert (first.task, first.planner, first.reward, first.transfer_from) == ("stack", "icem", "dense", None)
    assert first.max_steps == 150 and first.config.iterations == 2 and first.label == "iCEM N=40"
    slide = [e for e in eps if e.task == "slide"]
    assert {e.max_steps for e in slide} == {50}
    tl = [e for e in eps if e.planner == "icem-tl"]
    assert {e.transfer_from for e in tl} == {"pick_and_place"}
    assert {e.config.transfer.alignment for e in tl} == {"clamp"}
    assert {e.config.transfer.alignment for e in eps if e.planner == "icem"} == {"stop"}
    assert {e.label for e in tl} == {"iCEM+TL staged", "iCEM+TL redesigned"}
    # seeds differ only in the seed: same cell, different episodes
    assert eps[0].cell_id == eps[1].cell_id and eps[0].episode_id != eps[1].episode_id


def test_episode_id_is_the_configuration(tmp_path: Path) -> None:
    a = experiment_from_dict(TINY).episodes()
    b = experiment_from_dict({**TINY, "name": "renamed", "label": "another label"}).episodes()
    assert [e.episode_id for e in a] == [e.episode_id for e in b]  # name and label are not identity
    assert a[0].with_threads(2).episode_id == a[0].episode_id      # neither is the thread count
    c = experiment_from_dict({**TINY, "horizon": 6}).episodes()
    assert not {e.episode_id for e in a} & {e.episode_id for e in c}
    # an edited twin file makes new episodes
    twin = tmp_path / "push.toml"
    shutil.copy(project_root() / "scenes" / "push.toml", twin)
    one = {"name": "t", "task": "push", "twin": str(twin)}
    before = experiment_from_dict(one).episodes()[0]
    twin.write_text(twin.read_text() + "\n# edited\n")
    after = experiment_from_dict(one).episodes()[0]
    assert before.episode_id != after.episode_id


def test_reference_options_in_experiment_files() -> None:
    """``[settings]`` takes the reference's options and the ``reference`` preset (on top of the
    task's defaults); at their defaults the new options leave an episode's id as it was."""
    one = {"name": "r", "task": "slide", "seeds": 0}
    plain = experiment_from_dict(one).episodes()[0]
    ref = experiment_from_dict({**one, "settings": {"preset": "reference"}}).episodes()[0]
    assert ref.config == plain.config.with_preset("reference")
    assert ref.config.robust_trials == plain.config.robust_trials == 4  # the task's default stays
    assert ref.episode_id != plain.episode_id
    explicit = experiment_from_dict({**one, "settings": {  # slide's defaults (scaled since session 11)
        "noise_normalisation": "unit", "fraction_elites_kept": 1.0,
        "transfer": {"elite_split_mode": "scaled"}}}).episodes()[0]
    assert explicit.episode_id == plain.episode_id
    assert set(plain.identity()["planner_config"]) == {
        "samples", "elites", "iterations", "horizon", "momentum", "init_std", "noise_beta",
        "population_decay", "fraction_elites_reused", "keep_elites", "shift_elites", "use_mean_actions",
        "shift_mean", "reset_std", "execute_best", "robust_trials", "robust_score", "robust_quantile",
        "transfer"}  # the keys episode ids hashed before issue 17
    assert set(plain.identity()["planner_config"]["transfer"]) == {  # + slide's non-default split mode
        "num_transferred", "elite_split", "init_distribution", "alignment", "std_floor", "elite_split_mode"}
    with pytest.raises(ConfigError, match=r"'settings\.preset' = 'fast' is invalid; valid choices: refer"):
        experiment_from_dict({**one, "settings": {"preset": "fast"}}).episodes()


def test_duplicates_are_kept_once_and_label_conflicts_fail() -> None:
    eps = experiment_from_dict({"name": "d", "task": "push", "planner": ["icem", "icem-tl"],
                                "transfer_from": ["push", "pick_and_place"]}).episodes()
    assert [(e.planner, e.transfer_from) for e in eps] == [
        ("icem", None), ("icem-tl", "push"), ("icem-tl", "pick_and_place")]
    with pytest.raises(ConfigError, match="already in the grid under the label 'A'"):
        experiment_from_dict({"name": "d", "task": "push",
                              "cell": [{"label": "A"}, {"label": "B"}]}).episodes()


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"task": "juggle"}, "unknown task 'juggle'; valid: reach, push"),
        ({"task": "push", "planner": "ppo"}, "unknown planner 'ppo'; valid: rs, cem, icem, icem-tl"),
        ({"task": "push", "reward": "staged"}, "no reward kind 'staged'; valid kinds: dense, sparse, shaped"),
        ({"task": "push", "samples": 4, "elites": 10}, "elites .10. must not exceed samples .4."),
        ({"task": "push", "colour": "red"}, "the experiment: unknown field 'colour'; valid fields: cell, "),
        ({"task": "push", "cell": [{"seed": 1}]},
         r"unknown key 'seed' in experiment 'x' \[\[cell\]\] 1; valid"),
        ({"task": "push", "settings": {"samplez": 3}},
         r"unknown field 'settings\.samplez'; valid fields of 'settings': elites"),
        ({"task": "push", "planner": "icem-tl", "transfer_from": "juggle"},
         "no transfer library for 'juggle'"),
        ({"task": ["push", "stack"], "max_steps": {"push": 50}}, "max_steps has no entry for task 'stack'"),
        ({"task": "push", "max_steps": {"juggle": 5}}, "max_steps names unknown task 'juggle'"),
        ({"task": "push", "samples": []}, "samples is an empty list"),
        ({"task": "push", "samples": "40"}, "samples must be an integer or a list of integers"),
        ({"task": "push", "label": "{colour}"}, "unknown placeholder"),
        ({"task": "push", "mode": "train"}, "unknown mode 'train'; valid: plan, pipeline"),
        ({}, "no task given"),
    ],
)
def test_bad_definitions(data: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        experiment_from_dict({"name": "x", **data}).episodes()


def test_shipped_definitions_expand_with_bounded_episodes() -> None:
    expected = {"main_result": 140, "ablation_upstream": 70, "ablation_tl_rr": 120, "ablation_samples": 60,
                "ablation_elites": 60, "shelf2_transfer": 20, "pipeline_all_tasks": 80,
                "robust_planning_stack": 10, "fetch_benchmark": 100, "matched_transfer": 120,
                "rr_horizon": 6}
    found = {p.stem: p for p in DEFINITIONS.glob("*.toml")}
    if importlib.util.find_spec("gymnasium_robotics") is None:  # the fetch extra is not installed
        del expected["fetch_benchmark"], found["fetch_benchmark"]
    assert set(found) == set(expected)
    for name, path in found.items():
        spec = load_experiment(path)
        eps = spec.episodes()
        assert spec.name == name and len(eps) == expected[name], name
        for e in eps:  # no failing episode may run to the 1000-1500 step defaults of the long tasks
            assert e.max_steps <= 400, (name, e.task, e.max_steps)
    pipeline = load_experiment(found["pipeline_all_tasks"]).episodes()
    assert {e.mode for e in pipeline} == {"pipeline"}
    assert len({e.task for e in pipeline}) == 8 and {e.seed for e in pipeline} == set(range(10))


# --- running -------------------------------------------------------------------------------------

def test_tiny_grid_runs_locally_and_resumes_to_nothing(tiny_local: Path) -> None:
    rows = read_results(tiny_local)
    eps = experiment_from_dict(TINY).episodes()
    assert len(rows) == 8
    assert {r["episode_id"] for r in rows} == {e.episode_id for e in eps}
    for r in rows:
        assert r["status"] == "ok" and r["error"] == ""
        assert r["success"] in ("true", "false")
        assert 1 <= int(r["steps"]) <= 4 and r["threads"] == "1"
        errors = json.loads(r["final_errors_m"])
        assert math.isclose(max(errors), float(r["final_error_max_m"]))
        assert int(r["physics_steps"]) > 0 and float(r["wall_time_s"]) > 0
        cfg = json.loads(r["config_json"])
        assert cfg["task"] == r["task"] and cfg["planner_config"]["samples"] == 16
        assert json.loads(r["versions_json"])["mujoco"]
    assert {(r["task"], r["planner"]) for r in rows} == {
        (t, p) for t in ("reach", "push") for p in ("icem", "cem")}
    again = run_experiment(eps, tiny_local, RunnerConfig(workers=2, threads=1))
    assert again.ran == 0 and again.skipped == 8
    assert len(read_results(tiny_local)) == 8


def test_results_do_not_depend_on_the_thread_count() -> None:
    # the episode id leaves the thread count out; this is why that is right
    data = {**TINY, "task": "push", "planner": "icem", "seeds": 3, "max_steps": 3}
    spec = experiment_from_dict(data).episodes()[0]
    one = run_episode(spec.with_threads(1))
    two = run_episode(spec.with_threads(2))
    assert one["status"] == two["status"] == "ok"
    for key in OUTCOME:
        assert one[key] == two[key], key


def test_interrupted_run_resumes_exactly(tmp_path: Path) -> None:
    path = tmp_path / "results.csv"
    eps = experiment_from_dict(TINY).episodes()

    class Stop(Exception):
        pass

    def stop_after_three(row: dict[str, Any], progress: Any) -> None:
        if progress.finished == 3:
            raise Stop

    with pytest.raises(Stop):
        run_experiment(eps, path, RunnerConfig(workers=2, threads=1), on_row=stop_after_three)
    before = path.read_text()
    assert len(read_results(path)) == 3
    summary = run_experiment(eps, path, RunnerConfig(workers=2, threads=1))
    assert summary.ran == 5 and summary.skipped == 3
    after = path.read_text()
    assert after.startswith(before)  # rows written before the interruption are unchanged
    ids = [r["episode_id"] for r in read_results(path)]
    assert sorted(ids) == sorted(e.episode_id for e in eps)  # each once: none lost, none repeated


def test_killed_run_with_a_torn_line_resumes_exactly(tmp_path: Path) -> None:
    spec = tmp_path / "grid.toml"
    spec.write_text('name = "kill"\ntask = "push"\nplanner = ["icem", "cem"]\nseeds = "0-5"\n'
                    "samples = 16\nelites = 4\nhorizon = 5\nmax_steps = 8\n")
    path = tmp_path / "results.csv"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "franka_icem", "experiment", str(spec), "-o", str(path), "--workers", "2",
         "--threads", "1", "--quiet"],
        cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists() and path.read_text().count("\n") >= 3:  # header + 2 rows
                break
            time.sleep(0.01)
        assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read()!r}"
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its pool workers
    finally:
        proc.wait(timeout=30)
        assert proc.stderr is not None
        proc.stderr.close()
    written = read_results(path)
    assert 2 <= len(written) < 12
    before = path.read_text()
    with open(path, "a") as fh:  # what a kill in the middle of a write leaves
        fh.write(before.splitlines()[1][:40])
    assert len(read_results(path)) == len(written)  # the torn line is not a row

    summary = run_experiment(load_experiment(spec).episodes(), path, RunnerConfig(workers=2, threads=1))
    assert summary.ran == 12 - len(written)
    after = path.read_text()
    assert after.startswith(before) and after.count("\n") == 13
    ids = [r["episode_id"] for r in read_results(path)]
    assert len(ids) == len(set(ids)) == 12


def test_an_episode_that_raises_is_an_error_row(tmp_path: Path) -> None:
    library = tmp_path / "push_copy.npz"
    shutil.copy(ROOT / "trajectories" / "transfer" / "push.npz", library)
    eps = experiment_from_dict({**TINY, "task": "push", "planner": ["icem-tl", "icem"], "seeds": 0,
                                "transfer_from": str(library)}).episodes()
    library.unlink()  # the episode fails when it loads its library; the other one still runs
    path = tmp_path / "results.csv"
    summary = run_experiment(eps, path, RunnerConfig(workers=1, threads=1))
    assert summary.ran == 2 and summary.errors == 1
    rows = {r["planner"]: r for r in read_results(path)}
    assert rows["icem-tl"]["status"] == "error" and rows["icem-tl"]["success"] == ""
    assert "ConfigError: transfer library file" in rows["icem-tl"]["error"]
    assert "does not exist" in rows["icem-tl"]["error"]
    assert rows["icem"]["status"] == "ok"
    # error rows are kept on resume, unless asked to retry them
    assert run_experiment(eps, path, RunnerConfig(workers=1, threads=1)).ran == 0
    assert run_experiment(eps, path, RunnerConfig(workers=1, threads=1, retry_errors=True)).ran == 1
    (cell,) = [c for c in aggregate(path) if c.planner == "icem-tl"]
    assert cell.n == 0 and cell.errors == 1  # still failing: the latest rows are both errors


def test_pipeline_episode_records_the_fr3_replay(tmp_path: Path) -> None:
    eps = experiment_from_dict({"name": "pipe", "mode": "pipeline", "task": "reach", "seeds": 0}).episodes()
    path = tmp_path / "results.csv"
    run_experiment(eps, path, RunnerConfig(workers=1, threads=1))
    (row,) = read_results(path)
    assert row["status"] == "ok", row["error"]
    assert row["success"] == "true" and row["validated"] == "true" and row["fr3_success"] == "true"
    assert row["fr3_reasons"] == "" and row["export_error"] == ""
    median, peak = float(row["tcp_tracking_median_m"]), float(row["tcp_tracking_max_m"])
    assert 0 < median <= peak < 0.01
    assert 0 <= float(row["fr3_object_error_max_m"]) < 0.05
    artifacts = Path(row["artifacts"])
    assert artifacts.parent == tmp_path / "results_episodes"
    assert (artifacts / "reach_seed0.plan.json").is_file() and list(artifacts.glob("*.csv"))


def test_ray_gives_the_same_rows_as_the_local_pool(tiny_local: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'franka-icem[cluster]')")
    path = tmp_path / "ray.csv"
    summary = run_experiment(experiment_from_dict(TINY).episodes(), path,
                             RunnerConfig(ray=True, workers=2, threads=1))
    assert summary.ran == 8
    assert _outcomes(path) == _outcomes(tiny_local)


# --- results file --------------------------------------------------------------------------------

def test_results_file_refuses_another_header(tmp_path: Path) -> None:
    path = tmp_path / "other.csv"
    path.write_text("episode_id,success\nabc,true\n")
    with pytest.raises(ResultsFileError, match=r"not a results file of this .* \(missing cell_id"):
        ResultsFile(path)
    with pytest.raises(ResultsFileError, match="not a results file"):
        run_experiment(experiment_from_dict(TINY).episodes(), path)
    assert path.read_text() == "episode_id,success\nabc,true\n"  # left alone


def test_results_file_has_one_writer(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with ResultsFile(path), pytest.raises(ResultsFileError, match="another process is writing to"):
        ResultsFile(path)
    with ResultsFile(path) as again:  # released on close
        assert again.rows == []


def test_rewrite_results_replaces_rows_atomically(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with ResultsFile(path) as out:
        out.append({"episode_id": "a", "cell_id": "c", "status": "ok", "fr3_success": False})
        out.append({"episode_id": "b", "cell_id": "c", "status": "ok", "fr3_success": True})
    rows = [dict(r) for r in read_results(path)]
    rows[0].update({"fr3_success": True, "fr3_reasons": "re-judged\nby replay"})
    rewrite_results(path, rows)
    again = read_results(path)
    assert [r["fr3_success"] for r in again] == ["true", "true"]
    assert again[0]["fr3_reasons"] == "re-judged\\nby replay"  # one line per row
    assert not (tmp_path / "r.csv.tmp").exists()
    with ResultsFile(path) as resumed:  # still a results file
        assert len(resumed.rows) == 2
    with pytest.raises(ResultsFileError, match="unknown column"):
        rewrite_results(path, [{"episode_id": "a", "bogus": 1}])
    assert len(read_results(path)) == 2  # a failed rewrite leaves the file as it was
    assert not (tmp_path / "r.csv.tmp").exists()


def test_results_file_refuses_a_corrupt_row(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with ResultsFile(path) as out:
        out.append({"episode_id": "a", "cell_id": "c", "status": "ok"})
    text = path.read_text()
    path.write_text(text + "x,y\n" + text.splitlines()[1] + "\n")
    with pytest.raises(ResultsFileError, match="line 3 has 2 fields"):
        ResultsFile(path)


def test_parquet_copy_or_a_clear_error(tmp_path: Path, tiny_local: Path) -> None:
    from franka_icem.experiments import write_parquet

    try:
        import pyarrow.parquet as pq
    except ImportError:
        with pytest.raises(ResultsFileError, match="writing Parquet needs pyarrow: pip install pyarrow"):
            write_parquet(tiny_local, tmp_path / "r.parquet")
        return
    table = pq.read_table(write_parquet(tiny_local, tmp_path / "r.parquet"))
    assert table.num_rows == 8 and tuple(table.column_names) == COLUMNS


def test_values_round_trip_one_row_per_line(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with ResultsFile(path) as out:
        out.append({"episode_id": "a", "status": "error", "error": 'Boom: "quoted", two\nlines',
                    "success": False, "wall_time_s": 0.1 + 0.2})
        with pytest.raises(ResultsFileError, match="unknown column"):
            out.append({"episode_id": "b", "colour": "red"})
    assert path.read_text().count("\n") == 2
    (row,) = read_results(path)
    assert row["error"] == 'Boom: "quoted", two\\nlines' and row["success"] == "false"
    assert float(row["wall_time_s"]) == 0.1 + 0.2  # full precision
    assert tuple(row) == COLUMNS


# --- aggregation and report ----------------------------------------------------------------------

def _synthetic(path: Path, data: dict[str, Any], outcome: Any, mode_rows: bool = False) -> None:
    """Rows of every episode of ``data`` with a made-up outcome ``outcome(episode) -> (status, success)``."""
    with ResultsFile(path) as out:
        for e in experiment_from_dict(data).episodes():
            status, success = outcome(e)
            row = {**episode_row(e), "status": status}
            if status == "ok":
                row.update(success=success, steps=20 + e.seed, wall_time_s=float(e.seed + 1),
                           physics_steps=100, final_errors_m="[0.01]", final_error_max_m=0.01,
                           first_success_step=(10 if e.seed == 9 else 15 + e.seed) if success
                           else 4 if e.seed == 4 else "")
                if e.mode == "pipeline":
                    row.update(validated=success, fr3_success=success and e.seed % 2 == 0,
                               tcp_tracking_median_m=0.001 * (e.seed + 1), tcp_tracking_max_m=0.004,
                               fr3_reasons="" if e.seed % 2 == 0 else "TCP tracking: off by 3 mm")
            else:
                row["error"] = "PlanningError: boom"
            out.append(row)


def test_aggregate_success_std_and_wilson_interval(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    data = {"name": "agg", "task": "push", "seeds": "0-9", "max_steps": 50,
            "cell": [{"planner": "icem", "label": "A"},                       # 7 / 10
                     {"planner": "cem", "label": "B", "seeds": "0-4"},        # 0 / 5
                     {"planner": "rs", "label": "C", "seeds": "0-5"}]}        # 5 / 5 + 1 error
    wins = {"A": {0, 1, 2, 4, 5, 7, 9}, "B": set(), "C": {0, 1, 2, 3, 4}}

    def outcome(e: Any) -> tuple[str, bool]:
        if e.label == "C" and e.seed == 5:
            return "error", False
        return "ok", e.seed in wins[e.label]

    _synthetic(path, data, outcome)
    cells = {c.label: c for c in aggregate(path)}
    a, b, c = cells["A"], cells["B"], cells["C"]
    assert (a.n, a.successes, a.errors) == (10, 7, 0)
    np.testing.assert_allclose(a.success_rate, 0.7, atol=1e-12)
    np.testing.assert_allclose(a.success_std, math.sqrt(10 / 9 * 0.7 * 0.3), atol=1e-12)  # 0.48305
    # Wilson 95 %, z = 1.959964: 7/10 -> [0.3968, 0.8922]; 0/5 -> [0, 0.4345]; 5/5 -> [0.5655, 1]
    np.testing.assert_allclose([a.ci_low, a.ci_high], [0.39677, 0.89220], atol=1e-4)
    np.testing.assert_allclose([b.success_rate, b.success_std, b.ci_low, b.ci_high], [0, 0, 0, 0.43449],
                               atol=1e-4)
    assert (c.n, c.successes, c.errors, c.seeds) == (5, 5, 1, (0, 1, 2, 3, 4))
    np.testing.assert_allclose([c.ci_low, c.ci_high], [0.56551, 1.0], atol=1e-4)
    np.testing.assert_allclose(a.steps_mean, np.mean(np.arange(20, 30)), atol=1e-12)
    np.testing.assert_allclose(a.steps_success_mean, np.mean([20 + s for s in wins["A"]]), atol=1e-12)
    np.testing.assert_allclose(c.wall_time_mean_s, 3.0, atol=1e-12)
    assert c.error_messages == ("PlanningError: boom",)
    # A's successes took 20 + seed steps and stopped after settle_steps = 5 more steps in the
    # success test, so it held from step 15 + seed on; seed 9 had been inside it at step 10 too.
    # B failed everywhere, and its seed 4 was inside the test at step 4.
    assert (a.max_steps, a.settle_steps) == (50, 5)
    assert a.success_steps == (15, 16, 17, 19, 20, 22, 24) and b.success_steps == ()
    assert a.first_success_steps == (10, 15, 16, 17, 19, 20, 22) and b.first_success_steps == (4,)
    bounds = [a.success_rate_within(t) for t in (9, 10, 15, 20, 24, 50)]
    np.testing.assert_allclose(bounds, [(0, 0), (0, 0.1), (0.1, 0.2), (0.5, 0.6), (0.7, 0.7), (0.7, 0.7)])
    assert b.success_rate_within(3) == (0.0, 0.0) and b.success_rate_within(5) == (0.0, 0.2)


def test_a_shorter_episode_limit_is_the_long_runs_prefix() -> None:
    # success_rate_within(T) reads a T-step run off a longer one. Check it against real T-step
    # runs of one iCEM+TL episode (here its success test held at step 6, was lost, and held again
    # from step 32 until the episode stopped at 37, settle_steps = 5).
    # rest_time = 0: judged at the last planned step, not after the twin has come to rest
    base = {"name": "limit", "task": "reach", "planner": "icem-tl", "transfer_from": "push", "seeds": "0",
            "samples": 16, "elites": 10, "horizon": 8, "rest_time": 0.0}

    def run(limit: int) -> dict[str, Any]:
        row = run_episode(experiment_from_dict({**base, "max_steps": limit}).episodes()[0].with_threads(1))
        assert row["status"] == "ok", row["error"]
        return row

    long = run(40)
    as_csv = {k: str(v).lower() if isinstance(v, bool) else str(v) for k, v in long.items()}
    (cell,) = cells_from_rows([as_csv])
    assert long["success"] is True and long["steps"] < 40
    first, settled, stop = long["first_success_step"], long["steps"] - 5, long["steps"]
    assert cell.success_steps == (settled,) and cell.first_success_steps == (first,)
    for limit in sorted({first - 1, first, (first + settled) // 2, settled, stop}):
        expected = (0.0, 0.0) if limit < first else (0.0, 1.0) if limit < settled else (1.0, 1.0)
        assert cell.success_rate_within(limit) == expected
        short = run(limit)
        assert expected[0] <= float(short["success"]) <= expected[1], limit
        assert short["steps"] == min(limit, stop)


def test_wilson_interval_against_hand_computed_values() -> None:
    z = 1.959963984540054
    for k, n in ((7, 10), (0, 5), (5, 5), (1, 3), (30, 100)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        np.testing.assert_allclose(wilson_interval(k, n), [max(0.0, centre - half), min(1.0, centre + half)],
                                   atol=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError, match="successes must lie in"):
        wilson_interval(4, 3)


def _figure_results(path: Path) -> None:
    """Synthetic rows with every comparison the figures look for."""
    base = {"seeds": "0-3", "samples": 40, "elites": 20}
    cells = [
        # planner comparison (and TL/RR on stack): stack, slide
        {"task": ["stack", "slide"], "planner": ["rs", "cem", "icem"], "reward": "dense"},
        {"task": "slide", "planner": "icem-tl", "transfer_from": "push", "reward": "dense"},
        {"task": "stack", "planner": "icem-tl", "transfer_from": "pick_and_place", "reward": "staged"},
        # TL/RR on shelf2
        {"task": "shelf2", "planner": ["icem", "icem-tl"], "reward": ["dense", "staged"],
         "transfer_from": "shelf1", "max_steps": 20},
        # upstream ablation on stack (its own reward, so it does not join the sets above)
        {"task": "stack", "planner": ["icem", "icem-tl"], "reward": "redesigned",
         "transfer_from": ["pick_and_place", "push", "slide"]},
        # sample and elite sizes
        {"task": "slide", "planner": "icem-tl", "transfer_from": "push", "samples": [100, 300],
         "max_steps": 30},
        {"task": "slide", "planner": "icem-tl", "transfer_from": "push", "samples": 300, "elites": [10, 40],
         "max_steps": 30},
    ]
    rng = np.random.default_rng(0)
    _synthetic(path, {"name": "fig", "max_steps": 10, **base, "cell": cells},
               lambda e: ("ok", bool(rng.random() < 0.5)))
    _synthetic(path, {"name": "pipe", "mode": "pipeline", "task": ["reach", "push"], "seeds": "0-3"},
               lambda e: ("ok", True))


def test_report_draws_every_figure_and_writes_tables(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    _figure_results(path)
    result = write_report(path, tmp_path / "report")
    names = {p.name for p in result.figures}
    extra = {"pipeline_success.png", "success_by_episode_length.png"}
    assert names == {spec.filename for spec in FIGURES} | extra
    for fig in result.figures:
        data = fig.read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000
    md = result.markdown.read_text()
    assert "Wilson" in md and "| fig | stack |" in md and "## Pipeline" in md
    assert "TCP tracking (2)" in md  # failure kinds counted: seeds 1 and 3 of each pipeline cell
    for name in names:
        assert f"({name})" in md
    agg = result.aggregate_csv.read_text().splitlines()
    assert agg[0].startswith("cell_id,experiment,label") and len(agg) == 1 + len(result.cells)
    (reach,) = [c for c in result.cells if c.task == "reach"]
    assert (reach.pipeline_n, reach.validated, reach.fr3_successes) == (4, 4, 2)
    np.testing.assert_allclose(reach.tcp_tracking_median_m, 0.0025, atol=1e-12)  # median of 1, 2, 3, 4 mm


def test_report_draws_only_the_figures_its_cells_support(tmp_path: Path, tiny_local: Path) -> None:
    result = write_report(tiny_local, tmp_path / "report")
    assert [p.name for p in result.figures] == ["success_by_planner.png", "success_by_episode_length.png"]


# --- CLI -----------------------------------------------------------------------------------------

def test_cli_dry_run_lists_episodes_and_what_is_done(tiny_local: Path) -> None:
    args = ["experiment", "-o", str(tiny_local), "--task", "reach,push", "--planner", "icem",
            "--planner", "cem", "--samples", "16", "--elites", "4", "--horizon", "5", "--max-steps", "4",
            "--name", "tiny"]
    res = runner.invoke(app, [*args, "--seeds", "0-2", "--dry-run"])
    assert res.exit_code == 0, res.output
    assert "12 episodes, 8 already in" in res.output and "4 to run" in res.output
    assert res.output.count("pending") == 4 + 1 and "8 of 12 done, 4 pending" in res.output
    assert len(read_results(tiny_local)) == 8  # a dry run writes nothing


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--task", "juggle"], "unknown task 'juggle'; valid: reach, push"),
        (["--task", "push", "--planner", "ppo"], "unknown planner 'ppo'"),
        (["--task", "push", "--seeds", "3-1"], "end is below the start"),
        (["--task", "push", "--set", "samplez=3"],
         "--set: unknown field 'planner.samplez'; valid fields of 'planner': elites"),
        (["--task", "push", "--mode", "train"], "unknown mode 'train'"),
        (["--task", "push", "--start-method", "fork"], "unknown start method 'fork'"),
        ([], "give an experiment file or at least --task"),
    ],
)
def test_cli_bad_input(tmp_path: Path, args: list[str], match: str) -> None:
    res = runner.invoke(app, ["experiment", "-o", str(tmp_path / "r.csv"), *args, "--dry-run"])
    assert res.exit_code == 2
    assert match in " ".join(res.output.split())


def test_cli_spec_with_unknown_key(tmp_path: Path) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text('task = "push"\nsamples = 16\nseedz = "0-3"\n')
    res = runner.invoke(app, ["experiment", str(spec), "-o", str(tmp_path / "r.csv"), "--dry-run"])
    assert res.exit_code == 2
    assert "bad.toml: unknown field 'seedz'; valid fields: cell," in " ".join(res.output.split())


def test_cli_report(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    _figure_results(path)
    res = runner.invoke(app, ["report", str(path), "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "report.md").is_file() and (tmp_path / "out" / "aggregate.csv").is_file()
    assert (tmp_path / "out" / "sample_size.png").is_file()
    res = runner.invoke(app, ["report", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "out")])
    assert res.exit_code == 2 and "does not exist" in res.output


def test_experiment_spec_overrides_replace_keys_everywhere() -> None:
    spec = ExperimentSpec(name="o", base={"task": "push", "samples": 40},
                          cells=({"planner": "icem", "samples": 100}, {"planner": "cem"}))
    eps = spec.with_overrides(samples=16, seeds="0-1", settings={"horizon": 7}).episodes()
    assert {e.config.samples for e in eps} == {16} and {e.config.horizon for e in eps} == {7}
    assert len(eps) == 4


def test_task_override_narrows_cells_that_name_their_own_tasks() -> None:
    """``--task slide`` on a definition whose cells name tasks keeps each cell's slide part and
    drops cells without slide, instead of forcing slide into cells meant for other tasks."""
    spec = ExperimentSpec(name="n", base={"task": ["push", "slide"], "seeds": "0"},
                          cells=({"planner": "icem"},
                                 {"task": ["push", "slide"], "planner": "cem"},
                                 {"task": "push", "planner": "rs"}))
    eps = spec.with_overrides(task="slide").episodes()
    assert sorted((e.task, e.planner) for e in eps) == [("slide", "cem"), ("slide", "icem")]
    with pytest.raises(ConfigError, match="no cell runs task"):
        ExperimentSpec(name="n", base={"seeds": "0"},
                       cells=({"task": "push", "planner": "rs"},)).with_overrides(task="slide")


def test_prepare_experiment_from_options(tmp_path: Path) -> None:
    """The experiment command's options as a library call: grid, runner settings and run plan,
    with the command's checks and messages."""
    out = tmp_path / "r.csv"
    prepared = prepare_experiment(out, None, ExperimentOptions(
        tasks=("reach",), planners=("icem", "cem"), seeds="0-1", max_steps=(5,), workers=1, threads=1))
    assert prepared.spec.name == "r"
    assert [(e.planner, e.seed, e.max_steps) for e in prepared.episodes] == [
        ("icem", 0, 5), ("icem", 1, 5), ("cem", 0, 5), ("cem", 1, 5)]
    assert len(prepared.plan.pending) == 4 and prepared.plan.done == 0
    assert prepared.config.workers == 1
    with pytest.raises(ConfigError, match="give an experiment file or at least --task"):
        prepare_experiment(out, None, ExperimentOptions())
    with pytest.raises(ConfigError, match="not both"):
        prepare_experiment(out, None, ExperimentOptions(tasks=("reach",), ray=True, ray_address="auto"))
