"""The paper's redesigned reward for Stack and Shelf, exactly, plus a smooth variant.

The iCEM+TL paper (Sec. "Reward redesign") defines, for two objects,

    R = R_base + R_lift + R_gripper
    R_base    = -d0 + 1_near * (-d1)
    R_gripper = -|p_gripper - p_active|
    R_lift    = 1_near * (-0.5 |h_obj1 - h_target| + 0.8 max(h_obj1 - h_obj0, 0))

with ``d_i = |p_obj_i - p_goal_i|``, ``1_near`` switched on once object 0 is within a threshold of
its goal, ``h`` heights (z) and ``h_target`` the goal height of object 1. The paper leaves the
threshold and the active object implicit; here they are explicit (:class:`RedesignedRewardConfig`):
``near_threshold`` [m] and ``active`` (``"auto"``: object 0 until ``1_near``, then object 1; or a
fixed object index).

For ``n`` objects (``stack3``; ``shelf1`` with one) the chain generalises with
``near_j = prod_{i<j} 1[d_i < near_threshold]`` (``near_1`` is the paper's ``1_near``):

    R_base    = -d0 - sum_{j>=1} near_j d_j
    R_lift    = sum_{j>=1} near_j (-0.5 |h_j - h_target_j| + 0.8 max(h_j - h_{j-1}, 0))
    active    = number of leading objects near their goals (capped at n - 1)

which is the paper's formula for ``n = 2`` term by term.

The exact form has a cliff (see docs/tasks.md): entering the near zone of object 0 adds ``-d1``
and moves ``R_gripper`` to the far object at once, so a planner learns to avoid placing object 0.
:func:`redesigned_reward` with ``smooth=True`` replaces every indicator by a logistic gate of
width ``gate_width``, charges a constant ``far_penalty`` in place of ``-d_j`` while the gate is
closed, blends the active object with the gates, and caps the height term at ``height_cap``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = ["RedesignedRewardConfig", "RewardTerms", "redesigned_reward", "redesigned_reward_terms"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RedesignedRewardConfig:
    """Parameters of the redesigned reward.

    Attributes:
        near_threshold: distance [m] of an object from its goal below which the next object's
            terms switch on (the paper's ``1_near``).
        active: ``"auto"`` (the first object not yet near its goal; the paper's reading) or a
            fixed object index for ``R_gripper``.
        target_weight: weight of ``-|h_j - h_target_j|`` in ``R_lift`` (paper: 0.5).
        height_weight: weight of ``max(h_j - h_{j-1}, 0)`` in ``R_lift`` (paper: 0.8).
        smooth: use the smooth variant instead of the paper's exact form.
        gate_width: logistic width [m] of the smooth gates.
        far_penalty: constant [m] charged in place of ``d_j`` while object ``j``'s gate is closed
            (smooth only); it should exceed the typical ``d_j + |p_gripper - p_j|``.
        height_cap: upper bound [m] of the height term ``max(h_j - h_{j-1}, 0)`` (smooth only).
    """

    near_threshold: float = 0.05
    active: Literal["auto"] | int = "auto"
    target_weight: float = 0.5
    height_weight: float = 0.8
    smooth: bool = False
    gate_width: float = 0.01
    far_penalty: float = 1.0
    height_cap: float = 0.05

    def __post_init__(self) -> None:
        for name in ("near_threshold", "gate_width", "far_penalty", "height_cap"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"RedesignedRewardConfig.{name} must be > 0, got {v!r}")
        for name in ("target_weight", "height_weight"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ConfigError(f"RedesignedRewardConfig.{name} must be finite, got {v!r}")
        if self.active != "auto" and (isinstance(self.active, bool) or not isinstance(self.active, int)
                                      or self.active < 0):
            raise ConfigError(f"RedesignedRewardConfig.active must be 'auto' or an object index >= 0, "
                              f"got {self.active!r}")


@dataclass(frozen=True)
class RewardTerms:
    """The redesigned reward split into its terms; every array has the leading shape ``...``.

    Attributes:
        base, lift, gripper: ``R_base``, ``R_lift``, ``R_gripper``.
        gates: (..., n) gate of each object's terms (``near_j``; ``gates[..., 0]`` is 1).
        active_weights: (..., n) weight of each object in ``R_gripper`` (one-hot when exact).
    """

    base: Array
    lift: Array
    gripper: Array
    gates: Array
    active_weights: Array

    @property
    def total(self) -> Array:
        """``R = R_base + R_lift + R_gripper``."""
        return self.base + self.lift + self.gripper


def _sigmoid(x: Array) -> Array:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def redesigned_reward_terms(
    objects_pos: Array,
    tcp: Array,
    goals: Array,
    config: RedesignedRewardConfig | None = None,
) -> RewardTerms:
    """The redesigned reward's terms for states of any leading shape.

    Args:
        objects_pos: (..., n, 3) [m] object centres, object 0 the lowest / first to place.
        tcp: (..., 3) [m] gripper (TCP) position.
        goals: (n, 3) [m] goal centres (``goals[j, 2]`` is ``h_target`` of object ``j``).
        config: parameters; default the paper's exact form with a 0.05 m near threshold.

    Returns:
        The terms; ``terms.total`` is ``R``.

    Raises:
        ConfigError: on shape mismatch or an ``active`` index out of range.
    """
    cfg = config or RedesignedRewardConfig()
    p = np.asarray(objects_pos, dtype=np.float64)
    g = np.asarray(goals, dtype=np.float64)
    tcp = np.asarray(tcp, dtype=np.float64)
    n = p.shape[-2]
    if n < 1 or g.shape != (n, 3) or p.shape[-1] != 3 or tcp.shape != (*p.shape[:-2], 3):
        raise ConfigError(f"redesigned reward: objects_pos {p.shape}, tcp {tcp.shape} and goals "
                          f"{g.shape} do not fit (expected (..., n, 3), (..., 3), (n, 3), n >= 1)")
    if cfg.active != "auto" and cfg.active >= n:
        raise ConfigError(f"redesigned reward: active object {cfg.active} does not exist; "
                          f"valid indices 0..{n - 1} or 'auto'")
    d = np.linalg.norm(p - g, axis=-1)  # (..., n)
    if cfg.smooth:
        near = _sigmoid((cfg.near_threshold - d) / cfg.gate_width)
    else:
        near = (d < cfg.near_threshold).astype(np.float64)
    # gates[j] = prod_{i<j} near_i, gates[0] = 1
    gates = np.concatenate([np.ones_like(d[..., :1]), np.cumprod(near[..., :-1], axis=-1)], axis=-1)
    h = p[..., 2]
    if cfg.smooth:
        base = -d[..., 0] - np.sum(gates[..., 1:] * d[..., 1:] + (1.0 - gates[..., 1:]) * cfg.far_penalty,
                                   axis=-1)
        rise = np.clip(h[..., 1:] - h[..., :-1], 0.0, cfg.height_cap)
    else:
        base = -d[..., 0] - np.sum(gates[..., 1:] * d[..., 1:], axis=-1)
        rise = np.maximum(h[..., 1:] - h[..., :-1], 0.0)
    lift_j = -cfg.target_weight * np.abs(h[..., 1:] - g[1:, 2]) + cfg.height_weight * rise
    lift = np.sum(gates[..., 1:] * lift_j, axis=-1)
    grip_dist = np.linalg.norm(p - tcp[..., None, :], axis=-1)  # (..., n)
    if cfg.active != "auto":
        weights = np.zeros_like(d)
        weights[..., cfg.active] = 1.0
    elif cfg.smooth:
        # telescoping: w_k = gate_k - gate_{k+1}, w_{n-1} = gate_{n-1}; sums to 1
        nxt = np.concatenate([gates[..., 1:], np.zeros_like(d[..., :1])], axis=-1)
        weights = gates - nxt
    else:
        stage = np.minimum(np.sum(gates[..., 1:], axis=-1).astype(np.int64), n - 1)
        weights = (np.arange(n) == stage[..., None]).astype(np.float64)
    gripper = -np.sum(weights * grip_dist, axis=-1)
    return RewardTerms(base=base, lift=lift, gripper=gripper, gates=gates, active_weights=weights)


def redesigned_reward(
    objects_pos: Array,
    tcp: Array,
    goals: Array,
    config: RedesignedRewardConfig | None = None,
) -> Array:
    """``R = R_base + R_lift + R_gripper`` for states of any leading shape (see the module doc).

    Args:
        objects_pos: (..., n, 3) [m] object centres.
        tcp: (..., 3) [m] gripper position.
        goals: (n, 3) [m] goal centres.
        config: parameters (exact paper form by default).

    Returns:
        (...,) reward.
    """
    return redesigned_reward_terms(objects_pos, tcp, goals, config).total
