"""Figure: how a retimed plan uses the FR3 limits and how closely it follows the plan.

    python benchmarks/plot_ik_retime.py [--plan PLAN] [-o docs/figures/ik_retime_stack.png]

Panels over the 1 kHz samples of every arm segment (back to back): the TCP's distance from the
plan's path [mm], and the largest joint velocity, acceleration and jerk as fractions of the FR3
limits (velocity against the position-dependent limit), with the envelope (margin) marked.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from franka_icem.cartesian_plan import load_plan
from franka_icem.ik import IKConfig, default_obstacles, make_backend, plan_to_joint_path
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.limits import FR3_LIMITS
from franka_icem.timing import RetimeConfig, retime

ROOT = Path(__file__).resolve().parents[1]


def _polyline_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, ab = poly[:-1], np.diff(poly, axis=0)
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    out = np.empty(points.shape[0])
    for s in range(0, points.shape[0], 2000):
        p = points[s:s + 2000, None, :]
        t = np.clip(np.einsum("nmj,mj->nm", p - a[None], ab) / ab2, 0.0, 1.0)
        out[s:s + 2000] = np.linalg.norm(p - a[None] - t[..., None] * ab[None], axis=2).min(axis=1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", type=Path, default=ROOT / "tests/data/plans/stack.plan.json")
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs/figures/ik_retime_stack.png")
    args = parser.parse_args()

    config, rconfig = IKConfig(), RetimeConfig()
    backend = make_backend(config, default_obstacles())
    path = plan_to_joint_path(load_plan(args.plan), config, backend=backend)
    traj = retime(path, rconfig)
    env = rconfig.envelope()

    t0, rows = 0.0, []
    for p_seg, seg in zip(path.segments, traj.segments, strict=True):
        t = t0 + np.arange(seg.num_samples) * SAMPLE_PERIOD
        t0 = t[-1]
        pos = np.array([backend.tcp_pose(q)[0] for q in seg.q])
        err = (np.full(seg.num_samples, np.nan) if p_seg.kind == "move"
               else _polyline_distance(pos, p_seg.tcp_target) * 1e3)
        lo, up = FR3_LIMITS.velocity_bounds(seg.q)
        ratio = np.where(seg.dq >= 0, seg.dq / np.maximum(up, 1e-9), seg.dq / np.minimum(lo, -1e-9))
        vel = np.max(ratio, axis=1)
        acc = np.max(np.abs(seg.ddq) / FR3_LIMITS.ddq_max, axis=1)
        padded = np.concatenate([np.repeat(seg.q[:1], 3, 0), seg.q, np.repeat(seg.q[-1:], 3, 0)])
        jerk = np.abs(np.diff(padded, 3, axis=0)) / SAMPLE_PERIOD**3 / FR3_LIMITS.dddq_max
        rows.append((t, err, vel, acc, np.max(jerk, axis=1)[1:-2][: seg.num_samples]))

    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    labels = ("TCP off the plan [mm]", "velocity / limit", "acceleration / limit", "jerk / limit")
    for i, (ax, label) in enumerate(zip(axes, labels, strict=True)):
        for t, *series in rows:
            y = series[i]
            ax.plot(t[: y.shape[0]], y, lw=0.8, color="C0")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].axhline(config.tolerance_pos * 1e3, color="C3", ls="--", lw=1, label="tolerance")
    for ax in axes[1:]:
        ax.axhline(env.margin, color="C3", ls="--", lw=1, label=f"envelope (margin {env.margin:g})")
        ax.set_ylim(0, 1.05)
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("arm motion time [s] (gripper actions not shown)")
    fig.suptitle(f"{args.plan.name}: {len(traj.segments)} segments, "
                 f"{traj.duration:.1f} s with gripper actions")
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
