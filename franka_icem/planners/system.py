"""The "real" system of a user's own model: one simulation run exactly as the planner's rollout
runs its candidates, so the plan is executed on the model it was planned on."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import PlanningError
from franka_icem.planners.mpc import StepMetrics
from franka_icem.planners.problem import RolloutProblem, RolloutStates
from franka_icem.planners.rollout import BatchRollout

__all__ = ["ProblemSystem", "StateTest"]

Array = NDArray[np.float64]

StateTest = Callable[[RolloutStates], Array]
"""``(states (n, h, ...)) -> (n, h)``: a success test (bool) or a distance [task units] over
recorded states, like a :data:`~franka_icem.planners.problem.StateRewardFn`."""


class ProblemSystem:
    """An :class:`~franka_icem.planners.mpc.MPCSystem` that steps a :class:`RolloutProblem`'s
    model itself (one simulation of a ``mujoco.batch``, the same control step as the planner's
    candidates: ``apply_action``, physics, ``after_step``).

    Args:
        problem: the problem (its ``episode`` is the episode run).
        state: (nstate,) mjSTATE_INTEGRATION start state; None: the model's defaults after
            ``mj_forward`` (``mj_resetData``).
        success: success test over :class:`RolloutStates` (None: never successful).
        distance: task-defined distance over :class:`RolloutStates` (None: not reported).

    The per-step reward :meth:`metrics` reports is the problem's own reward of the executed step.
    """

    def __init__(self, problem: RolloutProblem, state: Array | None = None,
                 success: StateTest | None = None, distance: StateTest | None = None) -> None:
        self.problem = problem
        self._rollout = BatchRollout(problem, 1, threads=1)
        if state is None:
            data = mujoco.MjData(problem.model)
            mujoco.mj_forward(problem.model, data)
            state = np.empty(problem.state_size)
            mujoco.mj_getState(problem.model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (problem.state_size,):
            raise PlanningError(f"state must have shape ({problem.state_size},), got {state.shape}")
        self._state = state.copy()
        self._success = success
        self._distance = distance
        self._last_action: Array | None = None
        self._observed = self._rollout.observe(self._state[None])

    def get_state(self) -> Array:
        """(nstate,) the current mjSTATE_INTEGRATION vector."""
        return self._state.copy()

    def step(self, action: Array) -> None:
        """Apply ``action`` (d,) for one control step."""
        action = np.asarray(action, dtype=np.float64).reshape(self.problem.action_dim)
        self._state = self._rollout.advance(self._state[None], action)[0]
        self._last_action = action.copy()
        self._observed = self._rollout.observe(self._state[None])

    @property
    def states(self) -> RolloutStates:
        """The current state as :class:`RolloutStates` (n = h = 1; the last action in ``actions``)."""
        obs = self._observed
        actions = (np.zeros((1, 1, self.problem.action_dim)) if self._last_action is None
                   else self._last_action[None, None])
        return RolloutStates(qpos=obs.qpos, qvel=obs.qvel, actions=actions, site_pos=obs.site_pos,
                             body_pos=obs.body_pos, episode=self.problem.episode)

    def is_success(self) -> bool:
        """The success test on the current state (False without one)."""
        if self._success is None:
            return False
        return bool(np.asarray(self._success(self.states)).reshape(-1)[0])

    def distance(self) -> float:
        """The distance on the current state (NaN without one)."""
        if self._distance is None:
            return float("nan")
        return float(np.asarray(self._distance(self.states)).reshape(-1)[0])

    def metrics(self) -> StepMetrics:
        """The problem's reward of the last executed step and the distance now."""
        states = self.states
        p = self.problem
        if p.reward is not None:
            reward = p.reward(states.qpos, states.qvel, states.actions)
        else:
            assert p.state_reward is not None
            reward = p.state_reward(states)
        return StepMetrics(reward=float(np.asarray(reward).reshape(-1)[0]), distance=self.distance())
