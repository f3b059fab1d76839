"""Batched open-loop evaluation of action sequences with ``mujoco.batch``.

All candidates of an iteration are simulated in one native call per control step, on all
threads, from the exact current state; no ``MjData`` is allocated per candidate. Between control
steps Python only maps actions to controls (numpy over the population) and copies qpos/qvel.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import PlanningError
from franka_icem.planners.problem import RolloutProblem

__all__ = ["BatchRollout", "RolloutResult"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RolloutResult:
    """Outcome of simulating n action sequences.

    Attributes:
        returns: (n,) sum of rewards over the horizon.
        rewards: (n, h) per-step rewards.
        qpos: (n, h, nq) state after each control step.
        qvel: (n, h, nv).
    """

    returns: Array
    rewards: Array
    qpos: Array
    qvel: Array


class BatchRollout:
    """Simulates populations of action sequences of one RolloutProblem.

    Args:
        problem: the planning problem.
        max_population: the most sequences one call will simulate.
        threads: physics threads (0 = all cores).
        trials: start states per sequence (robust planning: :meth:`evaluate` with ``starts``);
            the batch holds ``max_population * trials`` simulations.
    """

    def __init__(self, problem: RolloutProblem, max_population: int, threads: int = 0,
                 trials: int = 1) -> None:
        if max_population < 1:
            raise PlanningError(f"max_population must be >= 1, got {max_population}")
        if trials < 1:
            raise PlanningError(f"trials must be >= 1, got {trials}")
        self.problem = problem
        self.max_population = int(max_population)
        self.trials = int(trials)
        self.batch = mujoco.batch.Batch(problem.model, nsim=self.max_population * self.trials,
                                        nthread=threads)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._ids = [np.arange(n, dtype=np.int32) for n in range(self.max_population * self.trials + 1)]
        self.physics_steps = 0
        """Physics steps simulated so far (all candidates, all calls)."""

    def evaluate(self, state: Array, actions: Array, starts: Array | None = None,
                 score: str = "mean", quantile: float = 0.25) -> RolloutResult:
        """Simulate ``actions`` from ``state`` and score them with the problem's reward.

        Args:
            state: (nstate,) mjSTATE_INTEGRATION vector every candidate starts from.
            actions: (n, h, d) action sequences (already inside the action box).
            starts: (k, nstate) robust planning: every sequence is simulated from each of these
                start states (k <= ``trials``) instead of ``state`` alone, and its return is
                ``score`` over them: their ``"mean"``, or their ``quantile`` (``"quantile"``).
                The recorded states are those of the first start (give ``state`` there).

        Returns:
            The returns, rewards (mean over the starts) and recorded states.

        Raises:
            PlanningError: on a population larger than ``max_population``, a state of the wrong
                size, or a simulation that fails (e.g. diverges).
        """
        n = actions.shape[0]
        if n > self.max_population:
            raise PlanningError(f"population {n} exceeds the batch size {self.max_population}")
        if state.shape != (self.problem.state_size,):
            raise PlanningError(
                f"state must have shape ({self.problem.state_size},), got {state.shape}"
            )
        if starts is not None:
            return self._evaluate_robust(np.asarray(starts, dtype=np.float64), actions, score, quantile)
        return self._simulate(state[None, :], actions)

    def _evaluate_robust(self, starts: Array, actions: Array, score: str, quantile: float) -> RolloutResult:
        k = starts.shape[0]
        if starts.ndim != 2 or starts.shape[1] != self.problem.state_size or not 1 <= k <= self.trials:
            raise PlanningError(f"starts must have shape (k, {self.problem.state_size}) with 1 <= k <= "
                                f"{self.trials}, got {starts.shape}")
        n, h, _ = actions.shape
        # sequence-major: simulation c * k + j runs sequence c from start j
        res = self._simulate(np.tile(starts, (n, 1)), np.repeat(actions, k, axis=0))
        per_start = res.returns.reshape(n, k)
        if score == "mean":
            returns = per_start.mean(axis=1)
        elif score == "quantile":
            returns = np.quantile(per_start, quantile, axis=1)
        else:
            raise PlanningError(f"unknown robust score {score!r}; valid: 'mean', 'quantile'")
        return RolloutResult(
            returns=returns,
            rewards=res.rewards.reshape(n, k, h).mean(axis=1),
            qpos=res.qpos.reshape(n, k, h, -1)[:, 0],
            qvel=res.qvel.reshape(n, k, h, -1)[:, 0],
        )

    def advance(self, states: Array, action: Array) -> Array:
        """Step each of ``states`` one control step under the same ``action``, as the real system
        steps (robust planning's scenario worlds follow the executed actions this way).

        Args:
            states: (m, nstate) mjSTATE_INTEGRATION vectors, m <= the batch size.
            action: (d,) the executed action.

        Returns:
            (m, nstate) the states after the step.
        """
        states = np.asarray(states, dtype=np.float64)
        m = states.shape[0]
        if states.ndim != 2 or states.shape[1] != self.problem.state_size or m > len(self._ids) - 1:
            raise PlanningError(f"states must have shape (m, {self.problem.state_size}) with m <= "
                                f"{len(self._ids) - 1}, got {states.shape}")
        self.batch.state[:m] = states
        act = np.broadcast_to(np.asarray(action, dtype=np.float64), (m, self.problem.action_dim))
        try:
            self._control_step(m, act)
        except mujoco.batch.SimulationError as exc:
            raise PlanningError(f"a scenario world failed to step: {exc}") from exc
        self.physics_steps += m * self.problem.substeps
        return np.array(self.batch.state[:m])

    def _control_step(self, n: int, action: Array) -> None:
        """One control step of simulations 0..n-1: ``action`` (n, d) mapped to controls from their
        current states, then ``substeps`` physics steps (raises ``mujoco.batch.SimulationError``)."""
        self._ctrl[:n] = self.problem.action_to_ctrl(self._qpos[:n], self._qvel[:n], self._ctrl[:n], action)
        self.batch.step(self._ids[n], nstep=self.problem.substeps)

    def _simulate(self, states: Array, actions: Array) -> RolloutResult:
        """Simulate sequence i from ``states[i]`` (or the one state, broadcast)."""
        n, h, _ = actions.shape
        self.batch.state[:n] = states
        nq, nv = self._qpos.shape[1], self._qvel.shape[1]
        qpos = np.empty((n, h, nq))
        qvel = np.empty((n, h, nv))
        substeps = self.problem.substeps
        try:
            for t in range(h):
                self._control_step(n, actions[:, t])
                qpos[:, t] = self._qpos[:n]
                qvel[:, t] = self._qvel[:n]
        except mujoco.batch.SimulationError as exc:
            raise PlanningError(f"a candidate rollout failed: {exc}") from exc
        self.physics_steps += n * h * substeps
        rewards = np.asarray(self.problem.reward(qpos, qvel, actions), dtype=np.float64)
        if rewards.shape != (n, h):
            raise PlanningError(f"reward must return shape ({n}, {h}), got {rewards.shape}")
        return RolloutResult(returns=rewards.sum(axis=1), rewards=rewards, qpos=qpos, qvel=qvel)
