"""Validation speed on a 30 s (30k-sample) trajectory, per check family, plus trajectory IO.

    python benchmarks/bench_validate.py [--seconds 30] [--repeat 3]

Builds a trajectory of ruckig rest-to-rest moves between random safe configurations (0.4 of the
FR3 limits) with gripper actions between them, writes it in every format, and times reading,
validation per check family (best of ``--repeat``) and, for comparison, a brute-force
self-collision check (every pair at every sample) against the conservative advancement the
validator uses.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from franka_icem.gripper import GripperAction
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.trajectory_io import (
    FORMATS,
    default_suffix,
    read_timeline,
    timeline_from_trajectory,
    write_trajectory,
)
from franka_icem.validation import ValidationConfig, default_scene_boxes, validate_timeline
from franka_icem.validation.collision_checks import CollisionStats, check_self_collision
from franka_icem.validation.context import CheckContext
from tests.trajectory_factory import SAFE_Q, ruckig_segment


def build(seconds: float, seed: int = 0) -> JointTrajectory:
    rng = np.random.default_rng(seed)
    segs, actions = [], []
    q = SAFE_Q[0]
    total = 0.0
    while total < seconds:
        target = SAFE_Q[int(rng.integers(len(SAFE_Q)))] + rng.uniform(-0.25, 0.25, 7)
        seg = ruckig_segment(q, target, 0.4)
        segs.append(seg)
        total += seg.duration
        q = target
        if total < seconds:
            act = GripperAction("grasp", 0.04, force=20.0, duration=0.3) if len(actions) % 2 == 0 else \
                GripperAction("move", 0.08, duration=0.3)
            actions.append(act)
            total += act.duration
    return JointTrajectory(segments=tuple(segs), gripper_actions=tuple(actions))


def best(fn, repeat: int) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    traj = build(args.seconds)
    tl = timeline_from_trajectory(traj)
    print(f"trajectory: {tl.num_rows} rows, {len(traj.segments)} segments, "
          f"{len(traj.gripper_actions)} gripper actions, {tl.t[-1]:.1f} s")

    with tempfile.TemporaryDirectory() as tmp:
        for fmt in FORMATS:
            path = Path(tmp) / f"t{default_suffix(fmt)}"
            tw, _ = best(lambda: write_trajectory(traj, path, fmt), 1)  # noqa: B023
            tr, _ = best(lambda: read_timeline(path, fmt), args.repeat)  # noqa: B023
            print(f"  {fmt:9s} write {tw:6.3f} s  read {tr:6.3f} s  size {path.stat().st_size / 1e6:6.1f} MB")

    cfg = ValidationConfig()
    t_all, report = best(lambda: validate_timeline(tl, cfg), args.repeat)
    print(f"validate (all checks, default table): {t_all:.3f} s, passed={report.passed}")  # type: ignore[attr-defined]
    for c in report.checks:  # type: ignore[attr-defined]
        print(f"  {c.name:15s} {c.status:8s} {c.seconds:.3f} s")

    ctx = CheckContext(tl, cfg, default_scene_boxes())
    _ = ctx.model
    stats = CollisionStats()
    t_adv, _ = best(lambda: check_self_collision(ctx, stats), 1)
    pairs = len(ctx.model.self_pairs)
    print(f"self-collision, conservative advancement: {t_adv:.3f} s, {stats.distance_calls} distance calls "
          f"({stats.distance_calls / (pairs * tl.num_rows):.1%} of {pairs} pairs x {tl.num_rows} samples), "
          f"{stats.placement_updates} FK updates")
    import pinocchio as pin

    vm = ctx.model
    gm = vm.geom_model
    gd = pin.GeometryData(gm)
    pair_ids = [gm.findCollisionPair(pin.CollisionPair(a, b)) for a, b in vm.self_pairs.tolist()]
    q_full = vm.full_q(tl.q, ctx.widths)
    n = min(tl.num_rows, 3000)
    t0 = time.perf_counter()
    for k in range(n):
        pin.updateGeometryPlacements(vm.model, vm.data, gm, gd, q_full[k])
        for p in pair_ids:
            pin.computeDistance(gm, gd, p)
    brute = (time.perf_counter() - t0) * tl.num_rows / n
    print(f"self-collision, brute force (every pair, every sample): {brute:.2f} s "
          f"(extrapolated from {n} samples)")


if __name__ == "__main__":
    main()
