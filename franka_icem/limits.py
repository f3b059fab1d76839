"""Franka Research 3 limits as data.

Every later stage (IK, time parameterisation, validation, export) reads limits only from here.
Sources (see ``robots/fr3/README.md``): Franka's "Robot and interface specifications" (limits
table of 2025-10-14), franka_description v1.0.1 ``joint_limits.yaml`` (identical to Franka's 2022
table) and libfranka 0.21 ``rate_limiting.h``.

The two published position tables disagree; :data:`FR3_LIMITS` uses their intersection, which is
what a conservative validator must hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = [
    "ARM_JOINT_NAMES",
    "FINGER_JOINT_NAMES",
    "FR3_LIMITS",
    "HOME_Q",
    "POSITION_TABLE_2022",
    "POSITION_TABLE_2025",
    "RECTANGULAR_LIMITS",
    "CartesianLimits",
    "FR3Limits",
]

Array = NDArray[np.float64]

ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"fr3_joint{i}" for i in range(1, 8))
"""Joint order used everywhere (models, trajectories, exports)."""

FINGER_JOINT_NAMES: tuple[str, ...] = ("fr3_finger_joint1", "fr3_finger_joint2")

HOME_Q: Array = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
"""Franka's ready pose [rad]: TCP about 0.307 m in front of the base, 0.487 m high, pointing down."""

# --- position tables [rad] ---------------------------------------------------------------------
POSITION_TABLE_2025: tuple[Array, Array] = (
    np.array([-2.9007, -1.8361, -2.9007, -3.0770, -2.8763, 0.4398, -3.0508]),
    np.array([2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508]),
)
"""(q_min, q_max) from Franka's limits table updated 2025-10-14."""

POSITION_TABLE_2022: tuple[Array, Array] = (
    np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159]),
    np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159]),
)
"""(q_min, q_max) from Franka's 2022 table (= franka_description v1.0.1 joint_limits.yaml)."""


@dataclass(frozen=True)
class CartesianLimits:
    """Cartesian limits of the FR3 (Franka docs).

    Attributes:
        translation: (velocity [m/s], acceleration [m/s^2], jerk [m/s^3]) of the TCP.
        rotation: (velocity [rad/s], acceleration [rad/s^2], jerk [rad/s^3]) of the TCP.
        elbow: (velocity [rad/s], acceleration [rad/s^2], jerk [rad/s^3]) of the elbow angle.
            Franka's docs give 2.62 rad/s; libfranka uses 1.5 rad/s, which is the default here.
    """

    translation: tuple[float, float, float] = (3.0, 9.0, 4500.0)
    rotation: tuple[float, float, float] = (2.5, 17.0, 8500.0)
    elbow: tuple[float, float, float] = (1.5, 10.0, 5000.0)

    def scaled(self, margin: float) -> CartesianLimits:
        """Every limit multiplied by ``margin``."""
        return CartesianLimits(
            translation=tuple(margin * v for v in self.translation),  # type: ignore[arg-type]
            rotation=tuple(margin * v for v in self.rotation),  # type: ignore[arg-type]
            elbow=tuple(margin * v for v in self.elbow),  # type: ignore[arg-type]
        )


def _check_margin(name: str, value: float) -> None:
    if not np.isfinite(value) or not 0.0 < value <= 1.0:
        raise ConfigError(f"{name} must lie in (0, 1], got {value!r}")


@dataclass(frozen=True)
class FR3Limits:
    """Joint and Cartesian limits of the FR3 arm, for the 7 joints ``fr3_joint1..7``.

    All arrays have shape (7,).

    Attributes:
        q_min, q_max: position limits [rad].
        dq_max: velocity limit [rad/s] (symmetric).
        ddq_max: acceleration limit [rad/s^2].
        dddq_max: jerk limit [rad/s^3].
        tau_max: torque limit [Nm].
        dtau_max: torque-rate limit [Nm/s] (a recommendation in joint-position mode).
        dq_offset: offset of the position-dependent velocity limit [rad/s].
        ddq_dec: deceleration of the position-dependent velocity limit [rad/s^2].
        cartesian: TCP and elbow limits.
        margin: the safety factor already applied (1.0 for the raw limits). Velocity,
            acceleration, jerk, torque and torque-rate limits are multiplied by it; position
            limits are shrunk towards the centre of the range by ``(1 - margin) * range / 2``
            at most ``position_padding``.
        position_padding: the largest distance [rad] the position limits were moved in.
    """

    q_min: Array
    q_max: Array
    dq_max: Array
    ddq_max: Array
    dddq_max: Array
    tau_max: Array
    dtau_max: Array
    dq_offset: Array
    ddq_dec: Array
    cartesian: CartesianLimits = field(default_factory=CartesianLimits)
    margin: float = 1.0
    position_padding: float = 0.0

    def __post_init__(self) -> None:
        for name in ("q_min", "q_max", "dq_max", "ddq_max", "dddq_max", "tau_max", "dtau_max",
                     "dq_offset", "ddq_dec"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (7,):
                raise ConfigError(f"{name} must have shape (7,), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"{name} must be finite, got {arr.tolist()}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.q_min >= self.q_max):
            bad = int(np.argmax(self.q_min >= self.q_max))
            raise ConfigError(
                f"q_min must be below q_max, joint {ARM_JOINT_NAMES[bad]}: "
                f"{self.q_min[bad]} >= {self.q_max[bad]}"
            )
        _check_margin("margin", self.margin)

    # --- derived limits ------------------------------------------------------------------------
    def velocity_bounds(self, q: Array) -> tuple[Array, Array]:
        """Position-dependent velocity limit (Franka docs), elementwise over ``q``.

        ``upper(q) = min(dq_max, max(0, -dq_offset + sqrt(max(0, 2 ddq_dec (q_max - q)))))`` and
        symmetrically for the lower bound, with this object's (possibly scaled) constants.

        Args:
            q: joint positions [rad], shape (..., 7).

        Returns:
            (lower, upper) velocity bounds [rad/s], each shaped like ``q``.
        """
        q = np.asarray(q, dtype=np.float64)
        up = np.sqrt(np.maximum(0.0, 2.0 * self.ddq_dec * (self.q_max - q)))
        lo = np.sqrt(np.maximum(0.0, 2.0 * self.ddq_dec * (q - self.q_min)))
        upper = np.minimum(self.dq_max, np.maximum(0.0, -self.dq_offset + up))
        lower = np.maximum(-self.dq_max, np.minimum(0.0, self.dq_offset - lo))
        return lower, upper

    def with_margin(self, margin: float, position_padding: float = 0.02) -> FR3Limits:
        """These limits scaled by a safety factor.

        Args:
            margin: factor in (0, 1] applied to velocity, acceleration, jerk, torque and
                torque-rate limits and to the Cartesian limits.
            position_padding: largest inward shift of each position limit [rad]; the shift is
                ``min(position_padding, (1 - margin) * range / 2)`` so ``margin = 1`` keeps the
                raw range.

        Raises:
            ConfigError: if ``margin`` is outside (0, 1] or ``position_padding`` is negative.
        """
        _check_margin("margin", margin)
        if not np.isfinite(position_padding) or position_padding < 0:
            raise ConfigError(f"position_padding must be >= 0 [rad], got {position_padding!r}")
        half_range = 0.5 * (self.q_max - self.q_min)
        shift = np.minimum(position_padding, (1.0 - margin) * half_range)
        return replace(
            self,
            q_min=self.q_min + shift,
            q_max=self.q_max - shift,
            dq_max=self.dq_max * margin,
            ddq_max=self.ddq_max * margin,
            dddq_max=self.dddq_max * margin,
            tau_max=self.tau_max * margin,
            dtau_max=self.dtau_max * margin,
            dq_offset=self.dq_offset,
            ddq_dec=self.ddq_dec * margin,
            cartesian=self.cartesian.scaled(margin),
            margin=self.margin * margin,
            position_padding=self.position_padding + float(np.max(shift)),
        )

    def to_dict(self) -> dict[str, object]:
        """Plain-Python copy, for manifests and JSON reports."""
        out: dict[str, object] = {}
        for name in ("q_min", "q_max", "dq_max", "ddq_max", "dddq_max", "tau_max", "dtau_max",
                     "dq_offset", "ddq_dec"):
            out[name] = getattr(self, name).tolist()
        out["cartesian"] = {
            "translation": list(self.cartesian.translation),
            "rotation": list(self.cartesian.rotation),
            "elbow": list(self.cartesian.elbow),
        }
        out["margin"] = self.margin
        out["position_padding"] = self.position_padding
        return out


FR3_LIMITS = FR3Limits(
    q_min=np.maximum(POSITION_TABLE_2025[0], POSITION_TABLE_2022[0]),
    q_max=np.minimum(POSITION_TABLE_2025[1], POSITION_TABLE_2022[1]),
    dq_max=np.array([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26]),
    ddq_max=np.full(7, 10.0),
    dddq_max=np.full(7, 5000.0),
    tau_max=np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
    dtau_max=np.full(7, 1000.0),
    dq_offset=np.array([0.6599, 0.2517, 0.2000, 0.3533, 0.5757, 0.4878, 0.4628]),
    ddq_dec=np.array([6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0]),
)
"""Raw FR3 limits: position = intersection of the 2025 and 2022 tables."""

RECTANGULAR_LIMITS: tuple[Array, Array, Array] = (
    np.array([-2.3476, -1.5454, -2.4937, -2.7714, -2.5100, 0.7773, -2.7045]),
    np.array([2.3476, 1.5454, 2.4937, -0.4226, 2.5100, 4.2841, 2.7045]),
    np.array([2.0, 1.0, 1.5, 1.25, 3.0, 1.5, 3.0]),
)
"""Franka's suggested "rectangular" (q_min, q_max, dq_max), inside which the velocity limit
does not depend on position."""
