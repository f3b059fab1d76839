"""What a planner needs from a simulated system: the RolloutProblem.

The planners work on any MuJoCo model, not only franka-icem's twin scenes: give the model, a
vectorised mapping from actions to controls and a vectorised reward over recorded states.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = ["ActionToCtrl", "PerturbFn", "RewardFn", "RolloutProblem"]

Array = NDArray[np.float64]

ActionToCtrl = Callable[[Array, Array, Array, Array], Array]
"""``(qpos (n, nq), qvel (n, nv), ctrl (n, nu), action (n, d)) -> ctrl (n, nu)``, evaluated before
every control step from the current state of each of the n simulations (``ctrl``: the controls
applied during the previous step, part of that state)."""

RewardFn = Callable[[Array, Array, Array], Array]
"""``(qpos (n, h, nq), qvel (n, h, nv), actions (n, h, d)) -> reward (n, h)``: the reward of each
control step, from the state reached at the end of that step."""

PerturbFn = Callable[[Array, np.random.Generator], Array]
"""``(states (k, nstate), rng) -> states (k, nstate)``: k plausible variations of the
mjSTATE_INTEGRATION state for robust planning (``PlannerConfig.robust_trials``), e.g. objects
moved by what the real scene's measurement may be off; it must not create penetrations."""


@dataclass(frozen=True)
class RolloutProblem:
    """A planning problem on a MuJoCo model.

    Attributes:
        model: the planning model (never modified).
        action_to_ctrl: vectorised action-to-control mapping (see :data:`ActionToCtrl`).
        reward: vectorised reward (see :data:`RewardFn`).
        action_low, action_high: (d,) the action box; sampled actions are clipped to it.
        substeps: physics steps per control step (20 for 25 Hz at 2 ms).
        name: label for logs and metadata.
        perturb: variations of a start state for robust planning (see :data:`PerturbFn`);
            None: the problem offers none, and robust planning is refused.
    """

    model: mujoco.MjModel
    action_to_ctrl: ActionToCtrl
    reward: RewardFn
    action_low: Array
    action_high: Array
    substeps: int = 20
    name: str = "problem"
    perturb: PerturbFn | None = None
    _state_size: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        low = np.asarray(self.action_low, dtype=np.float64).reshape(-1)
        high = np.asarray(self.action_high, dtype=np.float64).reshape(-1)
        if low.shape != high.shape or low.size == 0:
            raise ConfigError(
                f"action_low and action_high must be equal-length vectors, got {low.shape} and "
                f"{high.shape}"
            )
        if not np.all(np.isfinite(low)) or not np.all(np.isfinite(high)) or np.any(low >= high):
            raise ConfigError(
                f"the action box needs finite low < high, got low={low.tolist()} high={high.tolist()}"
            )
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise ConfigError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        object.__setattr__(self, "action_low", low)
        object.__setattr__(self, "action_high", high)
        object.__setattr__(
            self,
            "_state_size",
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION),
        )

    @property
    def action_dim(self) -> int:
        """d."""
        return int(self.action_low.size)

    @property
    def state_size(self) -> int:
        """Length of the mjSTATE_INTEGRATION vector the planner starts from."""
        return self._state_size
