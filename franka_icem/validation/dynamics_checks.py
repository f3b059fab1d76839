"""Joint torques by pinocchio RNEA (with the held object's mass) against the torque limits.

Velocities and accelerations are the backward finite differences of the commanded positions
(:func:`franka_icem.validation.kinematic_checks.segment_derivatives`), so the torques are those
the commanded motion needs, including gravity. A held object is a point mass at the TCP. The
torque rate (finite difference of the torque) is reported as a warning: in joint-position mode it
is a recommendation, and a jerk-limited motion at the FR3's jerk limit already exceeds it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.validation.context import CheckContext
from franka_icem.validation.kinematic_checks import segment_derivatives
from franka_icem.validation.report import Violation, exceedances

__all__ = ["check_torques", "joint_torques"]

Array = NDArray[np.float64]


def joint_torques(ctx: CheckContext) -> Array:
    """(N, 7) [Nm] torque per row: RNEA of (q, finite-difference dq, ddq), payload while held.

    Gripper hold rows get the static (gravity) torque.
    """
    import pinocchio as pin

    vm = ctx.model
    tl = ctx.tl
    model, data = vm.model, vm.data
    n = tl.num_rows
    v = np.zeros((n, 7))
    a = np.zeros((n, 7))
    for first, last in tl.segment_rows():
        d = segment_derivatives(tl.q[first : last + 1], first)
        m = last - first + 1
        v[first : last + 1] = d.velocity(0, m)
        a[first : last + 1] = d.acceleration(0, m)
    full_q = vm.full_q(tl.q, ctx.widths)
    nv = model.nv
    tau = np.empty((n, 7))
    lever = model.frames[vm.tcp_frame].placement.translation.copy()
    original = model.inertias[vm.hand_joint].copy()
    try:
        for phase in ctx.phases:
            model.inertias[vm.hand_joint] = original + pin.Inertia(
                phase.payload, lever, np.zeros((3, 3))
            ) if phase.payload > 0 else original
            vfull = np.zeros(nv)
            afull = np.zeros(nv)
            for k in range(phase.first_row, phase.last_row + 1):
                vfull[vm.arm_v] = v[k]
                afull[vm.arm_v] = a[k]
                tau[k] = pin.rnea(model, data, full_q[k], vfull, afull)[vm.arm_v]
    finally:
        model.inertias[vm.hand_joint] = original
    return tau


def check_torques(ctx: CheckContext) -> list[Violation]:
    """Torque over ``tau_max`` (errors) and torque rate over ``dtau_max`` (warnings)."""
    tl = ctx.tl
    tau_max, dtau_max = ctx.cfg.torque_limits
    tau = joint_torques(ctx)
    times = tl.nominal_time()
    rows = np.arange(tl.num_rows)
    labels = tuple(tl.joint_names)
    out: list[Violation] = []
    for phase in ctx.phases:
        sl = slice(phase.first_row, phase.last_row + 1)
        detail = f"payload {phase.payload:g} kg" + (f" ({phase.held})" if phase.held else "")
        out.extend(exceedances("torque", tau[sl], -tau_max, tau_max, times[sl], rows[sl], labels,
                               detail=detail, unit="Nm"))
    for s, (first, last) in enumerate(tl.segment_rows()):
        if last == first:
            continue
        rate = np.diff(tau[first : last + 1], axis=0) / SAMPLE_PERIOD
        sl = slice(first + 1, last + 1)
        out.extend(exceedances("torque_rate", rate, -dtau_max, dtau_max, times[sl], rows[sl], labels,
                               segment=s, severity="warning", unit="Nm/s"))
    return out
