"""What robust planning costs: wall time and physics per control step at K = 1, 2, 4 worlds.

For each task, plans the first control steps of the same episode with the task's defaults and
robust_trials = K, alternating K in rounds (so a busy machine slows every K alike), and reports
the median wall time per control step (steps 2..N: the first step includes building the batch)
and the physics steps per control step, with their ratios to K = 1.

    python benchmarks/robust_planning_cost.py --task push --task stack --steps 6 --rounds 2
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from franka_icem.plan_task import TaskPlanConfig, plan_task


def one(task: str, k: int, steps: int, seed: int, threads: int) -> tuple[float, float]:
    """(median wall s per control step after the first, physics steps per control step)."""
    from franka_icem.plan_task import TASK_DEFAULTS

    base = TaskPlanConfig(task=task, seed=seed, max_steps=steps).resolved()
    cfg = dataclasses.replace(base.config or TASK_DEFAULTS[task].config, robust_trials=k, threads=threads)
    req = dataclasses.replace(base, config=cfg)
    stamps: list[float] = []
    result = plan_task(req, progress=lambda p: stamps.append(p.elapsed))
    per_step = [b - a for a, b in itertools.pairwise(stamps)]
    return statistics.median(per_step), result.plan.metadata["physics_steps"] / max(1, result.plan.num_steps)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", action="append", help="tasks (default: push, stack)")
    p.add_argument("--k", type=int, action="append", help="worlds (default: 1, 2, 4)")
    p.add_argument("--steps", type=int, default=6, help="control steps per run")
    p.add_argument("--rounds", type=int, default=2, help="alternating rounds")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    tasks, ks = args.task or ["push", "stack"], args.k or [1, 2, 4]
    out = {"host_cores": os.cpu_count(), "load": os.getloadavg(), "steps": args.steps, "tasks": {}}
    for task in tasks:
        times: dict[int, list[float]] = {k: [] for k in ks}
        physics: dict[int, float] = {}
        for _ in range(args.rounds):
            for k in ks:
                t, ph = one(task, k, args.steps, args.seed, args.threads)
                times[k].append(t)
                physics[k] = ph
        rows = {}
        for k in ks:
            t = statistics.median(times[k])
            rows[k] = {"wall_per_step_s": round(t, 3), "physics_per_step": int(physics[k]),
                       "wall_ratio": round(t / statistics.median(times[ks[0]]), 2),
                       "physics_ratio": round(physics[k] / physics[ks[0]], 2)}
            print(f"{task} K={k}: {t:.3f} s per control step ({rows[k]['wall_ratio']}x), "
                  f"{physics[k]:,.0f} physics steps per control step ({rows[k]['physics_ratio']}x)",
                  flush=True)
        out["tasks"][task] = rows
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
