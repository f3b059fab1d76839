"""Tests of franka_icem.experiments.comparisons and the report's Comparisons section."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats as sps
from typer.testing import CliRunner

from franka_icem.cli import app
from franka_icem.errors import ConfigError
from franka_icem.experiments import (
    ResultsFile,
    aggregate,
    compare_cells,
    compare_with_references,
    experiment_from_dict,
    reference_cells,
    write_report,
)
from franka_icem.experiments.episode import episode_row
from franka_icem.stats import hodges_lehmann, newcombe_interval

# Cell A (icem) succeeds on seeds 0-7, cell B (cem) on seeds 0-1, both run seeds 0-9 (paired);
# cell D (icem-tl) runs seeds 20-22 only (unpaired with both). A success on seed s takes 20 + s
# steps in A and 30 + s in B, i.e. its success test held from step 15 + s / 25 + s on
# (settle_steps = 5); a failure counts as max_steps + 1 = 51.
WINS = {"A": set(range(8)), "B": {0, 1}, "D": {20}}
PLAN: dict[str, Any] = {
    "name": "cmp", "task": "push", "max_steps": 50,
    "cell": [{"planner": "icem", "label": "A", "seeds": "0-9"},
             {"planner": "cem", "label": "B", "seeds": "0-9"},
             {"planner": "icem-tl", "transfer_from": "push", "label": "D", "seeds": "20-22"}],
}
# a pipeline pair on reach: twin success everywhere, FR3 success on every seed of P, seed 0 of Q
PIPE: dict[str, Any] = {
    "name": "cmp_pipe", "mode": "pipeline", "task": "reach", "seeds": "0-3", "max_steps": 50,
    "cell": [{"planner": "cem", "label": "Q"}, {"planner": "icem", "label": "P"}],
}


def _write(path: Path) -> None:
    with ResultsFile(path) as out:
        for e in experiment_from_dict(PLAN).episodes():
            won = e.seed in WINS[e.label]
            steps = (20 if e.label == "A" else 30) + e.seed if won else 50
            out.append({**episode_row(e), "status": "ok", "success": won, "steps": steps,
                        "wall_time_s": 1.0, "physics_steps": 100})
        for e in experiment_from_dict(PIPE).episodes():
            fr3 = e.label == "P" or e.seed == 0
            out.append({**episode_row(e), "status": "ok", "success": True, "steps": 10 + e.seed,
                        "wall_time_s": 1.0, "physics_steps": 100, "validated": True, "fr3_success": fr3})


@pytest.fixture()
def results(tmp_path: Path) -> Path:
    path = tmp_path / "results.csv"
    _write(path)
    return path


def _differences() -> np.ndarray:
    """A's steps to success minus B's, seeds 0-9."""
    a = [15 + s if s in WINS["A"] else 51 for s in range(10)]
    b = [25 + s if s in WINS["B"] else 51 for s in range(10)]
    return np.array(a, dtype=float) - np.array(b, dtype=float)


def test_paired_comparison_against_scipy(results: Path) -> None:
    cells = {c.label: c for c in aggregate(results)}
    assert [o.seed for o in cells["A"].outcomes] == list(range(10))
    assert cells["A"].outcomes[3].success_step == 18 and cells["A"].outcomes[9].success_step is None
    c = compare_cells(cells["A"], cells["B"])
    assert (c.n, c.successes, c.reference_n, c.reference_successes) == (10, 8, 10, 2)
    assert (c.shared_seeds, c.only_cell, c.only_reference, c.paired) == (10, 6, 0, True)
    np.testing.assert_allclose(c.rate_difference, 0.6, atol=1e-12)
    np.testing.assert_allclose([c.rate_difference_low, c.rate_difference_high],
                               newcombe_interval(8, 10, 2, 10), atol=1e-12)
    np.testing.assert_allclose(c.fisher_p, sps.fisher_exact([[8, 2], [2, 8]]).pvalue, rtol=1e-12)  # 0.0230
    np.testing.assert_allclose(c.mcnemar_p, 0.03125, rtol=1e-12)  # 6 vs 0 discordant
    d = _differences()
    assert list(d) == [-10, -10, -34, -33, -32, -31, -30, -29, 0, 0]
    np.testing.assert_allclose(c.wilcoxon_p, sps.wilcoxon(d[d != 0]).pvalue, rtol=1e-12)
    np.testing.assert_allclose(c.sign_p, 2 / 2**8, rtol=1e-12)  # 0 of 8 non-zero differences positive
    assert c.rank_biserial == -1.0
    walsh = [(x + y) / 2 for i, x in enumerate(d) for y in d[i:]]
    np.testing.assert_allclose(c.steps_difference, np.median(walsh), atol=1e-12)
    np.testing.assert_allclose([c.steps_difference, c.steps_difference_low, c.steps_difference_high],
                               hodges_lehmann(d))
    # the other way round: differences change sign, p-values do not
    r = compare_cells(cells["B"], cells["A"])
    assert (r.only_cell, r.only_reference, r.rank_biserial) == (0, 6, 1.0)
    np.testing.assert_allclose([r.fisher_p, r.mcnemar_p, r.wilcoxon_p],
                               [c.fisher_p, c.mcnemar_p, c.wilcoxon_p], rtol=1e-12)
    np.testing.assert_allclose(r.steps_difference, -c.steps_difference, atol=1e-12)


def test_unpaired_and_pipeline_comparisons(results: Path) -> None:
    cells = {c.label: c for c in aggregate(results)}
    u = compare_cells(cells["D"], cells["A"])
    assert not u.paired and u.shared_seeds == 0
    assert u.mcnemar_p is None and u.wilcoxon_p is None and u.sign_p is None
    assert math.isnan(u.steps_difference) and math.isnan(u.rank_biserial)
    np.testing.assert_allclose(u.fisher_p, sps.fisher_exact([[1, 2], [8, 2]]).pvalue, rtol=1e-12)
    twin = compare_cells(cells["P"], cells["Q"], "twin")
    fr3 = compare_cells(cells["P"], cells["Q"], "fr3")
    assert (twin.successes, twin.reference_successes, twin.fisher_p, twin.mcnemar_p) == (4, 4, 1.0, 1.0)
    assert (fr3.successes, fr3.reference_successes, fr3.only_cell, fr3.only_reference) == (4, 1, 3, 0)
    np.testing.assert_allclose(fr3.mcnemar_p, 0.25, rtol=1e-12)  # 3 vs 0 discordant: 2 / 8
    with pytest.raises(ConfigError, match="unknown success measure 'video'; valid: twin, fr3"):
        compare_cells(cells["P"], cells["Q"], "video")


def test_reference_cells_and_baseline(results: Path) -> None:
    cells = aggregate(results)
    # default: each group's first cell in the report's order (experiment, task, mode, then
    # planners rs, cem, icem, icem-tl)
    assert [c.label for c in cells] == ["B", "A", "D", "Q", "P"]
    refs = {key[1]: c.label for key, c in reference_cells(cells).items()}
    assert refs == {"reach": "Q", "push": "B"}
    assert [(c.label, c.reference_label, c.measure) for c in compare_with_references(cells)] == [
        ("A", "B", "twin"), ("D", "B", "twin"), ("P", "Q", "twin"), ("P", "Q", "fr3")]
    # by label, else by planner; a group without a match keeps its first cell
    assert {k[1]: c.label for k, c in reference_cells(cells, "A").items()} == {"reach": "Q", "push": "A"}
    assert {k[1]: c.label for k, c in reference_cells(cells, "icem").items()} == {"reach": "P", "push": "A"}
    with pytest.raises(ConfigError, match="baseline 'iCEM' is no cell's label or planner; "
                                          "labels: 'B', 'A', 'D', 'Q', 'P'; planners: cem, icem, icem-tl"):
        reference_cells(cells, "iCEM")


def test_report_writes_comparisons(results: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    report = write_report(results, out, figures=False, baseline="A")
    assert report.comparisons_csv == out / "comparisons.csv"
    md = report.markdown.read_text()
    assert "## Comparisons" in md and "Wilcoxon" in md and "max steps + 1" in md
    section = md.split("## Comparisons", 1)[1]
    rows = {line.split(" | ")[3]: line for line in section.splitlines() if line.startswith("| cmp")}
    b_vs_a = rows["B"]
    # B vs A: Fisher 0.0230 (3 significant digits), 6 discordant seeds against B: McNemar 0.0312
    assert "| 0.023 |" in b_vs_a and "| 10 | 0 / 6 | 0.0312 |" in b_vs_a and "| 0.00781 |" in b_vs_a
    assert "| -60 [" in b_vs_a and "| 1.00 |" in b_vs_a
    assert "unpaired | – |" in rows["D"]
    with report.comparisons_csv.open() as f:
        table = list(csv.DictReader(f))
    by = {(r["label"], r["measure"]): r for r in table}
    assert set(by) == {("B", "twin"), ("D", "twin"), ("P", "twin"), ("P", "fr3")}
    b = by["B", "twin"]
    assert (b["reference_label"], b["shared_seeds"], b["only_cell"], b["only_reference"]) == (
        "A", "10", "0", "6")
    np.testing.assert_allclose(float(b["fisher_p"]), sps.fisher_exact([[2, 8], [8, 2]]).pvalue, rtol=1e-12)
    np.testing.assert_allclose(float(b["mcnemar_p"]), 0.03125, rtol=1e-12)
    d = -_differences()
    np.testing.assert_allclose(float(b["wilcoxon_p"]), sps.wilcoxon(d[d != 0]).pvalue, rtol=1e-12)
    d_row = by["D", "twin"]
    assert d_row["shared_seeds"] == "0" and d_row["mcnemar_p"] == "" and d_row["wilcoxon_p"] == ""
    assert float(by["P", "fr3"]["mcnemar_p"]) == 0.25
    assert report.comparisons == tuple(compare_with_references(report.cells, "A"))


def test_cli_report_baseline(results: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["report", str(results), "-o", str(tmp_path / "out"), "--no-figures",
                              "--baseline", "icem"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "comparisons.csv").is_file()
    res = runner.invoke(app, ["report", str(results), "-o", str(tmp_path / "bad"), "--baseline", "PPO"])
    assert res.exit_code == 2
    assert "baseline 'PPO' is no cell's label or planner" in " ".join(res.output.split())
    assert not (tmp_path / "bad").exists()


# A second experiment on the same task and seeds as PLAN: a cell of cmp's seeds 0-9 with another
# experiment name (its own results file), whose cell "C" succeeds on seeds 0-4 in 40 + s steps, and
# a pipeline cell "R" with a longer limit (80): all successes, in 12 + s steps, seed 9 in 70 (its
# success test held from step 65 on, after A's limit of 50).
OTHER: dict[str, Any] = {
    "name": "cmp_other", "task": "push", "max_steps": 50, "seeds": "0-9",
    "cell": [{"planner": "icem", "reward": "dense", "label": "C"}],
}
OTHER_PIPE: dict[str, Any] = {
    "name": "cmp_other_pipe", "mode": "pipeline", "task": "push", "max_steps": 80, "seeds": "0-9",
    "cell": [{"planner": "icem-tl", "transfer_from": "push", "label": "R"}],
}


def _write_other(path: Path) -> None:
    with ResultsFile(path) as out:
        for e in experiment_from_dict(OTHER).episodes():
            won = e.seed < 5
            out.append({**episode_row(e), "status": "ok", "success": won, "steps": 40 + e.seed if won else 50,
                        "wall_time_s": 1.0, "physics_steps": 100})
        for e in experiment_from_dict(OTHER_PIPE).episodes():
            out.append({**episode_row(e), "status": "ok", "success": True,
                        "steps": 70 if e.seed == 9 else 12 + e.seed,
                        "wall_time_s": 1.0, "physics_steps": 100, "validated": True, "fr3_success": True})


def test_group_by_task_compares_across_files(results: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.csv"
    _write_other(other)
    out = tmp_path / "pooled"
    report = write_report([results, other], out, figures=False, baseline="A", group_by="task")
    pairs = [(c.label, c.reference_label, c.reference_experiment, c.measure) for c in report.comparisons]
    # every push cell, of either file, against cmp's A; the pipeline cell R only on twin success
    # (A is a plan cell); reach keeps its own pair (no A there: its first cell, Q)
    assert pairs == [("B", "A", "cmp", "twin"), ("D", "A", "cmp", "twin"), ("C", "A", "cmp", "twin"),
                     ("R", "A", "cmp", "twin"), ("P", "Q", "cmp_pipe", "twin"), ("P", "Q", "cmp_pipe", "fr3")]
    by = {c.label: c for c in report.comparisons if c.measure == "twin"}
    c = by["C"]
    assert (c.experiment, c.shared_seeds, c.only_cell, c.only_reference) == ("cmp_other", 10, 0, 3)
    a = [15 + s if s in WINS["A"] else 51 for s in range(10)]
    d = np.array([(35 + s if s < 5 else 51) - a[s] for s in range(10)], dtype=float)
    np.testing.assert_allclose(c.wilcoxon_p, sps.wilcoxon(d[d != 0]).pvalue, rtol=1e-12)
    # R's limit is 80, A's 50: the pair is judged at 50, so R's seed 9 (success from step 65 on)
    # is a failure there, and a failure counts as 51; the report says so
    r = by["R"]
    assert (r.judged_at, r.successes, r.n, r.only_cell, r.only_reference) == (50, 9, 10, 1, 0)
    d_r = np.array([(7 + s) - a[s] for s in range(8)] + [7 + 8 - 51, 0], dtype=float)
    np.testing.assert_allclose(r.steps_difference, hodges_lehmann(d_r)[0], atol=1e-12)
    np.testing.assert_allclose(r.wilcoxon_p, sps.wilcoxon(d_r[d_r != 0]).pvalue, rtol=1e-12)
    np.testing.assert_allclose(r.fisher_p, sps.fisher_exact([[9, 1], [8, 2]]).pvalue, rtol=1e-12)
    # compared as before (each keeps its own verdict, a failure counts as the larger limit + 1)
    own = compare_cells(next(x for x in report.cells if x.label == "R"),
                        next(x for x in report.cells if x.label == "A"))
    assert (own.judged_at, own.successes, own.only_cell) == (80, 10, 2)
    md = report.markdown.read_text()
    assert "`results.csv`, `other.csv`" in md.splitlines()[0]
    assert "across the experiments and modes" in md
    assert ("`R` (limit 80 steps) against `A` (limit 50): the limits differ; both are judged at 50 steps "
            "(a success after step 50 counts as a failure, a failure as 51)") in md
    with (out / "comparisons.csv").open() as f:
        assert {row["reference_experiment"] for row in csv.DictReader(f)} == {"cmp", "cmp_pipe"}
    # the default grouping keeps the files' experiments apart: C and R have no reference but themselves
    apart = write_report([results, other], tmp_path / "apart", figures=False, baseline="A")
    assert {c.label for c in apart.comparisons} == {"B", "D", "P"}


def test_report_cell_filter_and_bad_grouping(results: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.csv"
    _write_other(other)
    report = write_report([results, other], tmp_path / "some", figures=False, baseline="A",
                          group_by="task", labels=["A", "C"])
    assert [c.label for c in report.cells] == ["A", "C"]
    assert [(c.label, c.reference_label) for c in report.comparisons] == [("C", "A")]
    md = report.markdown.read_text()
    assert "\n| cmp | push | A |" in md and "\n| cmp_other | push | C |" in md
    assert "| B |" not in md and "| R |" not in md and "reach" not in md
    assert "20 rows, 2 cells" in md
    with pytest.raises(ConfigError,
                       match=r"no cell is labelled 'Z'; labels: 'B', 'A', 'D', 'C', 'R', 'Q', 'P'"):
        write_report([results, other], tmp_path / "z", figures=False, labels=["Z"])
    with pytest.raises(ConfigError, match="unknown grouping 'seed'; valid: experiment, task"):
        write_report(results, tmp_path / "g", figures=False, group_by="seed")
    # a task filter keeps that task's cells; with labels, the labels are looked for among them
    tasks = {c.task for c in write_report([results, other], tmp_path / "all", figures=False).cells}
    assert "reach" in tasks and len(tasks) > 1
    push = write_report([results, other], tmp_path / "push", figures=False, tasks=["push"])
    assert push.cells and {c.task for c in push.cells} == {"push"}
    assert "reach" not in push.markdown.read_text()
    with pytest.raises(ConfigError, match=r"no cell is of task 'slide'; tasks: 'push', 'reach'"):
        write_report([results, other], tmp_path / "t", figures=False, tasks=["push", "slide"])
    with pytest.raises(ConfigError, match=r"no cell is labelled 'A'; labels: 'Q', 'P'$"):
        write_report(results, tmp_path / "ra", figures=False, tasks=["reach"], labels=["A"])
    assert not any((tmp_path / d).exists() for d in ("z", "g", "t", "ra"))


def test_ambiguous_baseline_across_experiments(results: Path, tmp_path: Path) -> None:
    clash = tmp_path / "clash.csv"
    spec = {**OTHER, "cell": [{"planner": "icem", "reward": "dense", "label": "A"}]}
    with ResultsFile(clash) as out:
        for e in experiment_from_dict(spec).episodes():
            out.append({**episode_row(e), "status": "ok", "success": True, "steps": 30,
                        "wall_time_s": 1.0, "physics_steps": 100})
    with pytest.raises(ConfigError, match="baseline 'A' is the label of a push cell in several "
                                          "experiments: cmp, cmp_other"):
        write_report([results, clash], tmp_path / "x", figures=False, baseline="A", group_by="task")
    # within experiments the same labels are no clash
    assert write_report([results, clash], tmp_path / "y", figures=False, baseline="A").comparisons


def test_cli_report_several_files(results: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.csv"
    _write_other(other)
    runner = CliRunner()
    res = runner.invoke(app, ["report", str(results), str(other), "-o", str(tmp_path / "out"), "--no-figures",
                              "--baseline", "A", "--group-by", "task", "--cell", "A", "--cell", "R"])
    assert res.exit_code == 0, res.output
    with (tmp_path / "out" / "comparisons.csv").open() as f:
        assert [(r["label"], r["reference_label"]) for r in csv.DictReader(f)] == [("R", "A")]
    for argv, message in (
            (["--group-by", "cell"], "unknown grouping 'cell'; valid: experiment, task"),
            (["--cell", "nope"], "no cell is labelled 'nope'"),
            (["--task", "shelf9"], "no cell is of task 'shelf9'"),
            (["--parquet"], "--parquet converts one results file; 2 were given")):
        res = runner.invoke(app, ["report", str(results), str(other), "-o", str(tmp_path / "bad"),
                                  "--no-figures", *argv])
        assert res.exit_code == 2, res.output
        assert message in " ".join(res.output.split())
    assert not (tmp_path / "bad").exists()
