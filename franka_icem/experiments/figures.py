"""Figures of an experiment report (matplotlib, Agg backend, PNG).

Each figure compares cells that differ in one *dimension* only, e.g. the planner or the sample
size, with every other setting equal. A *comparison set* is a group of such cells; a figure is
drawn when the results hold at least one set that fits it:

- ``success_by_planner.png``: the planner (with its reward and transfer source) differs; a set
  needs RS or CEM and another planner.
- ``upstream_ablation.png``: the transfer source differs (iCEM = no transfer); a set holds only
  iCEM / iCEM+TL cells and at least two sources.
- ``tl_rr_ablation.png``: planner x reward (TL on/off x RR on/off); a set needs iCEM and
  iCEM+TL, at least two rewards and one transfer source.
- ``sample_size.png``, ``elite_size.png``: the samples N, the elites K; at least two values.
- ``pipeline_success.png``: twin success, validation and FR3 success of pipeline-mode cells.
- ``success_by_episode_length.png``: the paper's "Timesteps" axis. One panel per task with at
  least two cells, one line per cell: the fraction of its seeds whose success test held from
  some step <= T to their end (a lower bound on a T-step run's success rate), shaded up to the
  fraction whose test had held by T (an upper bound), for every T up to the cell's episode limit
  (:meth:`CellStats.success_rate_within`): one run at the longest limit bounds every shorter
  one. No confidence intervals are drawn here (the bar figures and the report tables have them).

Bars show the success rate, error bars its 95 % Wilson interval, and the number of episodes n is
written above each bar. Sets are grouped along the x axis by task (with the settings that
tell two sets of one task apart).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from franka_icem.experiments.cells import CellStats
from franka_icem.stats import wilson_interval

__all__ = ["FIGURES", "FigureSpec", "comparison_sets", "draw_figures"]

_TRANSFER = frozenset({"planner", "reward", "transfer_from", "inputs_sha256.transfer"})


@dataclass(frozen=True)
class FigureSpec:
    """One kind of figure.

    Attributes:
        filename: the PNG's name.
        title: the figure's title.
        varying: flattened identity keys that may differ inside a comparison set.
        accepts: whether a comparison set fits this figure.
        bar_name: a bar's name (legend entry) for a cell.
        bar_order: sort key of the bars in a set.
    """

    filename: str
    title: str
    varying: frozenset[str]
    accepts: Callable[[Sequence[CellStats]], bool]
    bar_name: Callable[[CellStats], str]
    bar_order: Callable[[CellStats], Any]


def _planners(cells: Sequence[CellStats]) -> set[str]:
    return {c.planner for c in cells}


def _sources(cells: Sequence[CellStats]) -> set[str]:
    return {c.transfer_from for c in cells if c.planner == "icem-tl"}


_PLANNER_ORDER = {"rs": 0, "cem": 1, "icem": 2, "icem-tl": 3}

FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(
        "success_by_planner.png", "Success rate by planner",
        _TRANSFER,
        lambda cs: len(_planners(cs)) >= 2 and bool(_planners(cs) & {"rs", "cem"}),
        lambda c: c.label, lambda c: (_PLANNER_ORDER.get(c.planner, 9), c.reward, c.label)),
    FigureSpec(
        "upstream_ablation.png", "Upstream task of iCEM+TL (iCEM: no transfer)",
        frozenset({"planner", "transfer_from", "inputs_sha256.transfer"}),
        lambda cs: _planners(cs) <= {"icem", "icem-tl"} and len(_sources(cs)) >= 2,
        lambda c: c.label, lambda c: (_PLANNER_ORDER.get(c.planner, 9), c.transfer_from)),
    FigureSpec(
        "tl_rr_ablation.png", "Transfer (TL) and reward redesign (RR) on and off",
        _TRANSFER,
        lambda cs: _planners(cs) == {"icem", "icem-tl"} and len({c.reward for c in cs}) >= 2
        and len(_sources(cs)) == 1,
        lambda c: c.label, lambda c: (_PLANNER_ORDER.get(c.planner, 9), c.reward != "dense", c.reward)),
    FigureSpec(
        "sample_size.png", "Sample size N", frozenset({"planner_config.samples"}),
        lambda cs: len({c.samples for c in cs}) >= 2,
        lambda c: f"N = {c.samples}", lambda c: c.samples),
    FigureSpec(
        "elite_size.png", "Elite set size K", frozenset({"planner_config.elites"}),
        lambda cs: len({c.elites for c in cs}) >= 2,
        lambda c: f"K = {c.elites}", lambda c: c.elites),
)
"""The comparison figures, in the order they are drawn."""


def _flatten(data: Any, prefix: str = "") -> dict[str, str]:
    if isinstance(data, dict):
        out: dict[str, str] = {}
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix.rstrip("."): json.dumps(data, sort_keys=True)}


def _key(cell: CellStats, varying: frozenset[str]) -> tuple[tuple[str, str], ...]:
    flat = _flatten(dict(cell.identity))
    return tuple(sorted((k, v) for k, v in flat.items() if k not in varying))


def comparison_sets(cells: Sequence[CellStats], spec: FigureSpec) -> list[list[CellStats]]:
    """The groups of cells that fit ``spec``: equal in everything but ``spec.varying``."""
    groups: dict[tuple[tuple[str, str], ...], list[CellStats]] = {}
    for cell in cells:
        if cell.n + cell.errors == 0:
            continue
        groups.setdefault(_key(cell, spec.varying), []).append(cell)
    return [sorted(g, key=spec.bar_order) for g in groups.values() if len(g) >= 2 and spec.accepts(g)]


_SHORT = {"planner_config.samples": "N", "planner_config.elites": "K", "planner_config.horizon": "h",
          "planner_config.iterations": "I", "max_steps": "T"}


def _set_names(sets: Sequence[Sequence[CellStats]], varying: frozenset[str]) -> list[str]:
    """``stack`` or, where two sets share a task, ``stack (K=20)``."""
    keys = [dict(_key(s[0], varying)) for s in sets]
    names = []
    for i, s in enumerate(sets):
        same_task = [keys[j] for j in range(len(sets)) if sets[j][0].task == s[0].task and j != i]
        diffs = sorted({k for other in same_task for k in set(keys[i]) | set(other)
                        if keys[i].get(k) != other.get(k) and not k.startswith("inputs_sha256")})
        parts = [f"{_SHORT.get(k, k.split('.')[-1])}={json.loads(keys[i][k]) if k in keys[i] else '-'}"
                 for k in diffs[:3]]
        names.append(s[0].task + (f"\n({', '.join(parts)})" if parts else ""))
    return names


def _bars(ax: Any, x: float, width: float, value: float, lo: float, hi: float, n: int, color: Any,
          label: str | None) -> None:
    if math.isfinite(value):
        ax.bar(x, value, width, color=color, label=label, yerr=[[value - lo], [hi - value]], capsize=3,
               error_kw={"elinewidth": 1})
        top = hi
    else:
        ax.bar(x, 0.0, width, color=color, label=label)
        top = 0.0
    ax.text(x, top + 0.02, f"n={n}", ha="center", va="bottom", fontsize=7, rotation=90)


def _pyplot() -> Any:
    """matplotlib.pyplot on the offscreen Agg backend (imported on first use: reports without
    figures do not need matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grouped(path: Path, title: str, group_names: Sequence[str],
             bars: Sequence[Sequence[tuple[str, float, float, float, int]]], ylabel: str) -> Path:
    """Grouped bar chart; ``bars[g]`` = (series, value, ci_low, ci_high, n) of group g."""
    plt = _pyplot()

    series = list(dict.fromkeys(name for group in bars for name, *_ in group))
    colors = {name: plt.get_cmap("tab10")(i % 10) for i, name in enumerate(series)}
    n_bars = sum(len(g) for g in bars)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * n_bars + 2.5), 4.2), dpi=120)
    seen: set[str] = set()
    for g, group in enumerate(bars):
        width = 0.8 / max(len(group), 1)
        for b, (name, value, lo, hi, n) in enumerate(group):
            x = g - 0.4 + width * (b + 0.5)
            _bars(ax, x, width * 0.95, value, lo, hi, n, colors[name], None if name in seen else name)
            seen.add(name)
    ax.set_xticks(range(len(group_names)), group_names)
    ax.set_xlabel("task")
    ax.set_ylabel(ylabel)
    ax.set_ylim(0.0, 1.25)
    ax.set_yticks([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _comparison_figure(cells: Sequence[CellStats], spec: FigureSpec, out: Path) -> Path | None:
    sets = comparison_sets(cells, spec)
    if not sets:
        return None
    names = _set_names(sets, spec.varying)  # sets come in the cells' order: by task
    bars = [[(spec.bar_name(c), c.success_rate, c.ci_low, c.ci_high, c.n) for c in s] for s in sets]
    return _grouped(out / spec.filename, spec.title, names, bars, "success rate in the twin (95 % Wilson CI)")


def _pipeline_figure(cells: Sequence[CellStats], out: Path) -> Path | None:
    pipe = [c for c in cells if c.pipeline_n]
    if not pipe:
        return None
    tasks = [c.task for c in pipe]
    names = [c.task if tasks.count(c.task) == 1 else f"{c.task}\n({c.label})" for c in pipe]
    bars = []
    for c in pipe:
        v_lo, v_hi = wilson_interval(c.validated, c.pipeline_n)
        bars.append([
            ("twin success", c.success_rate, c.ci_low, c.ci_high, c.n),
            ("validated", c.validated / c.pipeline_n, v_lo, v_hi, c.pipeline_n),
            ("FR3 replay success", c.fr3_rate, c.fr3_ci_low, c.fr3_ci_high, c.pipeline_n),
        ])
    return _grouped(out / "pipeline_success.png", "Twin plan -> validated trajectory -> FR3 replay",
                    names, bars, "rate (95 % Wilson CI)")


def _episode_length_figure(cells: Sequence[CellStats], out: Path) -> Path | None:
    by_task: dict[str, list[CellStats]] = {}
    for c in cells:
        if c.n:
            by_task.setdefault(c.task, []).append(c)
    panels = {task: cs for task, cs in by_task.items() if len(cs) >= 2}
    if not panels:
        return None
    plt = _pyplot()
    import numpy as np

    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols + 1.5, 3.4 * rows), dpi=120, squeeze=False)
    for ax, (task, cs) in zip(axes.flat, panels.items(), strict=False):
        for i, c in enumerate(cs):
            t = np.arange(c.max_steps + 1)
            low, high = np.array([c.success_rate_within(int(limit)) for limit in t]).T
            color = plt.get_cmap("tab10")(i % 10)
            ax.step(t, low, where="post", color=color, linestyle=("-", "--", "-.", ":")[i % 4],
                    linewidth=1.4, label=f"{c.label}: {c.successes}/{c.n}")
            ax.fill_between(t, low, high, step="post", color=color, alpha=0.15, linewidth=0)
        ax.set_title(task)
        ax.set_xlabel("episode limit T [control steps]")
        ax.set_ylabel("success rate with limit T")
        ax.set_ylim(0.0, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left")
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.suptitle("Success rate by episode limit (one run at the longest limit)")
    fig.tight_layout()
    path = out / "success_by_episode_length.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def draw_figures(cells: Sequence[CellStats], out_dir: str | Path) -> list[Path]:
    """Draw every figure whose cells ``cells`` contain into ``out_dir``; returns the files."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    drawn = [_comparison_figure(cells, spec, out) for spec in FIGURES]
    drawn.append(_pipeline_figure(cells, out))
    drawn.append(_episode_length_figure(cells, out))
    return [p for p in drawn if p is not None]
