"""Run the episodes of an experiment in parallel and append their rows to a results file.

The default backend is a local :class:`concurrent.futures.ProcessPoolExecutor` whose workers are
started with ``spawn`` (or ``forkserver``): MuJoCo and the planner's native thread pools are not
safe to ``fork``. ``--ray`` / ``--ray-address`` run the same episodes as Ray tasks
(:mod:`franka_icem.experiments.ray_backend`). Either way the rows are written by the calling
process, one at a time, as episodes finish.

Workers and threads: with ``workers = W`` (default: the cores this process may use) each
episode's planner gets ``threads = max(1, cores // W)`` physics threads, so ``W * threads <=
cores``. Batched rollouts give the same result on any thread count (each candidate is simulated
independently), so ``threads`` is recorded in every row but is not part of the episode's id.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError, FrankaIcemError
from franka_icem.experiments.episode import run_episode
from franka_icem.experiments.grid import EpisodeSpec
from franka_icem.experiments.results import ResultsFile, read_results

__all__ = [
    "START_METHODS",
    "ExperimentError",
    "RunPlan",
    "RunProgress",
    "RunSummary",
    "RunnerConfig",
    "available_cores",
    "default_artifacts_dir",
    "plan_run",
    "run_experiment",
]

log = logging.getLogger(__name__)

START_METHODS = ("spawn", "forkserver")
"""Process start methods the local pool accepts (``fork`` is refused: MuJoCo + fork is unsafe)."""


class ExperimentError(FrankaIcemError):
    """An experiment cannot go on (a worker process died, the Ray cluster is gone)."""


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class RunnerConfig:
    """How to run an experiment.

    Attributes:
        workers: parallel episodes of the local pool (0: one per core). With ``--ray`` on a
            local instance, the instance gets ``workers * threads`` CPUs (0: all cores).
        threads: physics threads per episode (0: ``max(1, cores // workers)`` locally, 1 on
            Ray); on Ray also the ``num_cpus`` of each task.
        start_method: ``spawn`` or ``forkserver`` for the local pool.
        artifacts_dir: where pipeline episodes write their files (None:
            ``<results stem>_episodes/`` beside the results file).
        retry_errors: run again the episodes whose only rows are errors (the new row is
            appended; reports use an episode's latest ok row).
        ray: run on a local Ray instance.
        ray_address: run on the Ray cluster at this address (``auto``, ``ray://host:10001``).
    """

    workers: int = 0
    threads: int = 0
    start_method: str = "spawn"
    artifacts_dir: Path | None = None
    retry_errors: bool = False
    ray: bool = False
    ray_address: str | None = None

    def __post_init__(self) -> None:
        if self.workers < 0:
            raise ConfigError(f"workers must be >= 0 (0 = one per core), got {self.workers}")
        if self.threads < 0:
            raise ConfigError(f"threads must be >= 0 (0 = cores // workers), got {self.threads}")
        if self.start_method not in START_METHODS:
            raise ConfigError(
                f"unknown start method {self.start_method!r}; valid: {', '.join(START_METHODS)}")

    @property
    def uses_ray(self) -> bool:
        """Whether the episodes run as Ray tasks."""
        return self.ray or self.ray_address is not None

    def resolved_workers_threads(self, cores: int | None = None) -> tuple[int, int]:
        """(workers, threads per episode) for ``cores`` cores (default: :func:`available_cores`)."""
        cores = cores or available_cores()
        if self.uses_ray:
            return self.workers, self.threads or 1
        workers = self.workers or cores
        threads = self.threads or max(1, cores // workers)
        if workers * threads > cores:
            log.warning("%d workers x %d threads oversubscribe the %d cores", workers, threads, cores)
        return workers, threads


@dataclass(frozen=True)
class RunPlan:
    """What a run will do (``--dry-run`` prints it).

    Attributes:
        episodes: every episode of the grid.
        pending: the episodes still to run.
        done: episodes of the grid that already have a row.
        done_with_errors: of those, the ones whose only rows are errors.
        other_rows: rows in the file that belong to no episode of this grid.
        workers: parallel episodes (0 for a Ray cluster: its CPUs decide).
        threads: physics threads per episode.
    """

    episodes: tuple[EpisodeSpec, ...]
    pending: tuple[EpisodeSpec, ...]
    done: int
    done_with_errors: int
    other_rows: int
    workers: int
    threads: int


@dataclass(frozen=True)
class RunProgress:
    """Counts after each finished episode (passed to ``on_row``).

    Attributes:
        finished: episodes finished in this run.
        to_run: episodes this run started with.
        grid_done: episodes of the grid with a row (earlier runs included).
        grid_total: episodes in the grid.
        succeeded: successes among the episodes finished in this run.
        errors: error rows among them.
        elapsed_s: [s] since the run started.
    """

    finished: int
    to_run: int
    grid_done: int
    grid_total: int
    succeeded: int
    errors: int
    elapsed_s: float


@dataclass(frozen=True)
class RunSummary:
    """Outcome of :func:`run_experiment`.

    Attributes:
        results: the results file.
        total: episodes in the grid.
        skipped: episodes that had a row before this run.
        ran: episodes run now.
        succeeded: successes among them.
        errors: error rows among them.
        wall_time_s: [s] of the run.
        workers, threads: as used.
    """

    results: Path
    total: int
    skipped: int
    ran: int
    succeeded: int
    errors: int
    wall_time_s: float
    workers: int
    threads: int


def default_artifacts_dir(results: Path) -> Path:
    """``<dir>/<stem>_episodes`` beside the results file."""
    results = Path(results)
    return results.parent / f"{results.stem}_episodes"


def _split(episodes: Sequence[EpisodeSpec], rows: Sequence[dict[str, str]],
           retry_errors: bool) -> tuple[list[EpisodeSpec], int, int, int]:
    ok_ids = {r["episode_id"] for r in rows if r["status"] == "ok"}
    any_ids = {r["episode_id"] for r in rows}
    grid_ids = {e.episode_id for e in episodes}
    skip = ok_ids if retry_errors else any_ids
    pending = [e for e in episodes if e.episode_id not in skip]
    done = sum(e.episode_id in any_ids for e in episodes)
    errors = sum(e.episode_id in any_ids and e.episode_id not in ok_ids for e in episodes)
    other = len(any_ids - grid_ids)
    return pending, done, errors, other


def plan_run(episodes: Sequence[EpisodeSpec], results: str | Path,
             config: RunnerConfig | None = None) -> RunPlan:
    """What :func:`run_experiment` would run, without running or changing anything.

    Raises:
        ResultsFileError: if ``results`` exists but is not a results file of this version.
    """
    config = config or RunnerConfig()
    path = Path(results)
    rows = read_results(path) if path.is_file() and path.stat().st_size else []
    pending, done, errors, other = _split(episodes, rows, config.retry_errors)
    workers, threads = config.resolved_workers_threads()
    if not config.uses_ray:
        workers = min(workers, max(1, len(pending)))
    return RunPlan(tuple(episodes), tuple(pending), done, errors, other, workers, threads)


Emit = Callable[[dict[str, Any]], None]


def _terminate_workers(executor: ProcessPoolExecutor) -> None:
    """Stop the pool's worker processes now (running episodes are lost, by design)."""
    terminate = getattr(executor, "terminate_workers", None)  # Python >= 3.14
    if callable(terminate):
        terminate()
        return
    # Python < 3.14 has no public way; the executor keeps its processes in ``_processes``.
    for proc in list((getattr(executor, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()


def _run_local(pending: Sequence[EpisodeSpec], workers: int, artifacts: Path | None,
               start_method: str, emit: Emit) -> None:
    ctx = multiprocessing.get_context(start_method)
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    clean = False
    try:
        futures: set[Future[dict[str, Any]]] = {
            executor.submit(run_episode, spec, artifacts) for spec in pending}
        while futures:
            done, futures = wait(futures, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    row = fut.result()
                except BrokenProcessPool as exc:
                    raise ExperimentError(
                        "a worker process died (killed, out of memory or a crash in native code); "
                        "the rows written so far are kept: run the same command again to resume"
                    ) from exc
                emit(row)
        clean = True
    finally:
        if not clean:
            _terminate_workers(executor)
        executor.shutdown(wait=True, cancel_futures=True)


def run_experiment(
    episodes: Sequence[EpisodeSpec],
    results: str | Path,
    config: RunnerConfig | None = None,
    on_row: Callable[[dict[str, Any], RunProgress], None] | None = None,
) -> RunSummary:
    """Run every episode that has no row in ``results`` yet and append a row for each.

    Args:
        episodes: the grid (:meth:`ExperimentSpec.episodes`).
        results: the results CSV (created if missing, resumed if it exists).
        config: backend, workers and threads.
        on_row: called in this process after each row is written (progress bars). An exception
            it raises stops the run; the rows written so far stay.

    Returns:
        The counts of this run.

    Raises:
        ResultsFileError: if ``results`` is not a results file of this version.
        ExperimentError: if a worker process died.
        ConfigError: for bad runner settings or a missing Ray installation.
    """
    config = config or RunnerConfig()
    path = Path(results)
    t0 = time.perf_counter()
    with ResultsFile(path) as out:
        pending, _, _, other = _split(episodes, out.rows, config.retry_errors)
        if other:
            log.info("%s holds %d row(s) of episodes outside this grid; they are kept", path, other)
        workers, threads = config.resolved_workers_threads()
        pending = [e.with_threads(threads) for e in pending]
        artifacts = config.artifacts_dir or default_artifacts_dir(path)
        needs_artifacts = any(e.mode == "pipeline" for e in pending)
        counts = {"finished": 0, "succeeded": 0, "errors": 0}
        grid_ids = {e.episode_id for e in episodes}
        seen = {r["episode_id"] for r in out.rows} & grid_ids

        def emit(row: dict[str, Any]) -> None:
            out.append(row)
            counts["finished"] += 1
            counts["succeeded"] += bool(row.get("success"))
            counts["errors"] += row.get("status") != "ok"
            seen.add(row["episode_id"])
            if on_row is not None:
                on_row(row, RunProgress(
                    finished=counts["finished"], to_run=len(pending), grid_done=len(seen),
                    grid_total=len(grid_ids), succeeded=counts["succeeded"], errors=counts["errors"],
                    elapsed_s=time.perf_counter() - t0))

        if pending:
            log.info("running %d of %d episodes (%s, %d threads each)", len(pending), len(episodes),
                     "Ray" if config.uses_ray else f"{min(workers, len(pending))} workers", threads)
            if config.uses_ray:
                from franka_icem.experiments.ray_backend import run_on_ray

                run_on_ray(pending, threads, artifacts if needs_artifacts else None, emit,
                           address=config.ray_address, workers=workers)
            else:
                _run_local(pending, min(workers, len(pending)), artifacts if needs_artifacts else None,
                           config.start_method, emit)
    return RunSummary(
        results=path, total=len(episodes), skipped=len(episodes) - len(pending),
        ran=counts["finished"], succeeded=counts["succeeded"], errors=counts["errors"],
        wall_time_s=time.perf_counter() - t0, workers=workers, threads=threads)
