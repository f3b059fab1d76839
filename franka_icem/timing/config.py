"""RetimeConfig: how fast the time parameterisation may drive the FR3, and how hard it checks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from franka_icem.arguments import check_positive
from franka_icem.errors import ConfigError
from franka_icem.limits import FR3_LIMITS, FR3Limits

__all__ = ["RetimeConfig"]


def _fraction(name: str, value: float) -> None:
    if not (np.isfinite(value) and 0.0 < value <= 1.0):
        raise ConfigError(f"{name} must lie in (0, 1], got {value!r}")


@dataclass(frozen=True)
class RetimeConfig:
    """Settings of :func:`franka_icem.timing.retime`.

    Two sets of limits are derived from :data:`franka_icem.limits.FR3_LIMITS`:

    * the *envelope* ``FR3_LIMITS.with_margin(margin, position_padding)``: what every 1 kHz sample
      must hold (position, position-dependent velocity, acceleration, jerk); the jerk filter never
      leaves it and the sample checker tests against it;
    * the *planning* limits: the envelope's velocity, acceleration and jerk multiplied by
      ``speed_scale``, ``accel_scale`` and ``jerk_scale``. toppra and the ruckig moves plan with
      them; the jerk filter keeps velocity and acceleration within what toppra planned and
      enforces the jerk limit.

    Two timings of a ``"follow"`` segment (``timing``):

    * ``"plan"`` (default): the plan's own timing. The arm moves along the path as fast as the
      twin's TCP did at every instant, slowed down only where the envelope requires it
      (:func:`~franka_icem.timing.toppra_segment.plan_timed_reference`; planning limits:
      ``plan_speed_scale`` / ``plan_accel_scale`` of the envelope). Dynamic contact (a push, a
      slide, an object set down while moving) then happens at the twin's speed, so what
      succeeded in the twin succeeds on the FR3. Needs a path that knows its plan timing
      (``JointPath.plan_dt``); a path without one is timed as ``"optimal"``.
    * ``"optimal"``: the fastest timing of the path alone at ``speed_scale`` / ``accel_scale``
      of the envelope (half by default), the export's only timing before plan timing. Conservative in
      peak speed, but a pushed or slid object leaves the hand at another speed than in the twin.

    Attributes:
        timing: ``"plan"`` or ``"optimal"`` (see above).
        plan_speed: largest fraction (0, 1] of the plan's speed in ``"plan"`` timing (0.5: the
            whole plan at half speed, where the task allows it).
        plan_speed_scale: fraction (0, 1] of the envelope's velocity limits ``"plan"`` timing
            plans with.
        plan_accel_scale: fraction (0, 1] of the envelope's acceleration limits ``"plan"``
            timing plans with.
        plan_grid_period: [s of plan time] toppra gridpoint spacing in ``"plan"`` timing.
        speed_scale: fraction (0, 1] of the envelope's velocity limits (including the
            position-dependent limit) used for planning (``"optimal"`` timing).
        accel_scale: fraction (0, 1] of the envelope's acceleration limits used for planning
            (``"optimal"`` timing).
        jerk_scale: fraction (0, 1] of the envelope's jerk limit; this is the jerk limit that
            the jerk filter and the ruckig moves enforce exactly at the samples.
        margin: safety factor (0, 1] of the envelope (see :meth:`FR3Limits.with_margin`).
        position_padding: largest inward shift [rad] of the position limits in the envelope.
        grid_step: toppra gridpoint spacing along the path [rad of joint-space arc length].
        min_gridpoints: fewest toppra gridpoints per segment.
        max_gridpoints: most toppra gridpoints per segment (longer paths get a coarser grid).
        max_window: [s] longest sliding-average window of the jerk filter
            (:func:`franka_icem.timing.jerk_filter.moving_average`).
        max_path_deviation: largest joint-space distance [rad] (Euclidean over the 7 joints)
            allowed between a filtered sample and the toppra reference path; 3e-4 rad moves the
            FR3's TCP by well under 0.5 mm.
        max_attempts: how many times a segment is retimed with shrinking planning limits before
            :class:`~franka_icem.errors.TimeParameterizationError` is raised.
        attempt_shrink: factor (0, 1) applied to the planning scales after a failed attempt.
        straight_tolerance: largest distance [rad] of an interior waypoint of a ``"move"``
            segment from the straight joint-space line between its ends (ruckig moves along that
            line, so it must be the path the IK checked).
    """

    timing: str = "plan"
    plan_speed: float = 1.0
    plan_speed_scale: float = 0.95
    plan_accel_scale: float = 0.95
    plan_grid_period: float = 0.004
    speed_scale: float = 0.5
    accel_scale: float = 0.5
    jerk_scale: float = 0.5
    margin: float = 0.9
    position_padding: float = 0.02
    grid_step: float = 0.002
    min_gridpoints: int = 50
    max_gridpoints: int = 6000
    max_window: float = 0.2
    max_path_deviation: float = 3e-4
    max_attempts: int = 4
    attempt_shrink: float = 0.75
    straight_tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if self.timing not in ("plan", "optimal"):
            raise ConfigError(f"timing must be 'plan' or 'optimal', got {self.timing!r}")
        for name in ("speed_scale", "accel_scale", "jerk_scale", "margin", "plan_speed",
                     "plan_speed_scale", "plan_accel_scale"):
            _fraction(name, getattr(self, name))
        for name in ("grid_step", "max_window", "max_path_deviation", "straight_tolerance",
                     "plan_grid_period"):
            check_positive(name, getattr(self, name))
        if not (np.isfinite(self.position_padding) and self.position_padding >= 0.0):
            raise ConfigError(f"position_padding must be >= 0 [rad], got {self.position_padding!r}")
        if self.min_gridpoints < 2 or self.max_gridpoints < self.min_gridpoints:
            raise ConfigError(
                "need 2 <= min_gridpoints <= max_gridpoints, got "
                f"{self.min_gridpoints} and {self.max_gridpoints}"
            )
        if self.max_attempts < 1:
            raise ConfigError(f"max_attempts must be >= 1, got {self.max_attempts}")
        if not (np.isfinite(self.attempt_shrink) and 0.0 < self.attempt_shrink < 1.0):
            raise ConfigError(f"attempt_shrink must lie in (0, 1), got {self.attempt_shrink!r}")

    def envelope(self) -> FR3Limits:
        """The limits every sample must hold: ``FR3_LIMITS.with_margin(margin, position_padding)``."""
        if self.margin == 1.0 and self.position_padding == 0.0:
            return FR3_LIMITS
        return FR3_LIMITS.with_margin(self.margin, self.position_padding)

    def to_dict(self) -> dict[str, float | int | str]:
        """Plain copy for metadata."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}
