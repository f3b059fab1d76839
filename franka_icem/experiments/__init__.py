"""Experiments: grids of planning (or full pipeline) episodes, run in parallel locally or on a Ray
cluster, written row by row to a resumable results file, and aggregated into tables and figures.

    spec = load_experiment("docs/experiments/main_result.toml")
    run_experiment(spec.episodes(), "results/main_result.csv", RunnerConfig(workers=2))
    write_report("results/main_result.csv", "results/main_result_report", baseline="iCEM")
"""

from __future__ import annotations

from franka_icem.experiments.comparisons import (
    Comparison,
    compare_cells,
    compare_with_references,
    reference_cells,
)
from franka_icem.experiments.episode import episode_output_dir, run_episode
from franka_icem.experiments.grid import (
    AXIS_KEYS,
    MODES,
    EpisodeSpec,
    ExperimentSpec,
    experiment_from_dict,
    load_experiment,
    parse_seeds,
    planner_display_name,
)
from franka_icem.experiments.options import (
    ExperimentOptions,
    PreparedExperiment,
    experiment_from_options,
    prepare_experiment,
)
from franka_icem.experiments.report import CellStats, ReportResult, aggregate, cells_from_rows, write_report
from franka_icem.experiments.results import (
    COLUMNS,
    ResultsFile,
    ResultsFileError,
    latest_rows,
    read_results,
    write_parquet,
)
from franka_icem.experiments.runner import (
    ExperimentError,
    RunnerConfig,
    RunPlan,
    RunProgress,
    RunSummary,
    available_cores,
    plan_run,
    run_experiment,
)
from franka_icem.stats import wilson_interval

__all__ = [
    "AXIS_KEYS",
    "COLUMNS",
    "MODES",
    "CellStats",
    "Comparison",
    "EpisodeSpec",
    "ExperimentError",
    "ExperimentOptions",
    "ExperimentSpec",
    "PreparedExperiment",
    "ReportResult",
    "ResultsFile",
    "ResultsFileError",
    "RunPlan",
    "RunProgress",
    "RunSummary",
    "RunnerConfig",
    "aggregate",
    "available_cores",
    "cells_from_rows",
    "compare_cells",
    "compare_with_references",
    "episode_output_dir",
    "experiment_from_dict",
    "experiment_from_options",
    "latest_rows",
    "load_experiment",
    "parse_seeds",
    "plan_run",
    "planner_display_name",
    "prepare_experiment",
    "read_results",
    "reference_cells",
    "run_episode",
    "run_experiment",
    "wilson_interval",
    "write_parquet",
    "write_report",
]
