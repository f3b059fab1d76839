"""Jerk limitation of toppra's reference at the 1 kHz samples.

toppra limits velocity and acceleration but not jerk, and its acceleration steps from zero to
full at the start and back at the end. :func:`moving_average` turns its reference into a
jerk-limited motion from rest to rest: the reference q(t), held at rest before its start and
after its end, is averaged over a sliding time window of width W,
``q_W(t) = 1/W * integral_{t-W}^{t} q(tau) dtau``. Then ``dq_W(t) = (q(t) - q(t-W)) / W``,
``ddq_W(t) = (dq(t) - dq(t-W)) / W`` and ``dddq_W(t) = (ddq(t) - ddq(t-W)) / W``, all exact.
Velocity, acceleration and position stay inside the range the reference takes over the window,
the jerk is at most ``max |ddq(t) - ddq(t-W)| / W``, and W is the smallest whole number of
milliseconds for which that is within the limit. The motion lasts W longer than the reference and
deviates from the path by about ``(|dq| W)^2 * curvature / 24``.

Why not ruckig's online filter on the reference (tried first): run once per 1 ms sample and aimed
at the reference state 10 ms ahead, it holds every limit, but where toppra's jerk exceeds the
limit its synchronised profiles drifted up to 0.04-0.1 rad off the path on random 7-DoF paths,
and on the 1000-step benchmark plan ruckig 0.19 raised a synchronisation error. It also costs a
Python-level call per sample (about 20-30 us), while the average is vectorised.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TimeParameterizationError
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.timing.toppra_segment import ToppraReference

__all__ = ["moving_average", "path_deviation"]

Array = NDArray[np.float64]

_JERK_SLACK = 1e-6
"""Relative slack kept below the jerk limit when choosing the averaging window."""


def _extended(ref: ToppraReference, t: Array, order: int) -> Array:
    """The reference's ``order``-th derivative at ``t``, at rest outside [0, duration]."""
    inside = (t >= 0.0) & (t <= ref.duration)
    out = np.zeros((t.shape[0], 7))
    if order == 0:
        out[:] = ref.q_end
        out[t < 0.0] = ref.spline(0.0)
    if np.any(inside):
        out[inside] = ref.spline(t[inside], order) if order else ref.spline(t[inside])
    return out


def _jerk_of_window(ref: ToppraReference, window: float) -> Array:
    """(7,) max over t of |ddq(t) - ddq(t - W)| / W for the reference held at rest outside.

    ddq is piecewise linear in t (cubic spline) with jumps at 0 and the end, so the maximum sits
    at a knot, a knot + W, or next to a jump; those instants are evaluated on both sides.
    """
    knots = np.asarray(ref.spline.x, dtype=np.float64)
    eps = 1e-9
    base = np.concatenate([knots, knots + window])
    t = np.concatenate([base - eps, base + eps, base])
    diff = _extended(ref, t, 2) - _extended(ref, t - window, 2)
    return np.asarray(np.max(np.abs(diff), axis=0) / window)


def moving_average(
    ref: ToppraReference, *, max_jerk: Array, max_window: float = 0.2,
) -> tuple[Array, Array, Array, float]:
    """Jerk-limit toppra's reference by a sliding time average (see the module docstring).

    Args:
        ref: toppra's timing of the path.
        max_jerk: (7,) [rad/s^3] jerk limit of the output.
        max_window: [s] longest window tried before this fails.

    Returns:
        (q, dq, ddq, W): samples every 1 ms, each (N, 7), from ``ref``'s start at rest to exactly
        its end at rest, and the window W [s] used.

    Raises:
        TimeParameterizationError: if no window up to ``max_window`` holds the jerk limit.
    """
    if ref.duration == 0.0:
        zero = np.zeros((1, 7))
        return ref.q_end[None, :].copy(), zero, zero.copy(), 0.0
    jmax = np.asarray(max_jerk, dtype=np.float64) * (1.0 - _JERK_SLACK)
    steps = 1
    while True:
        window = steps * SAMPLE_PERIOD
        jerk = _jerk_of_window(ref, window)
        if np.all(jerk <= jmax):
            break
        # |ddq(t) - ddq(t - W)| <= 2 max|ddq|, so W >= 2 max|ddq| / jerk limit always works
        needed = np.max(jerk * window / jmax)
        steps = max(steps + 1, int(np.ceil(needed / SAMPLE_PERIOD - 1e-9)))
        if steps * SAMPLE_PERIOD > max_window + 1e-12:
            raise TimeParameterizationError(
                f"no averaging window up to {max_window} s brings the jerk under the limit "
                f"(needs {needed:.3f} s); lower accel_scale"
            )
    q0 = np.asarray(ref.spline(0.0), dtype=np.float64)
    antider = ref.spline.antiderivative()
    a0 = np.asarray(antider(0.0), dtype=np.float64)
    a_end = np.asarray(antider(ref.duration), dtype=np.float64) - a0

    def integral(t: Array) -> Array:
        """integral_0^t of (q_extended(tau) - q0) dtau, shape (len(t), 7)."""
        out = np.zeros((t.shape[0], 7))
        inside = (t > 0.0) & (t <= ref.duration)
        out[inside] = antider(t[inside]) - a0 - q0 * t[inside, None]
        after = t > ref.duration
        out[after] = a_end - q0 * ref.duration + (ref.q_end - q0) * (t[after, None] - ref.duration)
        return out

    n = int(np.ceil((ref.duration + window) / SAMPLE_PERIOD - 1e-9)) + 1
    t: Array = np.arange(n, dtype=np.float64) * SAMPLE_PERIOD
    before: Array = t - window
    q = q0 + (integral(t) - integral(before)) / window
    dq = (_extended(ref, t, 0) - _extended(ref, before, 0)) / window
    ddq = (_extended(ref, t, 1) - _extended(ref, before, 1)) / window
    q[0] = q0
    q[-1] = ref.q_end
    dq[0] = dq[-1] = 0.0
    ddq[0] = ddq[-1] = 0.0
    return q, dq, ddq, window


def path_deviation(q: Array, ref_q: Array, window: int) -> Array:
    """Distance [rad] of every sample of ``q`` from the polyline through ``ref_q``.

    Only reference segments within ``window`` samples of the same index are searched (the filter
    stays close to the reference in time), so a sample that lags further reads as far away.

    Args:
        q: (N', 7) [rad] filtered samples.
        ref_q: (N, 7) [rad] reference samples (a fine polyline of the path).
        window: search window [samples] around each index.

    Returns:
        (N',) [rad] Euclidean joint-space distances.
    """
    n_ref = ref_q.shape[0]
    if n_ref == 1:
        return np.asarray(np.linalg.norm(q - ref_q[0], axis=1))
    a_all = ref_q[:-1]
    ab_all = ref_q[1:] - ref_q[:-1]
    ab2_all = np.maximum(np.einsum("ij,ij->i", ab_all, ab_all), 1e-300)
    idx = np.arange(q.shape[0])
    best = np.full(q.shape[0], np.inf)
    for off in range(-window, window + 1):
        seg = np.clip(idx + off, 0, n_ref - 2)
        a = a_all[seg]
        ab = ab_all[seg]
        t = np.clip(np.einsum("ij,ij->i", q - a, ab) / ab2_all[seg], 0.0, 1.0)
        d = np.linalg.norm(q - a - t[:, None] * ab, axis=1)
        np.minimum(best, d, out=best)
    return best
