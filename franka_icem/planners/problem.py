"""What a planner needs from a simulated system: the RolloutProblem.

The planners work on any MuJoCo model, not only franka-icem's twin scenes: give the model, a
vectorised way to apply actions (controls only: ``action_to_ctrl``; or any state the batch holds,
mocap bodies included: ``apply_action``), an optional hook after every control step, the sites
and bodies whose positions the callbacks need, the per-episode data (goals) and a vectorised
reward over recorded states. See docs/planners.md, "Plan on your own model".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = [
    "POSITION_TIMES",
    "ActionToCtrl",
    "ApplyActionFn",
    "PerturbFn",
    "RewardFn",
    "RolloutProblem",
    "RolloutStates",
    "SimView",
    "StateRewardFn",
    "StepHookFn",
]

Array = NDArray[np.float64]

ActionToCtrl = Callable[[Array, Array, Array, Array], Array]
"""``(qpos (n, nq), qvel (n, nv), ctrl (n, nu), action (n, d)) -> ctrl (n, nu)``, evaluated before
every control step from the current state of each of the n simulations (``ctrl``: the controls
applied during the previous step, part of that state)."""

RewardFn = Callable[[Array, Array, Array], Array]
"""``(qpos (n, h, nq), qvel (n, h, nv), actions (n, h, d)) -> reward (n, h)``: the reward of each
control step, from the state reached at the end of that step."""

class SimView(Protocol):
    """The n simulations of one control step, as ``apply_action`` and ``after_step`` see them.

    Every state field is a live, writable ``(n, ...)`` view of the batch's state rows: a write is
    the simulation's state when the physics runs next. Positions are computed once per control
    step inside the batch (one kinematics pass per simulation, in MuJoCo's threads), for the
    sites and bodies the problem names (:attr:`RolloutProblem.sites`, :attr:`RolloutProblem.bodies`).
    """

    @property
    def n(self) -> int:
        """Number of simulations in this call."""
        ...

    @property
    def episode(self) -> Any:
        """The problem's per-episode data (:attr:`RolloutProblem.episode`)."""
        ...

    def state(self, name: str) -> Array:
        """(n, ...) writable view of a state field: ``qpos``, ``qvel``, ``ctrl``, ``act``,
        ``mocap_pos`` (n, nmocap, 3), ``mocap_quat`` (n, nmocap, 4), ``qfrc_applied``,
        ``xfrc_applied``, ``eq_active``, ``userdata``, ``time`` (every ``mjtState`` component
        of mjSTATE_INTEGRATION)."""
        ...

    @property
    def qpos(self) -> Array:
        """(n, nq) ``state("qpos")``."""
        ...

    @property
    def qvel(self) -> Array:
        """(n, nv) ``state("qvel")``."""
        ...

    @property
    def ctrl(self) -> Array:
        """(n, nu) ``state("ctrl")``."""
        ...

    @property
    def mocap_pos(self) -> Array:
        """(n, nmocap, 3) [m] ``state("mocap_pos")``."""
        ...

    @property
    def mocap_quat(self) -> Array:
        """(n, nmocap, 4) ``state("mocap_quat")`` (w, x, y, z)."""
        ...

    def site_pos(self, name: str) -> Array:
        """(n, 3) [m] world position of a site named in :attr:`RolloutProblem.sites`, at the
        current state (before ``apply_action``: the state the step starts from)."""
        ...

    def body_pos(self, name: str) -> Array:
        """(n, 3) [m] world position of a body named in :attr:`RolloutProblem.bodies`."""
        ...

    def body_quat(self, name: str) -> Array:
        """(n, 4) world orientation (w, x, y, z) of a body named in :attr:`RolloutProblem.bodies`."""
        ...


ApplyActionFn = Callable[[SimView, Array], None]
"""``(sim, action (n, d)) -> None``: write the inputs of one control step into ``sim``'s state
(controls, mocap positions and orientations, applied forces, any state field), from the state the
step starts from (``sim.qpos``, ``sim.site_pos(...)``, ...). Replaces ``action_to_ctrl``."""

StepHookFn = Callable[[SimView], None]
"""``(sim) -> None``: run after the physics of every control step (e.g. reset the fingers of a
blocked gripper); it may write any state field. The positions it reads are MuJoCo's last
substep's; with ``positions = "current"`` they are recomputed after it."""


@dataclass(frozen=True)
class RolloutStates:
    """The recorded states of n sequences over h control steps (what a reward sees).

    Attributes:
        qpos: (n, h, nq) after each control step.
        qvel: (n, h, nv).
        actions: (n, h, d) the actions of each step.
        site_pos: name -> (n, h, 3) [m], for every site of :attr:`RolloutProblem.sites`.
        body_pos: name -> (n, h, 3) [m], for every body of :attr:`RolloutProblem.bodies`.
        episode: the problem's per-episode data (:attr:`RolloutProblem.episode`).
    """

    qpos: Array
    qvel: Array
    actions: Array
    site_pos: Mapping[str, Array]
    body_pos: Mapping[str, Array]
    episode: Any = None


StateRewardFn = Callable[[RolloutStates], Array]
"""``(states) -> reward (n, h)``: the reward of each control step from :class:`RolloutStates`
(site and body positions, the episode's goals). Replaces ``reward``."""

POSITION_TIMES = ("current", "last_substep")
"""Valid :attr:`RolloutProblem.positions`."""

PerturbFn = Callable[[Array, np.random.Generator], Array]
"""``(states (k, nstate), rng) -> states (k, nstate)``: k plausible variations of the
mjSTATE_INTEGRATION state for robust planning (``PlannerConfig.robust_trials``), e.g. objects
moved by what the real scene's measurement may be off; it must not create penetrations."""


@dataclass(frozen=True)
class RolloutProblem:
    """A planning problem on a MuJoCo model.

    Give either ``action_to_ctrl`` (actions become controls) or ``apply_action`` (actions write any
    state field, mocap bodies included), and either ``reward`` (over qpos/qvel) or
    ``state_reward`` (over :class:`RolloutStates`, with site and body positions and the episode).

    Attributes:
        model: the planning model (never modified).
        action_to_ctrl: vectorised action-to-control mapping (see :data:`ActionToCtrl`), or None
            with ``apply_action``.
        reward: vectorised reward (see :data:`RewardFn`), or None with ``state_reward``.
        action_low, action_high: (d,) the action box; sampled actions are clipped to it.
        substeps: physics steps per control step (20 for 25 Hz at 2 ms).
        name: label for logs and metadata.
        perturb: variations of a start state for robust planning (see :data:`PerturbFn`);
            None: the problem offers none, and robust planning is refused.
        apply_action: (keyword) writes a step's inputs into the batch (see :data:`ApplyActionFn`).
        after_step: (keyword) hook after every control step's physics (see :data:`StepHookFn`).
        state_reward: (keyword) reward over :class:`RolloutStates` (see :data:`StateRewardFn`).
        sites: (keyword) names of the sites whose positions the callbacks and the reward get,
            computed once per control step inside the batch.
        bodies: (keyword) names of the bodies whose positions and orientations they get.
        positions: (keyword) when those positions are taken: ``"current"`` (default) at the
            state after each control step (and after ``after_step``): one kinematics pass per
            step and simulation; ``"last_substep"`` as MuJoCo leaves them after ``mj_step``,
            computed in the last substep from the state before it (free; what code that reads
            ``MjData.site_xpos`` after ``mj_step`` sees, e.g. gym's Fetch Pick&Place). A
            rollout's first step starts from positions computed at its start state either way.
        episode: (keyword) per-episode data (goals, ...), given to every callback as
            ``sim.episode`` / ``states.episode``; :meth:`with_episode` and
            ``Planner.reset(episode=...)`` swap it without rebuilding anything.

    Raises:
        ConfigError: for a bad action box or substeps, both or neither of ``action_to_ctrl`` and
            ``apply_action`` (or of ``reward`` and ``state_reward``), or an unknown site or body.
    """

    model: mujoco.MjModel
    action_to_ctrl: ActionToCtrl | None
    reward: RewardFn | None
    action_low: Array
    action_high: Array
    substeps: int = 20
    name: str = "problem"
    perturb: PerturbFn | None = None
    apply_action: ApplyActionFn | None = field(default=None, kw_only=True)
    after_step: StepHookFn | None = field(default=None, kw_only=True)
    state_reward: StateRewardFn | None = field(default=None, kw_only=True)
    sites: tuple[str, ...] = field(default=(), kw_only=True)
    bodies: tuple[str, ...] = field(default=(), kw_only=True)
    positions: str = field(default="current", kw_only=True)
    episode: Any = field(default=None, kw_only=True)
    _state_size: int = field(init=False, repr=False, default=0)
    _site_ids: tuple[int, ...] = field(init=False, repr=False, default=())
    _body_ids: tuple[int, ...] = field(init=False, repr=False, default=())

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
        if (self.action_to_ctrl is None) == (self.apply_action is None):
            raise ConfigError("give exactly one of action_to_ctrl (actions -> controls) and apply_action "
                              "(actions -> any state field, mocap bodies included)")
        if (self.reward is None) == (self.state_reward is None):
            raise ConfigError("give exactly one of reward (qpos, qvel, actions) and state_reward "
                              "(RolloutStates, with sites, bodies and the episode)")
        if self.positions not in POSITION_TIMES:
            raise ConfigError(f"unknown positions {self.positions!r}; valid: {', '.join(POSITION_TIMES)}")
        object.__setattr__(self, "action_low", low)
        object.__setattr__(self, "action_high", high)
        object.__setattr__(self, "sites", tuple(self.sites))
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "_site_ids", _object_ids(self.model, mujoco.mjtObj.mjOBJ_SITE,
                                                          self.sites, "site"))
        object.__setattr__(self, "_body_ids", _object_ids(self.model, mujoco.mjtObj.mjOBJ_BODY,
                                                          self.bodies, "body"))
        object.__setattr__(
            self,
            "_state_size",
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION),
        )

    def with_episode(self, episode: Any) -> RolloutProblem:
        """The same problem with other per-episode data (goals)."""
        return dataclasses.replace(self, episode=episode)

    @property
    def site_ids(self) -> tuple[int, ...]:
        """Model ids of :attr:`sites`, in order."""
        return self._site_ids

    @property
    def body_ids(self) -> tuple[int, ...]:
        """Model ids of :attr:`bodies`, in order."""
        return self._body_ids

    @property
    def needs_positions(self) -> bool:
        """Whether the rollout computes site or body positions every control step."""
        return bool(self.sites or self.bodies)

    @property
    def action_dim(self) -> int:
        """d."""
        return int(self.action_low.size)

    @property
    def state_size(self) -> int:
        """Length of the mjSTATE_INTEGRATION vector the planner starts from."""
        return self._state_size


def _object_ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: tuple[str, ...], label: str
                ) -> tuple[int, ...]:
    ids = []
    for name in names:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            count = model.nsite if label == "site" else model.nbody
            valid = [mujoco.mj_id2name(model, kind, j) for j in range(count)]
            raise ConfigError(f"the model has no {label} {name!r}; valid: "
                              f"{', '.join(v for v in valid if v)}")
        ids.append(int(i))
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{label}s repeat a name: {list(names)}")
    return tuple(ids)
