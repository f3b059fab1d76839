"""The CEM family's shared optimiser: one control step of (i)CEM model-predictive control.

Control flow per step (iCEM, Pinneri et al. 2020; see docs/planners.md):

    for iteration i in 0 .. I-1:
        n_i = N if i == 0 else max(2K, N / gamma^i)             population decay
        A   = clip(mean + std * colored_noise(beta), low, high)
        last iteration: A[0] = mean                              the mean as a candidate
        i == 0: + shifted elites of the previous step (fraction_elites_reused of K)
                + injected sequences (iCEM+TL: upstream elites)
        simulate all of them from the current state in one batched call
        i > 0: + the kept elites of iteration i - 1 (fraction_elites_kept of K, not re-simulated)
        elites = best K by return (or by quotas, iCEM+TL)
        mean, std = (1 - alpha) * elite stats + alpha * (mean, std)
    execute the first action of the best sequence seen in this step
    shift the mean one step in time; reset the std

Random Shooting, CEM, iCEM and iCEM+TL are presets or small subclasses of :class:`Planner`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, PlanningError
from franka_icem.planners.colored_noise import colored_noise
from franka_icem.planners.config import PlannerConfig
from franka_icem.planners.problem import RolloutProblem
from franka_icem.planners.rollout import BatchRollout, Rollout

__all__ = ["ORIGIN_REUSED", "ORIGIN_SAMPLED", "ORIGIN_TRANSFERRED", "Planner", "StepInfo"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

ORIGIN_SAMPLED = 0
"""Tag of a freshly sampled candidate (the mean included)."""
ORIGIN_REUSED = 1
"""Tag of an elite shifted from the previous control step."""
ORIGIN_TRANSFERRED = 2
"""Tag of an injected (upstream, iCEM+TL) sequence."""

_KEEP: Any = object()
"""``Planner.reset``'s default: keep the problem's episode data."""


@dataclass(frozen=True)
class StepInfo:
    """What one control step of the planner did.

    Attributes:
        action: (d,) the action to execute.
        best_return: return of the best sequence seen in the step.
        best_actions: (h, d) that sequence.
        elites: (K, h, d) elite set after the last iteration.
        elite_returns: (K,) their returns.
        mean, std: (h, d) sampling distribution after the last iteration (before shifting).
        rollouts: sequences simulated in the step.
        physics_steps: physics steps simulated in the step.
    """

    action: Array
    best_return: float
    best_actions: Array
    elites: Array
    elite_returns: Array
    mean: Array
    std: Array
    rollouts: int
    physics_steps: int


class Planner:
    """iCEM model-predictive planner on a :class:`RolloutProblem`.

    Args:
        problem: the planning problem (model, action mapping, reward).
        config: planner settings.
        seed: seed or generator for all sampling (same seed, same plan).
        extra_capacity: additional sequences a subclass injects per step.
        rollout: the component that simulates the candidates (see
            :class:`~franka_icem.planners.rollout.Rollout`); None: a :class:`BatchRollout` of
            ``problem`` sized for this planner.

    Raises:
        ConfigError: robust planning on a problem without ``perturb``, or a ``rollout`` too small
            for the population or the robust trials.
    """

    name = "icem"

    def __init__(
        self,
        problem: RolloutProblem,
        config: PlannerConfig | None = None,
        seed: int | np.random.Generator | None = 0,
        extra_capacity: int = 0,
        rollout: Rollout | None = None,
    ) -> None:
        self.problem = problem
        self.config = self.preset(config or PlannerConfig())
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.low = problem.action_low
        self.high = problem.action_high
        self._mid = 0.5 * (self.high + self.low)
        self._half = 0.5 * (self.high - self.low)
        if self.config.robust_trials > 1 and problem.perturb is None:
            raise ConfigError(
                f"robust_trials = {self.config.robust_trials} needs a problem that can perturb its "
                f"start state (RolloutProblem.perturb); {problem.name!r} has none: use robust_trials = 1"
            )
        population = self.config.max_population(extra_capacity)
        if rollout is None:
            rollout = BatchRollout(problem, population, threads=self.config.threads,
                                   trials=self.config.robust_trials)
        elif rollout.max_population < population or rollout.trials < self.config.robust_trials:
            raise ConfigError(
                f"the rollout holds {rollout.max_population} sequences x {rollout.trials} starts; this "
                f"planner needs {population} x {self.config.robust_trials}"
            )
        self.rollout: Rollout = rollout
        self.step_index = 0
        self.last: StepInfo | None = None
        self.reset()

    @classmethod
    def preset(cls, config: PlannerConfig) -> PlannerConfig:
        """The settings this planner forces on top of ``config`` (none for iCEM)."""
        return config

    # --- distribution ----------------------------------------------------------------------
    def default_distribution(self) -> tuple[Array, Array]:
        """(mean, std), each (h, d): the box centre and ``init_std`` of the half range."""
        h, d = self.config.horizon, self.problem.action_dim
        mean = np.broadcast_to(self._mid, (h, d)).copy()
        std = np.broadcast_to(self.config.init_std * self._half, (h, d)).copy()
        return mean, std

    def initial_distribution(self) -> tuple[Array, Array]:
        """(mean, std), each (h, d), at the start of an episode."""
        return self.default_distribution()

    def reset(self, episode: Any = _KEEP) -> None:
        """Start a new episode: initial distribution, no elites.

        Args:
            episode: the new episode's data (goals; :attr:`RolloutProblem.episode`), given to the
                problem's callbacks from now on; left out: keep the current one.
        """
        if episode is not _KEEP:
            self.problem = self.problem.with_episode(episode)
            self.rollout.set_episode(episode)
        self.mean, self.std = self.initial_distribution()
        self._elites: Array | None = None
        self.step_index = 0
        self.last = None
        self._worlds: Array | None = None
        self._pending: Array | None = None

    def sample(self, n: int) -> Array:
        """(n, h, d) fresh candidates from the current distribution, clipped to the box."""
        h, d = self.config.horizon, self.problem.action_dim
        noise = colored_noise(self.config.noise_beta, (n, d, h), self.rng,
                              self.config.noise_normalisation).transpose(0, 2, 1)
        return np.clip(self.mean + self.std * noise, self.low, self.high)

    # --- hooks for subclasses -----------------------------------------------------------------
    def injected_sequences(self) -> Array | None:
        """(m, h, d) sequences to evaluate in iteration 0 besides the samples (none here)."""
        return None

    def select_elites(self, returns: Array, origins: NDArray[np.int8]) -> NDArray[np.intp]:
        """Indices of the K elites among candidates with ``returns`` and ``origins`` tags."""
        k = min(self.config.elites, returns.size)
        return np.argsort(-returns, kind="stable")[:k]

    # --- the control step -----------------------------------------------------------------
    def plan(self, state: Array) -> Array:
        """Optimise from ``state`` and return the action to execute now.

        Args:
            state: (nstate,) mjSTATE_INTEGRATION vector of the real (twin) system.

        Returns:
            (d,) action inside the action box. Details of the step are in :attr:`last`.
        """
        cfg = self.config
        state = np.asarray(state, dtype=np.float64)
        steps_before = self.rollout.physics_steps
        rollouts = 0
        best_return = -np.inf
        best_actions = self.mean.copy()
        elite_actions: Array | None = None
        elite_returns: Array | None = None
        elite_origins: NDArray[np.int8] | None = None
        starts = self.robust_starts(state)

        for i in range(cfg.iterations):
            parts = [self.sample(cfg.population(i))]
            origins = [np.full(parts[0].shape[0], ORIGIN_SAMPLED, dtype=np.int8)]
            if cfg.use_mean_actions and i == cfg.iterations - 1:
                parts[0][0] = np.clip(self.mean, self.low, self.high)
            if i == 0:
                reused = self._shifted_elites()
                if reused is not None:
                    parts.append(reused)
                    origins.append(np.full(reused.shape[0], ORIGIN_REUSED, dtype=np.int8))
                injected = self.injected_sequences()
                if injected is not None and injected.shape[0] > 0:
                    parts.append(np.clip(injected, self.low, self.high))
                    origins.append(np.full(injected.shape[0], ORIGIN_TRANSFERRED, dtype=np.int8))
            actions = np.concatenate(parts)
            origin = np.concatenate(origins)
            result = self.rollout.evaluate(state, actions, starts, cfg.robust_score, cfg.robust_quantile)
            returns = result.returns
            rollouts += actions.shape[0]
            if not np.all(np.isfinite(returns)):
                raise PlanningError("the reward returned NaN or inf for some candidates")
            if i > 0 and cfg.keep_elites and elite_actions is not None:
                assert elite_returns is not None and elite_origins is not None
                kept = self.kept_elite_count(elite_actions.shape[0])
                actions = np.concatenate([actions, elite_actions[:kept]])
                returns = np.concatenate([returns, elite_returns[:kept]])
                origin = np.concatenate([origin, elite_origins[:kept]])
            idx = self.select_elites(returns, origin)
            elite_actions, elite_returns, elite_origins = actions[idx], returns[idx], origin[idx]
            top = int(np.argmax(returns))
            if returns[top] > best_return:
                best_return = float(returns[top])
                best_actions = actions[top].copy()
            a = cfg.momentum
            self.mean = (1.0 - a) * elite_actions.mean(axis=0) + a * self.mean
            self.std = (1.0 - a) * elite_actions.std(axis=0) + a * self.std

        assert elite_actions is not None and elite_returns is not None
        action = best_actions[0].copy() if cfg.execute_best else np.clip(self.mean[0], self.low, self.high)
        self.last = StepInfo(
            action=action,
            best_return=best_return,
            best_actions=best_actions,
            elites=elite_actions,
            elite_returns=elite_returns,
            mean=self.mean.copy(),
            std=self.std.copy(),
            rollouts=rollouts,
            physics_steps=self.rollout.physics_steps - steps_before,
        )
        self._advance(elite_actions)
        if cfg.robust_trials > 1:
            self._pending = action.copy()
        return action

    def kept_elite_count(self, elites: int) -> int:
        """How many of an iteration's ``elites`` (sorted best first) the next iteration keeps:
        all of them at ``fraction_elites_kept = 1`` (the default), else the best
        ``int(K * fraction_elites_kept)`` (the reference: ``int(K * 0.3)``)."""
        fraction = self.config.fraction_elites_kept
        if fraction >= 1.0:
            return elites
        return min(elites, int(self.config.elites * fraction))

    def robust_starts(self, state: Array) -> Array | None:
        """(k, nstate) the start states of robust planning: ``state`` itself, then the
        ``robust_trials - 1`` scenario worlds; None without robust planning.

        The worlds are drawn once, by the problem's ``perturb``, from the episode's first state,
        and then follow the executed actions (:meth:`executed`; by default the actions this
        planner returned), open loop, as the real robot runs the exported trajectory. So a
        candidate is ranked by how the whole executed sequence plus it does in every world, not
        only by how it does after a fresh shift of the current state (which MPC, replanning
        every step, would undo: a push plan that ranked fresh shifts ended 2.4 mm from its goal
        in the twin and 182-199 mm from it in all 10 worlds shifted by 1 mm at the start).
        """
        k = self.config.robust_trials
        if k <= 1:
            return None
        if self._pending is not None:
            self.executed(self._pending)
        if self._worlds is None:
            assert self.problem.perturb is not None
            worlds = np.asarray(self.problem.perturb(np.repeat(state[None, :], k - 1, axis=0), self.rng),
                                dtype=np.float64)
            if worlds.shape != (k - 1, state.size) or not np.all(np.isfinite(worlds)):
                raise PlanningError(f"the problem's perturb must return {k - 1} finite states of size "
                                    f"{state.size}, got shape {worlds.shape}")
            self._worlds = worlds
        return np.concatenate([state[None, :], self._worlds])

    def executed(self, action: Array) -> None:
        """Tell the planner which action the system executed after :meth:`plan` (``run_mpc``
        does; it may differ from the returned one), so that robust planning's scenario worlds
        follow it. Without robust planning this does nothing."""
        if self._worlds is not None:
            self._worlds = self.rollout.advance(self._worlds, np.asarray(action, dtype=np.float64))
        self._pending = None

    @property
    def worlds(self) -> Array | None:
        """(k - 1, nstate) robust planning's scenario worlds after the executed actions (None
        before the first step or without robust planning)."""
        return None if self._worlds is None else self._worlds.copy()

    def _shifted_elites(self) -> Array | None:
        cfg = self.config
        if not cfg.shift_elites or self._elites is None:
            return None
        m = int(cfg.elites * cfg.fraction_elites_reused)
        if m == 0:
            return None
        return self._elites[:m]

    def _advance(self, elites: Array) -> None:
        """Shift the distribution and the elites one control step on."""
        cfg = self.config
        init_mean, init_std = self.default_distribution()
        if cfg.shift_mean:
            self.mean = np.concatenate([self.mean[1:], self.mean[-1:]])
        else:
            self.mean = init_mean
        if cfg.reset_std:
            self.std = init_std
        if cfg.shift_elites:
            # elites were sorted best first by select_elites; shift them and sample a last action
            last = self.mean[-1] + self.std[-1] * self.rng.standard_normal((elites.shape[0], elites.shape[2]))
            shifted = np.concatenate([elites[:, 1:], np.clip(last, self.low, self.high)[:, None]], axis=1)
            self._elites = shifted
        self.step_index += 1
