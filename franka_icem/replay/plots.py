"""PNG plots of a replay: joint positions, velocities, accelerations and jerk against the FR3
limits, tracking errors, torques, and the TCP path against the plan.

Figures are drawn with matplotlib's object API on an Agg canvas (no pyplot, no global backend).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.limits import ARM_JOINT_NAMES, FR3_LIMITS, FR3Limits
from franka_icem.replay.report import ReplayRecording, ReplayReport

__all__ = ["PLOT_FILES", "write_plots"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

PLOT_FILES: tuple[str, ...] = (
    "joint_positions.png", "joint_velocities.png", "joint_accelerations.png", "joint_jerk.png",
    "joint_torques.png", "tracking.png", "tcp_path.png",
)
"""Files :func:`write_plots` writes."""

_REF = {"color": "tab:blue", "lw": 1.0, "label": "commanded"}
_SIM = {"color": "tab:orange", "lw": 0.8, "ls": "--", "label": "simulated"}
_LIM = {"color": "tab:red", "lw": 0.8, "ls": ":", "label": "limit"}


def _figure(rows: int, cols: int = 1, height: float = 1.5, width: float = 10.0) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, max(3.0, height * rows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=cols == 1, squeeze=False)
    return fig, axes


def _shade_holds(ax: Any, rec: ReplayRecording) -> None:
    hold = rec.segment < 0
    if not np.any(hold):
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hold.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(rec.t[a], rec.t[min(b, rec.num_rows) - 1], color="0.92", lw=0)


def _segment_jerk(rec: ReplayRecording) -> Array:
    """Jerk [rad/s^3] of the commanded accelerations inside each segment; NaN while holding."""
    jerk = np.full_like(rec.ddq_ref, np.nan)
    for s in np.unique(rec.segment[rec.segment >= 0]):
        rows = np.flatnonzero(rec.segment == s)
        if rows.size >= 2:
            jerk[rows] = np.gradient(rec.ddq_ref[rows], SAMPLE_PERIOD, axis=0)
    return jerk


def _per_joint(path: Path, rec: ReplayRecording, title: str, unit: str, ref: Array, sim: Array | None,
               limits: Callable[[int], tuple[Array | float, Array | float]] | None) -> Path:
    fig, axes = _figure(7)
    for j in range(7):
        ax = axes[j, 0]
        _shade_holds(ax, rec)
        ax.plot(rec.t, ref[:, j], **_REF)
        if sim is not None:
            ax.plot(rec.t, sim[:, j], **_SIM)
        if limits is not None:
            lo, hi = limits(j)
            for bound in (lo, hi):
                if np.ndim(bound) == 0:
                    ax.axhline(float(bound), **_LIM)
                else:
                    ax.plot(rec.t, bound, **_LIM)
        ax.set_ylabel(f"{ARM_JOINT_NAMES[j]}\n[{unit}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    axes[0, 0].legend(uniq.values(), uniq.keys(), fontsize=7, loc="upper right", ncol=3)
    axes[-1, 0].set_xlabel("t [s] (grey: arm holds for a gripper action or the final settle)")
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    return path


def _tracking(path: Path, report: ReplayReport, rec: ReplayRecording) -> Path:
    fig, axes = _figure(4, height=2.0)
    ax = axes[0, 0]
    err = 1e3 * (rec.q - rec.q_ref)
    for j in range(7):
        ax.plot(rec.t, err[:, j], lw=0.8, label=ARM_JOINT_NAMES[j])
    tol = 1e3 * float(report.config.get("joint_tracking_tolerance", np.nan))
    ax.axhline(tol, **_LIM)
    ax.axhline(-tol, **{**_LIM, "label": None})
    ax.set_ylabel("q_sim - q_ref\n[mrad]")
    ax.legend(fontsize=7, ncol=7, loc="upper right")
    ax = axes[1, 0]
    ax.plot(rec.t, 1e3 * np.linalg.norm(rec.tcp - rec.tcp_ref, axis=1), color="tab:blue", lw=0.8,
            label="|TCP_sim - TCP(q_ref)|")
    ax.axhline(1e3 * float(report.config.get("tcp_tracking_tolerance", np.nan)), **_LIM)
    ax.set_ylabel("TCP error\n[mm]")
    ax.legend(fontsize=7, loc="upper right")
    ax = axes[2, 0]
    ax.plot(rec.t, 1e3 * rec.finger_width, color="tab:green", lw=1.0)
    ax.set_ylabel("finger width\n[mm]")
    ax = axes[3, 0]
    ax.plot(rec.t, rec.gripper_force, color="tab:purple", lw=1.0)
    ax.set_ylabel("gripper force\n[N]")
    ax.set_xlabel("t [s]")
    for row in axes[:, 0]:
        _shade_holds(row, rec)
        row.grid(alpha=0.3)
        row.tick_params(labelsize=7)
    fig.suptitle(f"Tracking ({report.task}: {'passed' if report.passed else 'FAILED'})")
    fig.savefig(path, dpi=110)
    return path


def _tcp_path(path: Path, report: ReplayReport, rec: ReplayRecording) -> Path:
    fig, axes = _figure(1, 3, width=15.0, height=5.0)
    views = (("x", "y", 0, 1, "top view"), ("x", "z", 0, 2, "side view (from -y)"),
             ("y", "z", 1, 2, "front view"))
    for ax, (xl, yl, a, b, name) in zip(axes[0], views, strict=True):
        ax.plot(rec.plan_tcp[:, a], rec.plan_tcp[:, b], "o-", color="0.5", ms=2.5, lw=0.8,
                label="plan (twin)")
        ax.plot(rec.tcp_ref[:, a], rec.tcp_ref[:, b], color="tab:blue", lw=1.0,
                label="commanded (FK of q_ref)")
        ax.plot(rec.tcp[:, a], rec.tcp[:, b], color="tab:orange", lw=0.8, ls="--", label="simulated FR3")
        for k in range(rec.objects_pos.shape[1]):
            ax.plot(rec.objects_pos[:, k, a], rec.objects_pos[:, k, b], color="tab:green", lw=1.2,
                    label="object" if k == 0 else None)
            ax.plot(rec.objects_pos[0, k, a], rec.objects_pos[0, k, b], "s", color="tab:green", ms=6)
        ax.plot(rec.goals[:, a], rec.goals[:, b], "*", color="tab:red", ms=12, label="goal")
        ax.set_xlabel(f"{xl} [m]")
        ax.set_ylabel(f"{yl} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    dev = report.plan_deviation_max
    fig.suptitle(f"TCP path against the plan (max deviation {1e3 * dev:.1f} mm)" if np.isfinite(dev)
                 else "TCP path against the plan")
    fig.savefig(path, dpi=110)
    return path


def write_plots(report: ReplayReport, out_dir: str | Path, limits: FR3Limits = FR3_LIMITS) -> list[Path]:
    """Write the replay's plots (:data:`PLOT_FILES`) into ``out_dir``.

    Args:
        report: a report with its recording.
        out_dir: directory (created if missing).
        limits: the limits drawn (default: the raw FR3 limits).

    Returns:
        The files written.

    Raises:
        ConfigError: when the report has no recording.
    """
    rec = report.recording
    if rec is None:
        raise ConfigError("the replay report has no recording to plot")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    vlo, vhi = limits.velocity_bounds(rec.q_ref)
    acc_sim = np.gradient(rec.dq, SAMPLE_PERIOD, axis=0) if rec.num_rows > 1 else np.zeros_like(rec.dq)
    def sym(bound: Array) -> Callable[[int], tuple[float, float]]:
        return lambda j: (-float(bound[j]), float(bound[j]))

    files = [
        _per_joint(out / PLOT_FILES[0], rec, "Joint positions", "rad", rec.q_ref, rec.q,
                   lambda j: (float(limits.q_min[j]), float(limits.q_max[j]))),
        _per_joint(out / PLOT_FILES[1], rec, "Joint velocities (limit: position-dependent FR3 bound)",
                   "rad/s", rec.dq_ref, rec.dq, lambda j: (vlo[:, j], vhi[:, j])),
        _per_joint(out / PLOT_FILES[2], rec, "Joint accelerations (simulated: finite differences)",
                   "rad/s²", rec.ddq_ref, acc_sim, sym(limits.ddq_max)),
        _per_joint(out / PLOT_FILES[3], rec, "Commanded joint jerk (finite differences of ddq_ref)",
                   "rad/s³", _segment_jerk(rec), None, sym(limits.dddq_max)),
        _per_joint(out / PLOT_FILES[4], rec, "Joint torques (servo + gravity compensation)", "Nm",
                   rec.tau, None, sym(rec.tau_max)),
        _tracking(out / PLOT_FILES[5], report, rec),
        _tcp_path(out / PLOT_FILES[6], report, rec),
    ]
    logger.info("wrote %d plots to %s", len(files), out)
    return files
