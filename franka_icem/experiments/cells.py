"""Cells of a results file: per cell success rates with Wilson intervals (:class:`CellStats`).

A *cell* is a set of episodes that differ only by seed (same ``cell_id``). Error rows (an
episode that raised) are not counted as failures: they are left out of ``n`` and counted in
``errors``, because they say something about the software, not about the planner. The report
(:mod:`franka_icem.experiments.report`) and the figures (:mod:`franka_icem.experiments.figures`)
both read these.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.experiments.results import latest_rows, read_results
from franka_icem.planners import PLANNER_NAMES
from franka_icem.stats import wilson_interval
from franka_icem.tasks import TASK_NAMES

__all__ = ["CONFIDENCE", "CellStats", "EpisodeOutcome", "aggregate", "cells_from_rows"]

log = logging.getLogger(__name__)

CONFIDENCE = 0.95


def _bool(text: str) -> bool | None:
    return {"true": True, "false": False}.get(text.strip().lower())


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _mean(values: Sequence[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


@dataclass(frozen=True)
class EpisodeOutcome:
    """The outcome of one finished episode of a cell, for comparisons seed by seed.

    Attributes:
        seed: the episode's seed.
        success: it succeeded in the twin.
        fr3_success: it succeeded on the FR3 replay (False in plan mode and when not replayed).
        success_step: [control steps] for a success in the twin, the step from which its
            success test held to the end (as :attr:`CellStats.success_steps`); None for a failure.
    """

    seed: int
    success: bool
    fr3_success: bool
    success_step: int | None


@dataclass(frozen=True)
class CellStats:
    """Statistics of one cell (episodes that differ only by seed).

    Attributes:
        cell_id: the cell's id (hash of the configuration without the seed).
        experiment, label, mode, task, planner, reward, transfer_from: from its rows.
        samples, elites, iterations, horizon, max_steps, settle_steps: planner settings.
        n: episodes that ran to the end (error rows excluded).
        successes: of those, the ones that succeeded in the twin.
        success_rate: successes / n (nan for n = 0).
        success_std: sample standard deviation (ddof = 1) of the per-seed success (0 or 1)
            over the n seeds, i.e. ``sqrt(n / (n - 1) * p (1 - p))``; nan for n < 2.
        ci_low, ci_high: 95 % Wilson score interval of the success rate.
        errors: error rows (episodes that raised).
        seeds: the seeds of the n episodes.
        steps_mean: mean control steps per episode.
        steps_success_mean: mean control steps of the successful episodes.
        wall_time_mean_s: [s] mean wall time per episode.
        physics_steps_mean: mean physics steps the planner simulated per episode.
        pipeline_n: pipeline-mode episodes among the n (0 in plan mode).
        validated: of those, the ones whose export passed validation.
        fr3_successes: of those, the ones that succeeded on the FR3 replay.
        fr3_rate: fr3_successes / pipeline_n; fr3_ci_low, fr3_ci_high: its Wilson interval.
        tcp_tracking_median_m: [m] median over the replayed episodes of each one's median TCP
            tracking error; tcp_tracking_max_m: [m] the largest TCP tracking error of any.
        fr3_reasons: FR3 failure kinds (first word of each reason) and their counts.
        error_messages: the distinct error messages.
        success_steps: for each successful episode, the step from which its success test held
            to the end, sorted: an episode stops once the test has held on ``settle_steps + 1``
            consecutive states, so this is ``steps - settle_steps``, or ``steps`` for one that
            ran to ``max_steps`` (there only the last state is known to pass).
        first_success_steps: the step at which each episode's success test first held, sorted,
            for every episode where it held at all (successes and failures).
        identity: the configuration shared by the cell's episodes (``config_json`` without
            seed, label, experiment and threads).
        outcomes: the n episodes' outcomes, by seed (:mod:`franka_icem.experiments.comparisons`
            pairs them across cells).
    """

    cell_id: str
    experiment: str
    label: str
    mode: str
    task: str
    planner: str
    reward: str
    transfer_from: str
    samples: int
    elites: int
    iterations: int
    horizon: int
    max_steps: int
    settle_steps: int
    n: int
    successes: int
    success_rate: float
    success_std: float
    ci_low: float
    ci_high: float
    errors: int
    seeds: tuple[int, ...]
    steps_mean: float
    steps_success_mean: float
    wall_time_mean_s: float
    physics_steps_mean: float
    pipeline_n: int = 0
    validated: int = 0
    fr3_successes: int = 0
    fr3_rate: float = math.nan
    fr3_ci_low: float = math.nan
    fr3_ci_high: float = math.nan
    tcp_tracking_median_m: float = math.nan
    tcp_tracking_max_m: float = math.nan
    fr3_reasons: Mapping[str, int] = field(default_factory=dict)
    error_messages: tuple[str, ...] = ()
    success_steps: tuple[int, ...] = ()
    first_success_steps: tuple[int, ...] = ()
    identity: Mapping[str, Any] = field(default_factory=dict, compare=False)
    outcomes: tuple[EpisodeOutcome, ...] = ()

    def success_rate_within(self, steps: int) -> tuple[float, float]:
        """Bounds on the success rate the cell's seeds reach with the episode limit ``steps``.

        With the default transfer alignment nothing the planner does depends on the limit, so a
        run limited to T steps is the first T steps of this one and succeeds iff the success test
        holds at step T. Lower bound: the seeds whose success test held from some step <= T to
        their end (:attr:`success_steps`). Upper bound: the seeds whose success test had held at
        some step <= T (a seed whose test first holds after T cannot succeed in T steps). They
        differ only by seeds whose test held and was lost again before their end. At the cell's own
        limit the lower bound is the measured rate. nan for n = 0.
        """
        if self.n == 0:
            return math.nan, math.nan
        low = sum(s <= steps for s in self.success_steps) / self.n
        high = sum(s <= steps for s in self.first_success_steps) / self.n
        return low, max(low, high)

    def row(self) -> dict[str, Any]:
        """Flat dictionary for the aggregate CSV."""
        out = asdict(self)
        out["seeds"] = " ".join(str(s) for s in self.seeds)
        out["success_steps"] = " ".join(str(s) for s in self.success_steps)
        out["first_success_steps"] = " ".join(str(s) for s in self.first_success_steps)
        out["fr3_reasons"] = json.dumps(dict(self.fr3_reasons), sort_keys=True)
        out["error_messages"] = json.dumps(list(self.error_messages))
        out["identity"] = json.dumps(self.identity, sort_keys=True)
        out["outcomes"] = json.dumps([asdict(o) for o in self.outcomes])
        return out


def _identity(row: Mapping[str, str]) -> dict[str, Any]:
    try:
        data = json.loads(row["config_json"])
    except (json.JSONDecodeError, KeyError):
        return {}
    for key in ("seed", "label", "experiment", "threads", "twin"):
        data.pop(key, None)
    return data


def _proportion(k: int, n: int) -> tuple[float, float, float, float]:
    """(rate, sample std, ci_low, ci_high)."""
    if n == 0:
        return math.nan, math.nan, math.nan, math.nan
    p = k / n
    std = math.sqrt(n / (n - 1) * p * (1 - p)) if n > 1 else math.nan
    lo, hi = wilson_interval(k, n, CONFIDENCE)
    return p, std, lo, hi


def _success_step(steps: int, settle: int, limit: int) -> int:
    """The step from which a successful episode's success test held (see ``success_steps``)."""
    return steps - (settle if steps < limit else 0)


def _cell(rows: Sequence[Mapping[str, str]]) -> CellStats:
    first = rows[0]
    ok = [r for r in rows if r["status"] == "ok"]
    errs = [r for r in rows if r["status"] != "ok"]
    success = [bool(_bool(r["success"])) for r in ok]
    k, n = sum(success), len(ok)
    rate, std, lo, hi = _proportion(k, n)
    steps = [_float(r["steps"]) for r in ok]
    pipe = [r for r in ok if r["mode"] == "pipeline"]
    replayed = [r for r in pipe if r["fr3_success"] != ""]
    fr3_k = sum(bool(_bool(r["fr3_success"])) for r in pipe)
    fr3 = _proportion(fr3_k, len(pipe))
    reasons: dict[str, int] = {}
    for r in pipe:
        kinds = [part.strip() for part in r["fr3_reasons"].split(";") if part.strip()]
        if not r["fr3_reasons"] and r["fr3_success"] == "":
            why = ("twin failed" if not _bool(r["success"]) else
                   "export failed" if r["export_error"] else "no replay")
            kinds = [f"not replayed ({why})"]
        for kind in kinds:
            key = kind.split(":")[0]
            reasons[key] = reasons.get(key, 0) + 1
    settle, limit = int(first["settle_steps"]), int(first["max_steps"])
    first_success = [_float(r["first_success_step"]) for r in ok]
    tcp_med = [_float(r["tcp_tracking_median_m"]) for r in replayed]
    tcp_max = [_float(r["tcp_tracking_max_m"]) for r in replayed]
    return CellStats(
        cell_id=first["cell_id"], experiment=first["experiment"], label=first["label"],
        mode=first["mode"], task=first["task"], planner=first["planner"], reward=first["reward"],
        transfer_from=first["transfer_from"], samples=int(first["samples"]), elites=int(first["elites"]),
        iterations=int(first["iterations"]), horizon=int(first["horizon"]),
        max_steps=limit, settle_steps=settle,
        n=n, successes=k, success_rate=rate, success_std=std, ci_low=lo, ci_high=hi,
        errors=len(errs), seeds=tuple(sorted(int(r["seed"]) for r in ok)),
        steps_mean=_mean(steps),
        steps_success_mean=_mean([s for s, ok_ in zip(steps, success, strict=True) if ok_]),
        wall_time_mean_s=_mean([_float(r["wall_time_s"]) for r in ok]),
        physics_steps_mean=_mean([_float(r["physics_steps"]) for r in ok]),
        pipeline_n=len(pipe), validated=sum(bool(_bool(r["validated"])) for r in pipe),
        fr3_successes=fr3_k, fr3_rate=fr3[0], fr3_ci_low=fr3[2], fr3_ci_high=fr3[3],
        tcp_tracking_median_m=float(np.median([v for v in tcp_med if math.isfinite(v)]))
        if any(math.isfinite(v) for v in tcp_med) else math.nan,
        tcp_tracking_max_m=max((v for v in tcp_max if math.isfinite(v)), default=math.nan),
        fr3_reasons=reasons,
        error_messages=tuple(dict.fromkeys(r["error"] for r in errs)),
        success_steps=tuple(sorted(_success_step(int(st), settle, limit)
                                   for st, won in zip(steps, success, strict=True) if won)),
        first_success_steps=tuple(sorted(int(f) for f in first_success if math.isfinite(f))),
        identity=_identity(first),
        outcomes=tuple(sorted(
            (EpisodeOutcome(seed=int(r["seed"]), success=won,
                            fr3_success=bool(_bool(r.get("fr3_success", ""))),
                            success_step=_success_step(int(st), settle, limit) if won else None)
             for r, st, won in zip(ok, steps, success, strict=True)), key=lambda o: o.seed)),
    )


def _order(cell: CellStats) -> tuple[Any, ...]:
    task = TASK_NAMES.index(cell.task) if cell.task in TASK_NAMES else len(TASK_NAMES)
    planner = PLANNER_NAMES.index(cell.planner) if cell.planner in PLANNER_NAMES else len(PLANNER_NAMES)
    return (cell.experiment, task, cell.mode, planner, cell.reward, cell.transfer_from, cell.samples,
            cell.elites, cell.label)


def cells_from_rows(rows: Iterable[Mapping[str, str]]) -> list[CellStats]:
    """Group rows by ``cell_id`` (an episode's latest row only) and compute each cell's statistics,
    ordered by experiment, task, mode, planner, reward, transfer source, samples and elites."""
    groups: dict[str, list[Mapping[str, str]]] = {}
    for row in latest_rows(rows):
        groups.setdefault(row["cell_id"], []).append(row)
    return sorted((_cell(g) for g in groups.values()), key=_order)


def aggregate(results: str | Path) -> list[CellStats]:
    """The cells of a results file (see :func:`cells_from_rows`).

    Raises:
        ResultsFileError: if the file is not a results file.
    """
    return cells_from_rows(read_results(results))

