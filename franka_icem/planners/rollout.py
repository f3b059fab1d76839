"""Batched open-loop evaluation of action sequences with ``mujoco.batch``.

All candidates of an iteration are simulated in one native call per control step, on all
threads, from the exact current state; no ``MjData`` is allocated per candidate. Between control
steps Python only maps actions to inputs (numpy over the population) and copies qpos/qvel (and
the site and body positions the problem names, computed in the same native call).

The rollout is a replaceable component: a planner simulates through any object with the
:class:`Rollout` protocol (``Planner(problem, rollout=...)``); :class:`BatchRollout` is the
default.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import PlanningError
from franka_icem.planners.problem import RolloutProblem, RolloutStates

__all__ = ["BatchRollout", "Rollout", "RolloutResult"]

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
        site_pos: name -> (n, h, 3) [m] for the problem's sites (empty without).
        body_pos: name -> (n, h, 3) [m] for the problem's bodies (empty without).
    """

    returns: Array
    rewards: Array
    qpos: Array
    qvel: Array
    site_pos: Mapping[str, Array] = field(default_factory=dict)
    body_pos: Mapping[str, Array] = field(default_factory=dict)


class Rollout(Protocol):
    """What a planner needs from the component that simulates its candidates.

    :class:`BatchRollout` is the default; pass another to ``Planner(problem, rollout=...)``
    (e.g. a learned model, or a simulator other than ``mujoco.batch``). It must hold at least
    the planner's ``PlannerConfig.max_population()`` sequences and ``robust_trials`` starts.
    """

    problem: RolloutProblem
    max_population: int
    trials: int
    physics_steps: int
    """Physics steps simulated so far (the planner reports the difference per step)."""

    def evaluate(self, state: Array, actions: Array, starts: Array | None = None,
                 score: str = "mean", quantile: float = 0.25) -> RolloutResult:
        """Simulate (n, h, d) ``actions`` from ``state`` (or every one of ``starts``) and score them."""
        ...

    def advance(self, states: Array, action: Array) -> Array:
        """(m, nstate) ``states`` after one control step under the same (d,) ``action``."""
        ...

    def set_episode(self, episode: Any) -> None:
        """Use other per-episode data (goals) from now on."""
        ...


STATE_FIELDS = ("time", "qpos", "qvel", "act", "history", "qacc_warmstart", "ctrl", "qfrc_applied",
                "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat", "userdata", "plugin_state", "plastic")
"""The MjData fields of a batch's mjSTATE_INTEGRATION rows (``SimView.state`` names)."""


class _BatchView:
    """:class:`~franka_icem.planners.problem.SimView` over simulations 0..n-1 of a batch."""

    def __init__(self, rollout: BatchRollout, n: int) -> None:
        self._r = rollout
        self._n = n

    @property
    def n(self) -> int:
        return self._n

    @property
    def episode(self) -> Any:
        return self._r.problem.episode

    def state(self, name: str) -> Array:
        if name not in STATE_FIELDS:
            raise PlanningError(f"{name!r} is no state field; valid: {', '.join(STATE_FIELDS)}")
        return self._r.batch.bind(name)[: self._n]

    @property
    def qpos(self) -> Array:
        return self._r._qpos[: self._n]

    @property
    def qvel(self) -> Array:
        return self._r._qvel[: self._n]

    @property
    def ctrl(self) -> Array:
        return self._r._ctrl[: self._n]

    @property
    def mocap_pos(self) -> Array:
        return self.state("mocap_pos")

    @property
    def mocap_quat(self) -> Array:
        return self.state("mocap_quat")

    def site_pos(self, name: str) -> Array:
        return self._r._positions("site_xpos", self._r._site_index, name, "site")[: self._n]

    def body_pos(self, name: str) -> Array:
        return self._r._positions("xpos", self._r._body_index, name, "body")[: self._n]

    def body_quat(self, name: str) -> Array:
        return self._r._positions("xquat", self._r._body_index, name, "body")[: self._n]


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
        self._site_index = {name: i for name, i in zip(problem.sites, problem.site_ids, strict=True)}
        self._body_index = {name: i for name, i in zip(problem.bodies, problem.body_ids, strict=True)}
        self._generic = (problem.apply_action is not None or problem.after_step is not None
                         or problem.needs_positions)
        if problem.sites:
            self.batch.bind("site_xpos")
        if problem.bodies:
            self.batch.bind("xpos")
            self.batch.bind("xquat")

    def set_episode(self, episode: Any) -> None:
        """Use other per-episode data (goals) from now on (the batch is kept)."""
        self.problem = self.problem.with_episode(episode)

    def _positions(self, field_name: str, index: dict[str, int], name: str, label: str) -> Array:
        if name not in index:
            plural = "sites" if label == "site" else "bodies"
            raise PlanningError(f"{label} {name!r} is not one of the problem's {plural} "
                                f"({', '.join(index) or 'none'}); name it in RolloutProblem.{plural}")
        return self.batch.bind(field_name)[:, index[name]]

    def _load(self, n: int, states: Array) -> None:
        """Write the start states of simulations 0..n-1 (and their positions, if the problem
        names sites or bodies)."""
        self.batch.state[:n] = states
        if self.problem.needs_positions:
            self.batch.forward(self._ids[n], stage=mujoco.mjtStage.mjSTAGE_POS)

    def _record_positions(self, n: int, h: int) -> tuple[dict[str, Array], dict[str, Array]]:
        sites = {name: np.empty((n, h, 3)) for name in self.problem.sites}
        bodies = {name: np.empty((n, h, 3)) for name in self.problem.bodies}
        return sites, bodies

    def observe(self, states: Array) -> RolloutStates:
        """The recorded-state view of ``states`` themselves, h = 1 (for success and distance
        tests on the real system, with the same site and body positions the reward sees).

        Args:
            states: (m, nstate) mjSTATE_INTEGRATION vectors, m <= the batch size.

        Returns:
            :class:`RolloutStates` of shapes (m, 1, ...); ``actions`` is (m, 0, d).
        """
        states = self._check_states(states)
        m = states.shape[0]
        self._load(m, states)
        site_xpos = self.batch.bind("site_xpos") if self.problem.sites else None
        xpos = self.batch.bind("xpos") if self.problem.bodies else None
        return RolloutStates(
            qpos=np.array(self._qpos[:m])[:, None], qvel=np.array(self._qvel[:m])[:, None],
            actions=np.zeros((m, 0, self.problem.action_dim)),
            site_pos={nm: np.array(site_xpos[:m, i])[:, None]  # type: ignore[index]
                      for nm, i in self._site_index.items()},
            body_pos={nm: np.array(xpos[:m, i])[:, None]  # type: ignore[index]
                      for nm, i in self._body_index.items()},
            episode=self.problem.episode,
        )

    def _check_states(self, states: Array) -> Array:
        states = np.asarray(states, dtype=np.float64)
        m = states.shape[0] if states.ndim == 2 else -1
        if states.ndim != 2 or states.shape[1] != self.problem.state_size or m > len(self._ids) - 1:
            raise PlanningError(f"states must have shape (m, {self.problem.state_size}) with m <= "
                                f"{len(self._ids) - 1}, got {states.shape}")
        return states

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
            site_pos={nm: p.reshape(n, k, h, 3)[:, 0] for nm, p in res.site_pos.items()},
            body_pos={nm: p.reshape(n, k, h, 3)[:, 0] for nm, p in res.body_pos.items()},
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
        states = self._check_states(states)
        m = states.shape[0]
        if self._generic:
            self._load(m, states)
        else:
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
        problem = self.problem
        if not self._generic:  # controls only: the planner's original fast path
            assert problem.action_to_ctrl is not None
            self._ctrl[:n] = problem.action_to_ctrl(self._qpos[:n], self._qvel[:n], self._ctrl[:n], action)
            self.batch.step(self._ids[n], nstep=problem.substeps)
            return
        view = _BatchView(self, n)
        if problem.apply_action is not None:
            problem.apply_action(view, action)
        else:
            assert problem.action_to_ctrl is not None
            self._ctrl[:n] = problem.action_to_ctrl(self._qpos[:n], self._qvel[:n], self._ctrl[:n], action)
        current = problem.needs_positions and problem.positions == "current"
        if problem.after_step is None:
            stage = mujoco.mjtStage.mjSTAGE_POS if current else mujoco.mjtStage.mjSTAGE_NONE
            self.batch.step(self._ids[n], nstep=problem.substeps, stage=stage)
            return
        self.batch.step(self._ids[n], nstep=problem.substeps)
        problem.after_step(view)
        if current:
            self.batch.forward(self._ids[n], stage=mujoco.mjtStage.mjSTAGE_POS)

    def _simulate(self, states: Array, actions: Array) -> RolloutResult:
        """Simulate sequence i from ``states[i]`` (or the one state, broadcast)."""
        n, h, _ = actions.shape
        nq, nv = self._qpos.shape[1], self._qvel.shape[1]
        qpos = np.empty((n, h, nq))
        qvel = np.empty((n, h, nv))
        sites, bodies = self._record_positions(n, h)
        substeps = self.problem.substeps
        try:
            if self._generic:
                self._load(n, states)
            else:
                self.batch.state[:n] = states
            for t in range(h):
                self._control_step(n, actions[:, t])
                qpos[:, t] = self._qpos[:n]
                qvel[:, t] = self._qvel[:n]
                for name, i in self._site_index.items():
                    sites[name][:, t] = self.batch.bind("site_xpos")[:n, i]
                for name, i in self._body_index.items():
                    bodies[name][:, t] = self.batch.bind("xpos")[:n, i]
        except mujoco.batch.SimulationError as exc:
            raise PlanningError(f"a candidate rollout failed: {exc}") from exc
        self.physics_steps += n * h * substeps
        problem = self.problem
        if problem.reward is not None:
            rewards = np.asarray(problem.reward(qpos, qvel, actions), dtype=np.float64)
        else:
            assert problem.state_reward is not None
            rewards = np.asarray(problem.state_reward(RolloutStates(
                qpos=qpos, qvel=qvel, actions=actions, site_pos=sites, body_pos=bodies,
                episode=problem.episode)), dtype=np.float64)
        if rewards.shape != (n, h):
            raise PlanningError(f"reward must return shape ({n}, {h}), got {rewards.shape}")
        return RolloutResult(returns=rewards.sum(axis=1), rewards=rewards, qpos=qpos, qvel=qvel,
                             site_pos=sites, body_pos=bodies)
