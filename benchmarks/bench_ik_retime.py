"""Benchmark: IK + time parameterisation of a 1000-step plan (target: under 2 s on this machine).

    python benchmarks/bench_ik_retime.py [--repeat 3] [--plan tests/data/plans/long_stack_1000.plan.json]

Times, per IK backend: building the backend (model with obstacles), plan_to_joint_path, retime,
and the sample-level check; prints a Markdown table for docs/performance.md.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

from franka_icem.cartesian_plan import load_plan
from franka_icem.ik import IKConfig, default_obstacles, make_backend, plan_to_joint_path
from franka_icem.timing import RetimeConfig, check_trajectory, retime

DEFAULT_PLAN = Path(__file__).resolve().parents[1] / "tests" / "data" / "plans" / "long_stack_1000.plan.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", type=Path, default=DEFAULT_PLAN, help="plan file to convert")
    parser.add_argument("--repeat", type=int, default=3, help="runs per backend (median reported)")
    args = parser.parse_args()

    plan = load_plan(args.plan)
    retime_config = RetimeConfig()
    print(f"plan {args.plan.name}: {plan.num_steps} steps, {plan.tcp.shape[0]} waypoints; "
          f"python {platform.python_version()}, {platform.processor() or platform.machine()}")
    print()
    print("| backend | build [s] | IK [s] | retime [s] | check [s] | IK + retime [s] | IK targets | "
          "1 kHz samples | trajectory [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ("mink", "placo"):
        config = IKConfig(backend=name)  # type: ignore[arg-type]
        rows = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            backend = make_backend(config, default_obstacles())
            t1 = time.perf_counter()
            path = plan_to_joint_path(plan, config, backend=backend)
            t2 = time.perf_counter()
            traj = retime(path, retime_config)
            t3 = time.perf_counter()
            check = check_trajectory(traj, retime_config.envelope())
            t4 = time.perf_counter()
            if not check.passed:
                raise SystemExit(f"{name}: trajectory fails the check:\n{check.summary()}")
            rows.append((t1 - t0, t2 - t1, t3 - t2, t4 - t3))
        build, ik, rt, chk = (statistics.median(col) for col in zip(*rows, strict=True))
        targets = sum(s.q.shape[0] for s in path.segments)
        samples = sum(s.num_samples for s in traj.segments)
        arm = sum(s.duration for s in traj.segments)
        print(f"| {name} | {build:.3f} | {ik:.3f} | {rt:.3f} | {chk:.3f} | {ik + rt:.3f} | {targets} | "
              f"{samples} | {arm:.1f} |")


if __name__ == "__main__":
    main()
