"""Aggregate a results file: per cell success rates with Wilson intervals, a markdown summary, an
aggregate CSV and the figures of :mod:`franka_icem.experiments.figures`.

A *cell* is a set of episodes that differ only by seed (same ``cell_id``). Error rows (an
episode that raised) are not counted as failures: they are left out of ``n`` and counted in
``errors``, because they say something about the software, not about the planner.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

from franka_icem.experiments.cells import CellStats, aggregate, cells_from_rows
from franka_icem.experiments.results import read_results

__all__ = ["CellStats", "ReportResult", "aggregate", "cells_from_rows", "write_report"]


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` wrote.

    Attributes:
        cells: the aggregated cells.
        markdown: ``report.md``.
        aggregate_csv: ``aggregate.csv``.
        figures: the PNG figures drawn (only those whose cells the results contain).
    """

    cells: tuple[CellStats, ...]
    markdown: Path
    aggregate_csv: Path
    figures: tuple[Path, ...]


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.0f} %"


def _num(x: float, fmt: str = ".1f") -> str:
    return "–" if not math.isfinite(x) else format(x, fmt)


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def _markdown(cells: Sequence[CellStats], source: Path, n_rows: int, figures: Sequence[Path],
              out_dir: Path) -> str:
    lines = [
        f"# Experiment report: `{source.name}`",
        "",
        f"{n_rows} rows, {len(cells)} cells, {sum(c.n for c in cells)} finished episodes, "
        f"{sum(c.errors for c in cells)} error rows. Success is the task's success test in the twin "
        f"at the end of the episode. CI: 95 % Wilson score interval of the success proportion; std: "
        f"sample standard deviation (ddof = 1) of the per-seed success; error rows (episodes that raised) "
        f"are not counted in n.",
        "",
        "| experiment | task | label | planner | reward | transfer | N | K | h | max steps | n | success | "
        "std | 95 % CI | mean steps (successes) | mean wall [s] | errors |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        upstream = _md_escape(Path(c.transfer_from).stem) if c.transfer_from else "–"
        lines.append(
            f"| {_md_escape(c.experiment)} | {c.task} | {_md_escape(c.label)} | {c.planner} | {c.reward} | "
            f"{upstream} | {c.samples} | {c.elites} | {c.horizon} | {c.max_steps} | {c.n} | "
            f"{c.successes}/{c.n} ({_pct(c.success_rate)}) | {_num(c.success_std, '.2f')} | "
            f"[{_pct(c.ci_low)}, {_pct(c.ci_high)}] | {_num(c.steps_mean)} ({_num(c.steps_success_mean)}) | "
            f"{_num(c.wall_time_mean_s)} | {c.errors} |")
    pipe = [c for c in cells if c.pipeline_n]
    if pipe:
        lines += [
            "",
            "## Pipeline: export, validation and the FR3 replay",
            "",
            "| task | label | n | twin success | validated | FR3 success | FR3 95 % CI | TCP tracking "
            "median / max [mm] | FR3 failure kinds |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for c in pipe:
            reasons = ", ".join(f"{k} ({v})" for k, v in sorted(c.fr3_reasons.items())) or "–"
            lines.append(
                f"| {c.task} | {_md_escape(c.label)} | {c.pipeline_n} | {c.successes}/{c.n} | "
                f"{c.validated}/{c.pipeline_n} | {c.fr3_successes}/{c.pipeline_n} ({_pct(c.fr3_rate)}) | "
                f"[{_pct(c.fr3_ci_low)}, {_pct(c.fr3_ci_high)}] | "
                f"{_num(1e3 * c.tcp_tracking_median_m, '.2f')} / {_num(1e3 * c.tcp_tracking_max_m, '.2f')} | "
                f"{_md_escape(reasons)} |")
    failing = [c for c in cells if c.errors]
    if failing:
        lines += ["", "## Errors", ""]
        for c in failing:
            for msg in c.error_messages:
                lines.append(f"- {c.task}, {_md_escape(c.label)}: `{msg}`")
    if figures:
        lines += ["", "## Figures", ""]
        for fig in figures:
            rel = fig.relative_to(out_dir) if fig.is_relative_to(out_dir) else fig
            lines.append(f"![{fig.stem}]({rel})")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def write_report(results: str | Path, out_dir: str | Path, figures: bool = True) -> ReportResult:
    """Aggregate ``results`` into ``out_dir``: ``report.md``, ``aggregate.csv`` and the figures.

    Args:
        results: a results file.
        out_dir: output directory (created).
        figures: draw the PNG figures.

    Raises:
        ResultsFileError: if ``results`` is not a results file.
    """
    from franka_icem.io_utils import atomic_write_text

    results, out = Path(results), Path(out_dir)
    rows = read_results(results)
    cells = cells_from_rows(rows)
    out.mkdir(parents=True, exist_ok=True)
    drawn: list[Path] = []
    if figures and cells:
        from franka_icem.experiments.figures import draw_figures

        drawn = draw_figures(cells, out)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=[f.name for f in fields(CellStats)], lineterminator="\n")
    writer.writeheader()
    for c in cells:
        writer.writerow(c.row())
    agg = atomic_write_text(out / "aggregate.csv", buf.getvalue())
    md = atomic_write_text(out / "report.md", _markdown(cells, results, len(rows), drawn, out))
    return ReportResult(cells=tuple(cells), markdown=md, aggregate_csv=agg, figures=tuple(drawn))
