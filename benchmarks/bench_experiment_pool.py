"""Does the experiment pool scale? The same small grid with 1 worker and with 2 workers.

Runs ``push``, iCEM, default planner settings, seeds 0-3 (4 episodes) twice on the local pool:
once with 1 worker (2 physics threads per episode on a 2-core machine) and once with 2 workers
(1 thread each), writes both results files to a temporary directory, checks that the two runs
gave identical outcomes, and prints wall times and the load average before and after (other
jobs on the machine change the numbers; say what ran beside it).

Usage: python benchmarks/bench_experiment_pool.py [--seeds 0-3] [--task push] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from franka_icem.experiments import (
    RunnerConfig,
    available_cores,
    experiment_from_dict,
    read_results,
    run_experiment,
)

OUTCOME = ("success", "steps", "final_errors_m", "physics_steps")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="push")
    parser.add_argument("--planner", default="icem")
    parser.add_argument("--seeds", default="0-3")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    episodes = experiment_from_dict({"name": "bench", "task": args.task, "planner": args.planner,
                                     "seeds": args.seeds}).episodes()
    print(f"{len(episodes)} episodes of {args.task} / {args.planner}, {available_cores()} cores")
    outcomes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in args.workers:
            path = Path(tmp) / f"workers{workers}.csv"
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            summary = run_experiment(episodes, path, RunnerConfig(workers=workers))
            wall = time.perf_counter() - t0
            rows = read_results(path)
            outcomes[workers] = {r["episode_id"]: tuple(r[k] for k in OUTCOME) for r in rows}
            per_episode = sum(float(r["wall_time_s"]) for r in rows) / len(rows)
            steps = sum(int(r["steps"]) for r in rows)
            print(f"workers {workers} x threads {summary.threads}: {wall:.1f} s wall for {len(rows)} "
                  "episodes "
                  f"({steps} control steps, {summary.succeeded} succeeded), {per_episode:.1f} s per episode "
                  f"inside a worker; load average before {load:.2f}, after {os.getloadavg()[0]:.2f}")
    first = next(iter(outcomes.values()))
    same = all(o == first for o in outcomes.values())
    print("identical outcomes in every run:", same)


if __name__ == "__main__":
    main()
