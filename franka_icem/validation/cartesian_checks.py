"""Cartesian limits of the TCP (translation, rotation) and the elbow, from pinocchio FK.

Per arm segment, the TCP poses of the commanded samples (padded with rest before and after, as
the joint checks) are differenced at 1 kHz: translational velocity ``|p_k - p_{k-1}| / dt`` and
so on; rotational velocity ``omega_k = log(R_k R_{k-1}^T) / dt`` (base frame), its differences
for the angular acceleration and jerk. The elbow is Franka's elbow configuration, joint 3; its
limits (libfranka's) are tighter than joint 3's own velocity limit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.validation.context import CheckContext
from franka_icem.validation.report import Violation, exceedances

__all__ = ["angular_velocity", "check_cartesian"]

Array = NDArray[np.float64]
DT = SAMPLE_PERIOD


def angular_velocity(rot: Array) -> Array:
    """(n - 1, 3) [rad/s] ``log(R_k R_{k-1}^T) / dt`` for rotations (n, 3, 3)."""
    rel = np.einsum("nij,nkj->nik", rot[1:], rot[:-1])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos)
    w = 0.5 * np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                        rel[:, 1, 0] - rel[:, 0, 1]], axis=1)
    sin = np.sin(theta)
    scale = np.where(sin > 1e-9, theta / np.where(sin > 1e-9, sin, 1.0), 1.0)
    return w * scale[:, None] / DT


def _pad(x: Array) -> Array:
    return np.concatenate([np.repeat(x[:1], 3, axis=0), x, np.repeat(x[-1:], 3, axis=0)])


def check_cartesian(ctx: CheckContext) -> list[Violation]:
    """TCP translational and rotational velocity, acceleration and jerk; elbow limits."""
    tl = ctx.tl
    trans, rot_lim, elbow = ctx.cfg.cartesian_limits
    pos, rot = ctx.tcp
    times = tl.nominal_time()
    out: list[Violation] = []
    for s, (first, last) in enumerate(tl.segment_rows()):
        n = last - first + 1
        # padded index p = k + 3; derivative rows are reported at min(max(k, first), last)
        p = _pad(pos[first : last + 1])
        r = _pad(rot[first : last + 1])
        v = np.diff(p, axis=0) / DT                 # V(k), k = -2 .. n + 2
        w = angular_velocity(r)
        series = {
            "tcp_velocity": (np.linalg.norm(v, axis=1), -2, trans[0], "m/s"),
            "tcp_acceleration": (np.linalg.norm(np.diff(v, axis=0), axis=1) / DT, -1, trans[1], "m/s^2"),
            "tcp_jerk": (np.linalg.norm(np.diff(v, 2, axis=0), axis=1) / DT**2, 0, trans[2], "m/s^3"),
            "tcp_angular_velocity": (np.linalg.norm(w, axis=1), -2, rot_lim[0], "rad/s"),
            "tcp_angular_acceleration": (np.linalg.norm(np.diff(w, axis=0), axis=1) / DT, -1, rot_lim[1],
                                         "rad/s^2"),
            "tcp_angular_jerk": (np.linalg.norm(np.diff(w, 2, axis=0), axis=1) / DT**2, 0, rot_lim[2],
                                 "rad/s^3"),
        }
        q3 = _pad(tl.q[first : last + 1, 2:3])
        e_v = np.diff(q3, axis=0) / DT
        e_a = np.diff(e_v, axis=0) / DT
        e_j = np.diff(e_a, axis=0) / DT
        series["elbow_velocity"] = (e_v[:, 0], -2, elbow[0], "rad/s")
        series["elbow_acceleration"] = (e_a[:, 0], -1, elbow[1], "rad/s^2")
        series["elbow_jerk"] = (e_j[:, 0], 0, elbow[2], "rad/s^3")
        for kind, (values, k0, bound, unit) in series.items():
            ks = np.arange(values.shape[0]) + k0
            rows = first + np.clip(ks, 0, n - 1)
            label = "elbow (joint 3)" if kind.startswith("elbow") else ctx.model.spec.tcp_frame
            out.extend(exceedances(kind, values[:, None], -bound, bound, times[rows], rows, (label,),
                                   segment=s, unit=unit))
    return out
