"""score_robustness: replay one trajectory, open loop as the robot runs it, on N tables drawn from
the twin's robustness envelope, and report in how many the task still succeeds.

Each trial builds the FR3 scene of its perturbed twin (:mod:`franka_icem.robustness.envelope`),
replays the unchanged trajectory with the trial's delays through
:func:`~franka_icem.replay.replay_trajectory` and keeps its verdict, failure kinds
(:mod:`franka_icem.robustness.failures`) and object errors. Trials run in parallel worker
processes; trial ``t`` of seed ``s`` is the same table whatever the number of workers.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.errors import ConfigError
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.replay import FR3Scene, ReplayConfig, ReplayReport, episode_from_plan, replay_trajectory
from franka_icem.robustness.envelope import (
    Perturbation,
    draw_perturbation,
    perturb_replay_config,
    perturb_scene,
)
from franka_icem.robustness.failures import FAILURE_KINDS, failure_kinds
from franka_icem.scene.config import RobustnessEnvelope, TwinConfig
from franka_icem.stats import wilson_interval
from franka_icem.tasks import Episode

__all__ = [
    "MAX_TRIALS",
    "RobustnessReport",
    "TrialResult",
    "replay_trial",
    "score_file",
    "score_robustness",
]

MAX_TRIALS = 10_000
"""Upper bound of ``trials`` (a typo guard; 20-100 is the useful range)."""


@dataclass(frozen=True)
class TrialResult:
    """One trial's outcome.

    Attributes:
        trial: its index (with the run's seed, it reproduces the table).
        passed: the replay passed (task solved, nothing unsafe).
        kinds: the failure kinds it shows (:data:`FAILURE_KINDS` order; empty when passed).
        reasons: the replay's failure reasons.
        object_errors: [m] each object's (or the TCP's) final distance from its goal.
        success_threshold: [m] the task's success distance.
        perturbation: how its table differed from the twin.
        wall_time: [s] compute time of the trial.
    """

    trial: int
    passed: bool
    kinds: tuple[str, ...]
    reasons: tuple[str, ...]
    object_errors: tuple[float, ...]
    success_threshold: float
    perturbation: Perturbation
    wall_time: float

    @property
    def primary(self) -> str | None:
        """The first failure kind, or None when it passed."""
        return self.kinds[0] if self.kinds else None

    @property
    def error_ratio(self) -> float:
        """The largest object error over the success threshold (> 1: off its goal)."""
        if not self.object_errors or self.success_threshold <= 0:
            return 0.0
        return max(self.object_errors) / self.success_threshold

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy."""
        return {"trial": self.trial, "passed": self.passed, "kinds": list(self.kinds),
                "reasons": list(self.reasons), "object_errors": list(self.object_errors),
                "success_threshold": self.success_threshold,
                "perturbation": self.perturbation.to_dict(), "wall_time": self.wall_time}


@dataclass(frozen=True)
class RobustnessReport:
    """In how many plausible versions of the table a trajectory still does its task.

    Attributes:
        task: the task.
        seed: the run's seed (trial ``t`` is the table ``(seed, t)``).
        envelope: the envelope the tables were drawn from.
        results: every trial, by index.
        workers: worker processes used.
        wall_time: [s] of the whole run.
        source: provenance (trajectory, plan and twin files).
    """

    task: str
    seed: int
    envelope: RobustnessEnvelope
    results: tuple[TrialResult, ...]
    workers: int
    wall_time: float
    source: dict[str, Any]

    @property
    def trials(self) -> int:
        """Number of trials."""
        return len(self.results)

    @property
    def successes(self) -> int:
        """Trials that passed."""
        return sum(r.passed for r in self.results)

    @property
    def rate(self) -> float:
        """Success rate (the robustness score)."""
        return self.successes / self.trials if self.trials else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        """95 % Wilson interval of the rate."""
        return wilson_interval(self.successes, self.trials)

    @property
    def failures(self) -> dict[str, int]:
        """Failed trials by primary kind (:data:`FAILURE_KINDS` order, kinds that occurred)."""
        counts = Counter(r.primary for r in self.results if not r.passed)
        return {k: counts[k] for k in FAILURE_KINDS if counts[k]}

    @property
    def kinds_seen(self) -> dict[str, int]:
        """Failed trials showing each kind (a trial may show several)."""
        counts = Counter(k for r in self.results for k in r.kinds)
        return {k: counts[k] for k in FAILURE_KINDS if counts[k]}

    @property
    def worst(self) -> TrialResult | None:
        """The failed trial farthest from its goal, else the passed trial nearest to failing."""
        if not self.results:
            return None
        failed = [r for r in self.results if not r.passed]
        pool = failed or list(self.results)
        return max(pool, key=lambda r: (r.error_ratio, -r.trial))

    def summary(self) -> dict[str, Any]:
        """What the export manifest and ``pipeline`` record: the score without the trials."""
        lo, hi = self.interval
        worst = self.worst
        return {
            "score": self.rate, "successes": self.successes, "trials": self.trials,
            "wilson95": [lo, hi], "seed": self.seed, "failures": self.failures,
            "worst_trial": None if worst is None else {
                "trial": worst.trial, "passed": worst.passed, "kinds": list(worst.kinds),
                "reproduce": f"--seed {self.seed} --trial {worst.trial}"},
            "envelope": self.envelope.to_dict(),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy with every trial."""
        return {"task": self.task, **self.summary(), "kinds_seen": self.kinds_seen,
                "workers": self.workers, "wall_time": self.wall_time, "source": dict(self.source),
                "results": [r.to_dict() for r in self.results]}


def replay_trial(traj: JointTrajectory, plan: CartesianPlan, twin: TwinConfig, seed: int, trial: int,
                 config: ReplayConfig | None = None, episode: Episode | None = None,
                 ) -> tuple[ReplayReport, FR3Scene, Perturbation]:
    """Replay ``traj`` on trial ``trial``'s table of seed ``seed`` (for one trial in detail, video).

    Returns:
        (the replay report, the trial's FR3 scene, its perturbation).
    """
    episode = episode or episode_from_plan(plan)
    p = draw_perturbation(twin.robustness, twin, seed, trial)
    cfg, ep = perturb_scene(twin, episode, p)
    scene = FR3Scene(cfg)
    report = replay_trajectory(traj, plan, cfg, perturb_replay_config(config or ReplayConfig(), p),
                               episode=ep, scene=scene)
    return report, scene, p


def _run_trial(traj: JointTrajectory, plan: CartesianPlan, twin: TwinConfig, episode: Episode,
               config: ReplayConfig, seed: int, trial: int) -> TrialResult:
    wall = time.perf_counter()
    report, _, p = replay_trial(traj, plan, twin, seed, trial, config, episode)
    return TrialResult(trial=trial, passed=report.passed, kinds=failure_kinds(report),
                       reasons=report.reasons, object_errors=tuple(float(e) for e in report.object_errors),
                       success_threshold=float(report.success_threshold), perturbation=p,
                       wall_time=time.perf_counter() - wall)


_WORKER_INPUTS: tuple[Any, ...] = ()


def _init_worker(inputs: tuple[Any, ...]) -> None:
    global _WORKER_INPUTS
    _WORKER_INPUTS = inputs


def _worker_trial(trial: int) -> TrialResult:
    traj, plan, twin, episode, config, seed = _WORKER_INPUTS
    return _run_trial(traj, plan, twin, episode, config, seed, trial)


def score_robustness(
    traj: JointTrajectory,
    plan: CartesianPlan,
    twin: TwinConfig,
    trials: int = 20,
    seed: int = 0,
    workers: int = 1,
    config: ReplayConfig | None = None,
    episode: Episode | None = None,
    progress: Callable[[int, int, TrialResult], None] | None = None,
    source: dict[str, Any] | None = None,
) -> RobustnessReport:
    """Replay ``traj`` on ``trials`` tables drawn from ``twin.robustness`` and score it.

    Args:
        traj: the exported 1 kHz trajectory, replayed unchanged (open loop).
        plan: the plan it came from (episode, task).
        twin: the twin description; its ``robustness`` table is the envelope.
        trials: number of tables, 1 to :data:`MAX_TRIALS`.
        seed: seed of the draws (trial ``t`` is the table ``(seed, t)``).
        workers: worker processes (0: one per core; at most ``trials``).
        config: replay settings (default ``ReplayConfig(record_qpos=False)``); the trials add
            their delays.
        episode: the episode (default: the plan's).
        progress: called as ``progress(done, trials, result)`` after every trial.
        source: provenance stored in the report.

    Raises:
        ConfigError: for trials or workers out of range, or inputs that do not belong together.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
        raise ConfigError(f"trials must be an integer in [1, {MAX_TRIALS}], got {trials!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ConfigError(f"workers must be an integer >= 0 (0 = one per core), got {workers!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    wall = time.perf_counter()
    config = config or ReplayConfig(record_qpos=False)
    episode = episode or episode_from_plan(plan)
    n_workers = min(trials, workers or os.cpu_count() or 1)
    results: dict[int, TrialResult] = {}

    def done(result: TrialResult) -> None:
        results[result.trial] = result
        if progress is not None:
            progress(len(results), trials, result)

    if n_workers <= 1:
        for t in range(trials):
            done(_run_trial(traj, plan, twin, episode, config, seed, t))
    else:
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_init_worker,
                                    initargs=((traj, plan, twin, episode, config, seed),)) as pool:
            futures = [pool.submit(_worker_trial, t) for t in range(trials)]
            try:
                for fut in cf.as_completed(futures):
                    done(fut.result())
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    return RobustnessReport(task=twin.task, seed=seed, envelope=twin.robustness,
                            results=tuple(results[t] for t in range(trials)), workers=n_workers,
                            wall_time=time.perf_counter() - wall, source=dict(source or {}))


def score_file(
    trajectory_path: str | Path,
    plan: str | Path | None = None,
    twin: str | Path | None = None,
    fmt: str | None = None,
    **kwargs: Any,
) -> RobustnessReport:
    """:func:`score_robustness` of a trajectory file; plan and twin are found as ``replay`` finds them."""
    from franka_icem.replay.sources import load_replay_inputs

    inputs = load_replay_inputs(trajectory_path, plan, twin, fmt)
    return score_robustness(inputs.trajectory, inputs.plan, inputs.twin, source=inputs.source(), **kwargs)
