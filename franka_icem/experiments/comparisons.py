"""Comparisons of cells with their task's reference cell: tests of success and of steps to success.

Cells are compared within a *group*: by default the cells of one experiment, task and mode (they
differ in planner, reward, transfer source or settings); with ``group_by="task"`` all cells of a
task, whatever experiment or mode they come from, so that results files of several experiments
that ran the same seeds on the same scene can share one reference (:data:`GROUPINGS`). Each group
has one reference cell, the one named by ``baseline`` (a cell label, else a planner name) or its
first cell in the report's order, and every other cell of the group is compared with it
(:func:`compare_with_references`).

One comparison (:class:`Comparison`) takes one success measure: success in the twin, and in
pipeline mode also success on the FR3 replay (a second row). It holds:

- over all finished episodes of the two cells: the difference of success rates with Newcombe's
  hybrid score interval and Fisher's exact test;
- over the seeds both cells ran (paired episodes: same seed, same initial scene and planner
  seed): McNemar's exact test on the seeds where only one of them succeeded, and on the steps to
  success per seed the Wilcoxon signed-rank test, the sign test, the Hodges-Lehmann estimate of
  the difference with its interval and the matched-pairs rank-biserial correlation.

Steps to success of a seed: the control step from which its success test held to the end
(:attr:`~franka_icem.experiments.cells.CellStats.success_steps`); a failed episode counts as
``max_steps + 1`` (the larger limit of the two cells), worse than any success, so a pair where one
side failed says "slower" and a pair where both failed is a tie. Differences are cell minus
reference: a positive rate difference or a negative steps difference favours the cell.

Grouped by task (cells of different experiments), a pair whose limits differ is judged at the
shorter limit T on twin success (``common_limit``): a success whose test first held to the end
after step T counts as a failure, and a failure as T + 1, as if both had run T steps (with the
default transfer alignment a T-step run is the first T steps of a longer one).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from franka_icem.errors import ConfigError
from franka_icem.experiments.cells import CONFIDENCE, CellStats, EpisodeOutcome
from franka_icem.stats import (
    fisher_exact_test,
    hodges_lehmann,
    mcnemar_exact_test,
    newcombe_interval,
    rank_biserial,
    sign_test,
    wilcoxon_signed_rank_test,
)

__all__ = ["ANY", "GROUPINGS", "MEASURES", "Comparison", "check_grouping", "compare_cells",
           "compare_with_references", "group_key", "reference_cells"]

log = logging.getLogger(__name__)

MEASURES: tuple[str, ...] = ("twin", "fr3")
"""Success measures: the task's success test in the twin; the FR3 replay's verdict (pipeline)."""

GROUPINGS: tuple[str, ...] = ("experiment", "task")
"""What a comparison group is: ``experiment`` (one experiment's cells of one task and mode) or
``task`` (every cell of a task, across experiments and modes)."""

ANY = "*"
"""The experiment and mode of a group key that spans them (``group_by="task"``)."""


@dataclass(frozen=True)
class Comparison:
    """One cell compared with its group's reference cell on one success measure.

    Differences are cell minus reference. Intervals are 95 %.

    Attributes:
        experiment, task, mode: the group.
        measure: ``twin`` (success in the twin) or ``fr3`` (success on the FR3 replay).
        cell_id, label: the compared cell.
        reference_id, reference_label, reference_experiment: the reference cell.
        n, reference_n: finished episodes of each (``pipeline_n`` for ``fr3``).
        successes, reference_successes: of those, the successful ones.
        shared_seeds: seeds both cells finished (the paired episodes); 0: unpaired.
        only_cell, only_reference: shared seeds where only the cell / only the reference succeeded.
        rate_difference: success rate of the cell minus that of the reference (nan if an n is 0).
        rate_difference_low, rate_difference_high: its Newcombe hybrid score interval.
        fisher_p: two-sided p of Fisher's exact test on the two success counts.
        mcnemar_p: two-sided p of McNemar's exact test on only_cell vs only_reference; None when
            unpaired.
        wilcoxon_p: two-sided p of the Wilcoxon signed-rank test on the steps to success per shared
            seed (a failure counts as max_steps + 1); None when unpaired.
        sign_p: two-sided p of the sign test on the same differences; None when unpaired.
        steps_difference: [control steps] Hodges-Lehmann estimate of the paired difference of steps
            to success (negative: the cell succeeds sooner); nan when unpaired.
        steps_difference_low, steps_difference_high: [control steps] its interval (nan when unpaired
            or fewer than 6 shared seeds).
        rank_biserial: matched-pairs rank-biserial correlation of the steps differences, in
            [-1, 1] (negative: the cell succeeds sooner); nan when unpaired.
        judged_at: [control steps] the episode limit the pair is judged at: the larger of the
            two cells' (a failure counts as judged_at + 1), or the shorter with ``common_limit``.
    """

    experiment: str
    task: str
    mode: str
    measure: str
    cell_id: str
    label: str
    reference_id: str
    reference_label: str
    reference_experiment: str
    n: int
    reference_n: int
    successes: int
    reference_successes: int
    shared_seeds: int
    only_cell: int
    only_reference: int
    rate_difference: float
    rate_difference_low: float
    rate_difference_high: float
    fisher_p: float
    mcnemar_p: float | None
    wilcoxon_p: float | None
    sign_p: float | None
    steps_difference: float
    steps_difference_low: float
    steps_difference_high: float
    rank_biserial: float
    judged_at: int

    @property
    def paired(self) -> bool:
        """The cells share at least one seed (the paired statistics are defined)."""
        return self.shared_seeds > 0

    def row(self) -> dict[str, Any]:
        """Flat dictionary for the comparisons CSV (None as an empty field)."""
        return {k: "" if v is None else v for k, v in asdict(self).items()}


def _won(o: EpisodeOutcome, measure: str, limit: int | None = None) -> bool:
    if measure == "fr3":
        return o.fr3_success
    return o.success and (limit is None or (o.success_step is not None and o.success_step <= limit))


def _steps(o: EpisodeOutcome, measure: str, failed: int, limit: int | None = None) -> int:
    if not _won(o, measure, limit) or o.success_step is None:
        return failed
    return o.success_step


def _counts(cell: CellStats, measure: str, limit: int | None = None) -> tuple[int, int]:
    if measure == "fr3":
        return cell.fr3_successes, cell.pipeline_n
    if limit is None:
        return cell.successes, cell.n
    return sum(_won(o, measure, limit) for o in cell.outcomes), cell.n


def compare_cells(cell: CellStats, reference: CellStats, measure: str = "twin",
                  common_limit: bool = False) -> Comparison:
    """Compare ``cell`` with ``reference`` on one success measure.

    Args:
        cell: the compared cell.
        reference: the reference cell (normally of the same experiment, task and mode).
        measure: ``twin`` or ``fr3`` (:data:`MEASURES`).
        common_limit: where the two cells' episode limits differ, judge twin success at the
            shorter one, T: a success whose test first held to the end after step T is a failure,
            a failure counts as T + 1. Otherwise each episode keeps its own verdict and a failure
            counts as the larger limit + 1.

    Returns:
        The comparison; paired statistics over the seeds both cells finished.

    Raises:
        ConfigError: for an unknown measure.
    """
    if measure not in MEASURES:
        raise ConfigError(f"unknown success measure {measure!r}; valid: {', '.join(MEASURES)}")
    limit = (min(cell.max_steps, reference.max_steps)
             if common_limit and measure == "twin" and cell.max_steps != reference.max_steps else None)
    k, n = _counts(cell, measure, limit)
    k_ref, n_ref = _counts(reference, measure, limit)
    diff = k / n - k_ref / n_ref if n and n_ref else math.nan
    low, high = newcombe_interval(k, n, k_ref, n_ref, CONFIDENCE)
    mine = {o.seed: o for o in cell.outcomes}
    theirs = {o.seed: o for o in reference.outcomes}
    shared = sorted(mine.keys() & theirs.keys())
    judged_at = limit if limit is not None else max(cell.max_steps, reference.max_steps)
    failed = judged_at + 1
    only_cell = sum(_won(mine[s], measure, limit) and not _won(theirs[s], measure, limit) for s in shared)
    only_ref = sum(_won(theirs[s], measure, limit) and not _won(mine[s], measure, limit) for s in shared)
    d = np.array([_steps(mine[s], measure, failed, limit) - _steps(theirs[s], measure, failed, limit)
                  for s in shared], dtype=float)
    paired = bool(shared)
    est, est_low, est_high = hodges_lehmann(d, CONFIDENCE) if paired else (math.nan,) * 3
    return Comparison(
        experiment=cell.experiment, task=cell.task, mode=cell.mode, measure=measure,
        cell_id=cell.cell_id, label=cell.label, reference_id=reference.cell_id,
        reference_label=reference.label, reference_experiment=reference.experiment,
        n=n, reference_n=n_ref, successes=k, reference_successes=k_ref,
        shared_seeds=len(shared), only_cell=only_cell, only_reference=only_ref,
        rate_difference=diff, rate_difference_low=low, rate_difference_high=high,
        fisher_p=fisher_exact_test(k, n, k_ref, n_ref),
        mcnemar_p=mcnemar_exact_test(only_cell, only_ref) if paired else None,
        wilcoxon_p=wilcoxon_signed_rank_test(d) if paired else None,
        sign_p=sign_test(d) if paired else None,
        steps_difference=est, steps_difference_low=est_low, steps_difference_high=est_high,
        rank_biserial=rank_biserial(d) if paired else math.nan,
        judged_at=judged_at,
    )


def check_grouping(group_by: str) -> str:
    """``group_by`` if it is one of :data:`GROUPINGS`.

    Raises:
        ConfigError: naming the valid ones.
    """
    if group_by not in GROUPINGS:
        raise ConfigError(f"unknown grouping {group_by!r}; valid: {', '.join(GROUPINGS)}")
    return group_by


def group_key(cell: CellStats, group_by: str = "experiment") -> tuple[str, str, str]:
    """The group a cell is compared within: (experiment, task, mode), or with ``group_by="task"``
    (:data:`ANY`, task, :data:`ANY`).

    Raises:
        ConfigError: for an unknown ``group_by``.
    """
    if check_grouping(group_by) == "task":
        return ANY, cell.task, ANY
    return cell.experiment, cell.task, cell.mode


def reference_cells(cells: Sequence[CellStats], baseline: str | None = None,
                    group_by: str = "experiment") -> dict[tuple[str, str, str], CellStats]:
    """The reference cell of each group (:func:`group_key`).

    In each group, the first cell (in the order of ``cells``) whose label is ``baseline``, else
    the first whose planner is ``baseline``, else the group's first cell (also when ``baseline`` is
    None).

    Args:
        cells: the cells, e.g. of :func:`~franka_icem.experiments.cells.aggregate`.
        baseline: a cell label or planner name, or None.
        group_by: ``experiment`` or ``task`` (:data:`GROUPINGS`).

    Returns:
        The reference of every group, groups in the order of their first cell.

    Raises:
        ConfigError: if ``baseline`` matches no cell's label or planner at all (a typo), naming the
            labels and planners there are; if, grouped by task, it is the label of cells of two
            or more experiments in one group (which one is meant is not clear); for an unknown
            ``group_by``.
    """
    groups: dict[tuple[str, str, str], list[CellStats]] = {}
    for c in cells:
        groups.setdefault(group_key(c, group_by), []).append(c)
    if baseline is not None and not any(baseline in (c.label, c.planner) for c in cells):
        labels = ", ".join(repr(x) for x in dict.fromkeys(c.label for c in cells))
        planners = ", ".join(dict.fromkeys(c.planner for c in cells))
        raise ConfigError(f"baseline {baseline!r} is no cell's label or planner; labels: {labels}; "
                          f"planners: {planners}")
    refs: dict[tuple[str, str, str], CellStats] = {}
    for key, group in groups.items():
        match = None
        if baseline is not None:
            named = [c for c in group if c.label == baseline]
            if len({c.experiment for c in named}) > 1:
                raise ConfigError(
                    f"baseline {baseline!r} is the label of a {key[1]} cell in several experiments: "
                    f"{', '.join(dict.fromkeys(c.experiment for c in named))}; keep one of them out "
                    "(report --cell) or give them other labels")
            match = next((c for c in group if c.label == baseline), None) or next(
                (c for c in group if c.planner == baseline), None)
            if match is None:
                log.warning("%s / %s / %s: no cell labelled or planned %r; the reference is its first "
                            "cell %r", *key, baseline, group[0].label)
        refs[key] = match or group[0]
    return refs


def compare_with_references(cells: Sequence[CellStats], baseline: str | None = None,
                            group_by: str = "experiment") -> list[Comparison]:
    """Every cell compared with its group's reference (:func:`reference_cells`).

    A cell gives one comparison on twin success, and a second one on FR3 success where it and its
    reference are both pipeline-mode cells. A group of one cell gives none.

    Args:
        cells: the cells, e.g. of :func:`~franka_icem.experiments.cells.aggregate`.
        baseline: a cell label or planner name naming each group's reference, or None for each
            group's first cell.
        group_by: ``experiment`` (compare within one experiment, task and mode) or ``task``
            (within a task, across experiments and modes; a pair with different limits is judged
            at the shorter, ``compare_cells(common_limit=True)``).

    Returns:
        The comparisons, in the order of ``cells``.

    Raises:
        ConfigError: as :func:`reference_cells`.
    """
    refs = reference_cells(cells, baseline, group_by)
    out = []
    for c in cells:
        ref = refs[group_key(c, group_by)]
        if ref is c:
            continue
        both_pipeline = c.mode == "pipeline" and ref.mode == "pipeline"
        for measure in ("twin", "fr3") if both_pipeline else ("twin",):
            out.append(compare_cells(c, ref, measure, common_limit=group_by == "task"))
    return out
