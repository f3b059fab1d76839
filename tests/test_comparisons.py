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
