"""An experiment run from command-line options: the grid (an experiment file, options replacing
its keys, or the options alone), the runner settings, and what of the grid is still to run.

    options = ExperimentOptions(tasks=("reach",), seeds="0-4", workers=2)
    prepared = prepare_experiment(Path("results/reach.csv"), None, options)
    run_experiment(prepared.episodes, "results/reach.csv", prepared.config)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.experiments.grid import (
    EpisodeSpec,
    ExperimentSpec,
    experiment_from_dict,
    load_experiment,
    parse_seeds,
)
from franka_icem.experiments.runner import RunnerConfig, RunPlan, plan_run
from franka_icem.io_utils import check_output_file
from franka_icem.planners import PLANNER_NAMES
from franka_icem.planners.config_file import planner_config_from_dict, planner_settings_table
from franka_icem.tasks import TASK_NAMES, check_task_name

__all__ = ["ExperimentOptions", "PreparedExperiment", "experiment_from_options", "prepare_experiment"]


@dataclass(frozen=True)
class ExperimentOptions:
    """The options of ``franka-icem experiment`` (None or empty: not given).

    Attributes:
        tasks, planners, rewards, transfer_from: names per axis (one value or several).
        samples, elites, horizon, iterations, max_steps: integer values per axis.
        seeds: a seed range such as ``"0-9"``, ``"0-4,7"`` or ``"3"``.
        settings: planner settings ``KEY=VALUE`` (``transfer.*`` for the transfer sub-table).
        label: label template of every cell.
        mode: ``plan`` or ``pipeline``.
        name: experiment name (default: the file's, else the results file's stem).
        workers, threads, start_method, artifacts_dir, retry_errors, ray, ray_address: the
            :class:`~franka_icem.experiments.runner.RunnerConfig` fields of the same names.
    """

    tasks: Sequence[str] | None = None
    planners: Sequence[str] | None = None
    rewards: Sequence[str] | None = None
    transfer_from: Sequence[str] | None = None
    samples: Sequence[int] | None = None
    elites: Sequence[int] | None = None
    horizon: Sequence[int] | None = None
    iterations: Sequence[int] | None = None
    max_steps: Sequence[int] | None = None
    seeds: str | None = None
    settings: Sequence[str] = ()
    label: str | None = None
    mode: str | None = None
    name: str | None = None
    workers: int = 0
    threads: int = 0
    start_method: str = "spawn"
    artifacts_dir: Path | None = None
    retry_errors: bool = False
    ray: bool = False
    ray_address: str | None = None


@dataclass(frozen=True)
class PreparedExperiment:
    """An experiment ready to run.

    Attributes:
        spec: the grid, with the options applied.
        episodes: every episode of the grid (:meth:`ExperimentSpec.episodes`).
        config: how to run them.
        plan: which of them the results file already holds and which are still to run.
    """

    spec: ExperimentSpec
    episodes: tuple[EpisodeSpec, ...]
    config: RunnerConfig
    plan: RunPlan


def _axis(values: Sequence[Any] | None) -> Any:
    """An option's values as a grid key: None, the one value, or a list (an axis)."""
    if not values:
        return None
    return values[0] if len(values) == 1 else list(values)


def _check_options(spec: Path | None, options: ExperimentOptions) -> dict[str, Any]:
    """Checks the options that name things (tasks, planners, seeds, settings, the Ray backend)
    before any file is read; returns the settings as a ``[planner]`` table."""
    if spec is None and not options.tasks:
        raise ConfigError("give an experiment file or at least --task (valid tasks: "
                          f"{', '.join(TASK_NAMES)})")
    for t in options.tasks or []:
        check_task_name(t)
    for p in options.planners or []:
        if p not in PLANNER_NAMES:
            raise ConfigError(f"unknown planner {p!r}; valid: {', '.join(PLANNER_NAMES)}")
    if options.seeds is not None:
        parse_seeds(options.seeds)
    table = planner_settings_table(list(options.settings))
    planner_config_from_dict(table, origin="--set")  # unknown keys and bad values fail here, naming the key
    if options.ray_address is not None and options.ray:
        raise ConfigError("give --ray (a local instance) or --ray-address ADDR, not both")
    return table


def experiment_from_options(spec: Path | None, output: Path, options: ExperimentOptions) -> ExperimentSpec:
    """The grid of an experiment file (``spec``) with the options replacing the same keys
    everywhere in it, or, without a file, the grid of the options alone (named after the
    results file ``output`` unless ``options.name`` is given).

    Raises:
        ConfigError: for an unknown task, planner or setting, a bad seed range, both Ray
            backends, or an option value the grid rejects.
    """
    table = _check_options(spec, options)
    tasks = list(options.tasks) if options.tasks else None
    exp = load_experiment(spec) if spec is not None else experiment_from_dict(
        {"name": options.name or output.stem, "task": tasks})
    exp = exp.with_overrides(
        mode=options.mode, task=_axis(tasks), planner=_axis(options.planners),
        reward=_axis(options.rewards), transfer_from=_axis(options.transfer_from),
        samples=_axis(options.samples), elites=_axis(options.elites), horizon=_axis(options.horizon),
        iterations=_axis(options.iterations), max_steps=_axis(options.max_steps), seeds=options.seeds,
        label=options.label, settings=table or None)
    if options.name is not None:
        exp = dataclasses.replace(exp, name=options.name)
    return exp


def prepare_experiment(output: Path, spec: Path | None, options: ExperimentOptions) -> PreparedExperiment:
    """Checks the results file ``output``, builds the grid (:func:`experiment_from_options`) and
    its episodes, the runner settings, and the run plan against the rows ``output`` already has.

    Raises:
        ConfigError: for a results file that cannot be written, a bad option (see
            :func:`experiment_from_options` and :class:`RunnerConfig`) or a results file that
            does not fit.
    """
    check_output_file(output, "results file")
    exp = experiment_from_options(spec, output, options)
    episodes = exp.episodes()
    config = RunnerConfig(workers=options.workers, threads=options.threads,
                          start_method=options.start_method, artifacts_dir=options.artifacts_dir,
                          retry_errors=options.retry_errors, ray=options.ray,
                          ray_address=options.ray_address)
    return PreparedExperiment(spec=exp, episodes=episodes, config=config,
                              plan=plan_run(episodes, output, config))
