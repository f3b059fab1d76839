"""Aggregate a results file: per cell success rates with Wilson intervals, comparisons of each
cell with its task's reference cell (:mod:`franka_icem.experiments.comparisons`), a markdown
summary, an aggregate CSV, a comparisons CSV and the figures of
:mod:`franka_icem.experiments.figures`.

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

from franka_icem.errors import ConfigError
from franka_icem.experiments.cells import CellStats, aggregate, cells_from_rows
from franka_icem.experiments.comparisons import (
    ANY,
    Comparison,
    check_grouping,
    compare_with_references,
    group_key,
)
from franka_icem.experiments.results import read_results

__all__ = ["CellStats", "Comparison", "ReportResult", "aggregate", "cells_from_rows", "select_cells",
           "write_report"]


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` wrote.

    Attributes:
        cells: the aggregated cells.
        markdown: ``report.md``.
        aggregate_csv: ``aggregate.csv``.
        figures: the PNG figures drawn (only those whose cells the results contain).
        comparisons_csv: ``comparisons.csv``.
        comparisons: each cell compared with its task's reference cell.
    """

    cells: tuple[CellStats, ...]
    markdown: Path
    aggregate_csv: Path
    figures: tuple[Path, ...]
    comparisons_csv: Path
    comparisons: tuple[Comparison, ...] = ()


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.0f} %"


def _num(x: float, fmt: str = ".1f") -> str:
    return "–" if not math.isfinite(x) else format(x, fmt)


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def _p(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.3g}"


def _interval(x: float, low: float, high: float, scale: float = 1.0, fmt: str = ".0f") -> str:
    if not math.isfinite(x):
        return "–"
    ci = f" [{format(scale * low, fmt)}, {format(scale * high, fmt)}]" if math.isfinite(low) else ""
    return f"{format(scale * x, fmt)}{ci}"


def _comparison_lines(comparisons: Sequence[Comparison], cells: Sequence[CellStats],
                      baseline: str | None, group_by: str = "experiment") -> list[str]:
    rule = (f"the cell labelled `{_md_escape(baseline)}` (else the cell of that planner, else the task's "
            f"first cell)" if baseline is not None else "the task's first cell in the table above")
    group = ("experiment, task and mode" if group_by == "experiment" else
             "task, across the experiments and modes of the table (`--group-by task`: their cells ran "
             "the same seeds on the same scene; a cell is compared on FR3 success only where it and "
             "its reference are both pipeline cells)")
    lines = [
        "",
        "## Comparisons",
        "",
        f"Each cell against the reference cell of its {group}: {rule} "
        "(`franka-icem report --baseline LABEL`). Differences are cell minus reference. Success "
        "rates over all finished episodes: difference with Newcombe's hybrid score 95 % interval, "
        "Fisher's exact test. Over the seeds both cells ran (paired): McNemar's exact test on the "
        "seeds where only one succeeded (cell only / reference only), and on the steps to success "
        "per seed (a failure counts as max steps + 1) the Wilcoxon signed-rank and sign tests, the "
        "Hodges-Lehmann estimate of the steps difference with its 95 % interval (none below 6 "
        "pairs) and the matched-pairs rank-biserial r (negative: the cell succeeds sooner). "
        "Two-sided p-values, not corrected for multiple comparisons. Pipeline cells are compared "
        "on twin and on FR3 success.",
        "",
    ]
    if baseline is not None:
        groups: dict[tuple[str, str, str], list[CellStats]] = {}
        for cell in cells:
            groups.setdefault(group_key(cell, group_by), []).append(cell)
        for (experiment, task, mode), members in groups.items():
            if len(members) > 1 and not any(baseline in (c.label, c.planner) for c in members):
                where = task if experiment == ANY else f"{_md_escape(experiment)}, {task}, {mode}"
                lines += [f"- {where}: no cell matches the baseline; "
                          f"the reference is its first cell, `{_md_escape(members[0].label)}`."]
        if lines[-1]:
            lines.append("")
    limits = {c.cell_id: c.max_steps for c in cells}
    for c in comparisons:
        if c.measure == "twin" and limits[c.cell_id] != limits[c.reference_id]:
            pair = (f"- {c.task}, `{_md_escape(c.label)}` (limit {limits[c.cell_id]} steps) against "
                    f"`{_md_escape(c.reference_label)}` (limit {limits[c.reference_id]}): the limits differ")
            if c.judged_at < max(limits[c.cell_id], limits[c.reference_id]):
                lines.append(f"{pair}; both are judged at {c.judged_at} steps (a success after step "
                             f"{c.judged_at} counts as a failure, a failure as {c.judged_at + 1}).")
            else:
                lines.append(f"{pair}, so a failure counts as {c.judged_at + 1} and the cell with the "
                             "longer limit could succeed where the other had stopped.")
    if lines[-1]:
        lines.append("")
    if not comparisons:
        return [*lines, "No task has two cells to compare."]
    lines += [
        "| experiment | task | success | cell | reference | cell successes | reference successes | "
        "difference [95 % CI] (points) | Fisher p | paired seeds | cell only / reference only | "
        "McNemar p | Wilcoxon p | sign p | steps difference [95 % CI] | rank-biserial r |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        steps = _interval(c.steps_difference, c.steps_difference_low, c.steps_difference_high, fmt=".1f")
        paired = (f"{c.shared_seeds} | {c.only_cell} / {c.only_reference} | {_p(c.mcnemar_p)} | "
                  f"{_p(c.wilcoxon_p)} | {_p(c.sign_p)} | {steps} | {_num(c.rank_biserial, '.2f')}"
                  if c.paired else "unpaired | – | – | – | – | – | –")
        rate = _interval(c.rate_difference, c.rate_difference_low, c.rate_difference_high, scale=100)
        lines.append(
            f"| {_md_escape(c.experiment)} | {c.task} | {c.measure} | {_md_escape(c.label)} | "
            f"{_md_escape(c.reference_label)} | {c.successes}/{c.n} | "
            f"{c.reference_successes}/{c.reference_n} | {rate} | {_p(c.fisher_p)} | {paired} |")
    return lines


def _markdown(cells: Sequence[CellStats], sources: Sequence[Path], n_rows: int, figures: Sequence[Path],
              out_dir: Path, comparisons: Sequence[Comparison] = (), baseline: str | None = None,
              group_by: str = "experiment") -> str:
    lines = [
        f"# Experiment report: {', '.join(f'`{p.name}`' for p in sources)}",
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
    if cells:
        lines += _comparison_lines(comparisons, cells, baseline, group_by)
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


def _csv(header: Sequence[str], rows: Sequence[dict[str, object]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(header), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def select_cells(cells: Sequence[CellStats], labels: Sequence[str] | None,
                 tasks: Sequence[str] | None = None) -> list[CellStats]:
    """The cells whose label is one of ``labels`` and whose task is one of ``tasks`` (None: any),
    in their order.

    Raises:
        ConfigError: if a label or task is no cell's, naming those there are (among the cells
            of the wanted tasks, for a label).
    """
    out = list(cells)
    for key, wanted, name in ((lambda c: c.task, tasks, "task"), (lambda c: c.label, labels, "label")):
        if wanted is None:
            continue
        known = dict.fromkeys(key(c) for c in out)
        missing = [w for w in wanted if w not in known]
        if missing:
            verb = "is of task" if name == "task" else "is labelled"
            raise ConfigError(f"no cell {verb} {', '.join(repr(m) for m in missing)}; {name}s: "
                              f"{', '.join(repr(k) for k in known)}")
        keep = set(wanted)
        out = [c for c in out if key(c) in keep]
    return out


def write_report(results: str | Path | Sequence[str | Path], out_dir: str | Path, figures: bool = True,
                 baseline: str | None = None, group_by: str = "experiment",
                 labels: Sequence[str] | None = None,
                 tasks: Sequence[str] | None = None) -> ReportResult:
    """Aggregate ``results`` into ``out_dir``: ``report.md``, ``aggregate.csv``,
    ``comparisons.csv`` and the figures.

    Args:
        results: a results file, or several (their rows together: an episode id is a hash of
            the configuration and seed, so an episode in two files is one episode, of which the
            report keeps one row, as within one file).
        out_dir: output directory (created).
        figures: draw the PNG figures.
        baseline: the label (else the planner) of the reference cell each cell of a task is
            compared with; None: each task's first cell
            (:func:`~franka_icem.experiments.comparisons.reference_cells`).
        group_by: ``experiment``: compare within each experiment, task and mode; ``task``: within
            each task, across experiments and modes (for cells of several files that ran the same
            seeds on the same scene).
        labels: report only the cells with these labels; None: every cell.
        tasks: report only the cells of these tasks; None: every task.

    Raises:
        ResultsFileError: if a file is not a results file.
        ConfigError: if ``baseline`` is no cell's label or planner, a label or task is no cell's,
            or ``group_by`` is unknown.
    """
    from franka_icem.io_utils import atomic_write_text

    check_grouping(group_by)
    sources = [Path(results)] if isinstance(results, (str, Path)) else [Path(p) for p in results]
    if not sources:
        raise ConfigError("no results file given")
    out = Path(out_dir)
    rows = [row for path in sources for row in read_results(path)]
    cells = select_cells(cells_from_rows(rows), labels, tasks)
    if labels is not None or tasks is not None:
        kept = {c.cell_id for c in cells}
        rows = [row for row in rows if row["cell_id"] in kept]
    comparisons = compare_with_references(cells, baseline, group_by)
    out.mkdir(parents=True, exist_ok=True)
    drawn: list[Path] = []
    if figures and cells:
        from franka_icem.experiments.figures import draw_figures

        drawn = draw_figures(cells, out)
    agg = atomic_write_text(out / "aggregate.csv",
                            _csv([f.name for f in fields(CellStats)], [c.row() for c in cells]))
    comp = atomic_write_text(out / "comparisons.csv",
                             _csv([f.name for f in fields(Comparison)], [c.row() for c in comparisons]))
    md = atomic_write_text(out / "report.md",
                           _markdown(cells, sources, len(rows), drawn, out, comparisons, baseline, group_by))
    return ReportResult(cells=tuple(cells), markdown=md, aggregate_csv=agg, figures=tuple(drawn),
                        comparisons_csv=comp, comparisons=tuple(comparisons))
