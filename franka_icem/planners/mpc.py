"""Model-predictive control: run a planner on a system until success (optionally) or the episode
limit, recording per-step reward, success and a task-defined distance."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from franka_icem.planners.base import Planner, StepInfo
from franka_icem.planners.transfer import TransferRecorder

__all__ = ["MPCProgress", "MPCResult", "MPCSystem", "StepMetrics", "run_mpc"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StepMetrics:
    """What a system reports about its current state after a step (for :class:`MPCResult`).

    Attributes:
        reward: the task's reward of the step just executed (NaN: not given).
        distance: the task-defined distance to success, e.g. [m] object to goal (NaN: not given).
    """

    reward: float = float("nan")
    distance: float = float("nan")


class MPCSystem(Protocol):
    """The "real" system the planner controls (for franka-icem: the twin's own MjData).

    A system may also have ``metrics() -> StepMetrics`` (called after every step); ``run_mpc``
    records its reward and distance per step (NaN for a system without it). And it may have
    ``confirm_success() -> bool``: asked once success has held for the settle steps, before
    ``run_mpc`` stops; False (e.g. the objects would not stay in place once the robot comes to
    rest) keeps it planning. It must leave the system as it found it. And ``failed() -> bool``,
    asked after every step: True means no later step can make the run a success (for the twin:
    the hand housing broke its clearance), and ``run_mpc`` stops there.
    """

    def get_state(self) -> Array:
        """(nstate,) mjSTATE_INTEGRATION vector."""
        ...

    def step(self, action: Array) -> None:
        """Apply one action for one control step."""
        ...

    def is_success(self) -> bool:
        """Whether the task's success test holds now."""
        ...


@dataclass(frozen=True)
class MPCProgress:
    """Progress of an MPC run after one control step (passed to the progress callback)."""

    step: int
    max_steps: int
    best_return: float
    rollouts_per_s: float
    physics_steps_per_s: float
    elapsed: float
    success: bool


@dataclass(frozen=True)
class MPCResult:
    """Outcome of an MPC episode.

    Attributes:
        actions: (T, d) the executed actions.
        success: whether the success test held when the run stopped.
        steps: T, control steps executed.
        wall_time: [s] planning and stepping time.
        planning_time: [s] time inside the planner.
        physics_steps: physics steps the planner simulated.
        rollouts: sequences the planner simulated.
        best_returns: (T,) best return seen at each step.
        step_rewards: (T,) the system's reward of each executed step (NaN where not reported).
        step_success: (T,) bool, whether the success test held after each step.
        step_distances: (T,) the system's task-defined distance after each step (NaN where not
            reported).
        first_success_step: 1-based step after which the success test first held (0: it held
            at the start), None if it never did.
        unconfirmed_stops: how often success had held for the settle steps but the system's
            ``confirm_success`` refused the stop (MPC planned on).
        failed_at: 1-based step after which the system's ``failed`` reported that no later step
            could succeed, so the run stopped there (None: it did not).
    """

    actions: Array
    success: bool
    steps: int
    wall_time: float
    planning_time: float
    physics_steps: int
    rollouts: int
    best_returns: Array
    step_rewards: Array = field(default_factory=lambda: np.zeros(0))
    step_success: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    step_distances: Array = field(default_factory=lambda: np.zeros(0))
    first_success_step: int | None = None
    unconfirmed_stops: int = 0
    failed_at: int | None = None


def run_mpc(
    system: MPCSystem,
    planner: Planner,
    max_steps: int,
    progress: Callable[[MPCProgress], None] | None = None,
    recorder: TransferRecorder | None = None,
    stop_on_success: bool = True,
    on_step: Callable[[int, StepInfo], None] | None = None,
    settle_steps: int = 0,
    hold_while_settling: tuple[int, ...] = (),
) -> MPCResult:
    """Plan and execute until the system reports success or ``max_steps`` steps.

    Args:
        system: the controlled system.
        planner: a freshly reset planner.
        max_steps: episode limit [control steps].
        progress: called after every step.
        recorder: if given, records each step's elites and distribution (transfer libraries).
        stop_on_success: stop once the success test holds (see ``settle_steps``); False: run
            all ``max_steps`` steps (a benchmark that scores success at the episode's end, as
            gym's Fetch tasks do), the success history is in :attr:`MPCResult.step_success`.
        on_step: called with (step, StepInfo) after every step.
        settle_steps: with ``stop_on_success``, keep planning until the success test has held
            for this many further consecutive steps (0: stop at the first success). A plan that ends
            just inside a threshold is fragile on the real robot; a few more steps of MPC pull
            the objects further in and let them come to rest.
        hold_while_settling: action components kept at their value of the step that reached
            success for as long as success holds (the twin's gripper command: a hand that let go
            of the placed objects, or holds one in the air, keeps doing so instead of closing on
            something while the objects settle).

    Returns:
        The executed actions, statistics and per-step history.
    """
    actions: list[Array] = []
    best: list[float] = []
    history: list[tuple[float, bool, float]] = []
    metrics = getattr(system, "metrics", None)
    confirm: Callable[[], bool] | None = getattr(system, "confirm_success", None)
    failed: Callable[[], bool] | None = getattr(system, "failed", None)
    refused = 0
    failed_at: int | None = None
    physics = rollouts = 0
    planning_time = 0.0
    start = time.perf_counter()
    success = system.is_success()
    first_success: int | None = 0 if success else None
    held = 1 if success else 0
    hold = list(hold_while_settling)
    frozen: Array | None = None
    for t in range(max_steps):
        if success and stop_on_success and held > settle_steps:
            if _confirmed(confirm, t):
                break
            refused += 1
        t0 = time.perf_counter()
        action = planner.plan(system.get_state())
        planning_time += time.perf_counter() - t0
        info = planner.last
        assert info is not None
        if frozen is not None:
            action = action.copy()
            action[hold] = frozen
        system.step(action)
        planner.executed(action)
        actions.append(action)
        best.append(info.best_return)
        physics += info.physics_steps
        rollouts += info.rollouts
        if recorder is not None:
            recorder.record(info.elites, info.elite_returns, info.mean, info.std)
        success = system.is_success()
        m = metrics() if metrics is not None else StepMetrics()
        history.append((float(m.reward), bool(success), float(m.distance)))
        if success and first_success is None:
            first_success = t + 1
        held = held + 1 if success else 0
        if not success:
            frozen = None
        elif frozen is None and hold:
            frozen = np.asarray(action, dtype=np.float64)[hold].copy()
        if on_step is not None:
            on_step(t, info)
        if stop_on_success and failed is not None and failed():
            failed_at, success = t + 1, False
            log.info("step %d: the run can no longer succeed; stopping", t + 1)
        if progress is not None:
            busy = max(planning_time, 1e-9)
            progress(MPCProgress(step=t + 1, max_steps=max_steps, best_return=info.best_return,
                                 rollouts_per_s=rollouts / busy, physics_steps_per_s=physics / busy,
                                 elapsed=time.perf_counter() - start, success=success))
        if failed_at is not None:
            break
    return _result(planner, actions, success, time.perf_counter() - start, planning_time, physics,
                   rollouts, best, history, first_success, refused, failed_at)


def _confirmed(confirm: Callable[[], bool] | None, step: int) -> bool:
    """Whether the system confirms the success it reports (always, without ``confirm_success``)."""
    if confirm is None or confirm():
        return True
    log.debug("step %d: success holds, but the system does not confirm it; planning on", step)
    return False


def _result(planner: Planner, actions: list[Array], success: bool, wall: float, planning_time: float,
            physics: int, rollouts: int, best: list[float], history: list[tuple[float, bool, float]],
            first_success: int | None, unconfirmed: int = 0, failed_at: int | None = None) -> MPCResult:
    d = planner.problem.action_dim
    return MPCResult(
        actions=np.asarray(actions, dtype=np.float64).reshape(-1, d),
        success=bool(success),
        steps=len(actions),
        wall_time=wall,
        planning_time=planning_time,
        physics_steps=physics,
        rollouts=rollouts,
        best_returns=np.asarray(best, dtype=np.float64),
        step_rewards=np.asarray([h[0] for h in history], dtype=np.float64),
        step_success=np.asarray([h[1] for h in history], dtype=bool),
        step_distances=np.asarray([h[2] for h in history], dtype=np.float64),
        first_success_step=first_success,
        unconfirmed_stops=unconfirmed,
        failed_at=failed_at,
    )
