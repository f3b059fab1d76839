"""A trajectory segment as the robot's 1 kHz reference at a speed factor."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.joint_trajectory import SAMPLE_PERIOD, TrajectorySegment

__all__ = ["SegmentReference", "segment_reference"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SegmentReference:
    """The commanded samples of one segment, one per control tick.

    Attributes:
        q: (n, 7) [rad]; dq: (n, 7) [rad/s]; ddq: (n, 7) [rad/s^2]; sample ``k`` is commanded at
            ``k`` ms after the segment's start.
    """

    q: Array
    dq: Array
    ddq: Array

    @property
    def num_samples(self) -> int:
        return int(self.q.shape[0])

    @property
    def duration(self) -> float:
        """[s] from the first to the last sample."""
        return (self.num_samples - 1) * SAMPLE_PERIOD


def _interp(a: Array, s: Array) -> Array:
    i = np.minimum(np.floor(s).astype(np.int64), a.shape[0] - 1)
    j = np.minimum(i + 1, a.shape[0] - 1)
    w = (s - i)[:, None]
    out: Array = (1.0 - w) * a[i] + w * a[j]
    return out


def segment_reference(segment: TrajectorySegment, speed_factor: float = 1.0) -> SegmentReference:
    """The segment played ``1 / speed_factor`` times slower, resampled every 1 ms.

    Uniform time scaling keeps the joint path: ``q(t) = q_file(f t)``, ``dq = f dq_file``,
    ``ddq = f^2 ddq_file`` (linear interpolation between the file's 1 ms samples). The last sample
    is the file's last sample exactly, at rest.

    Raises:
        ConfigError: when ``speed_factor`` is not in (0, 1].
    """
    f = float(speed_factor)
    if not (math.isfinite(f) and 0.0 < f <= 1.0):
        raise ConfigError(f"speed factor must lie in (0, 1], got {speed_factor!r}")
    n_file = segment.q.shape[0]
    if f == 1.0:
        return SegmentReference(q=segment.q.copy(), dq=segment.dq.copy(), ddq=segment.ddq.copy())
    n = math.ceil((n_file - 1) / f - 1e-9) + 1
    s = np.minimum(np.arange(n) * f, n_file - 1)
    q, dq, ddq = _interp(segment.q, s), f * _interp(segment.dq, s), f * f * _interp(segment.ddq, s)
    q[-1], dq[-1], ddq[-1] = segment.q[-1], 0.0, 0.0
    return SegmentReference(q=q, dq=dq, ddq=ddq)
