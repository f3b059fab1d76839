"""Cost of the twin's action path in the planner's rollouts: ``apply_action`` (controls and the
servo anti-windup, what the planner uses since session 10) against the old ``action_to_ctrl``
path (controls only), on the same stack twin, in alternating rounds.

Usage: python benchmarks/bench_action_path.py [--rounds 4]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from franka_icem.plan_task import make_twin_problem
from franka_icem.planners.rollout import BatchRollout
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4, help="alternating rounds (default 4)")
    args = parser.parse_args()
    env = TwinEnv(default_twin("stack"))
    episode = env.reset(0)
    new = make_twin_problem(env, env.task, episode, "staged")
    old = dataclasses.replace(new, apply_action=None,
                              action_to_ctrl=lambda q, v, c, a: env.action_to_ctrl(q, v, c, a))
    actions = np.random.default_rng(0).uniform(-1, 1, (47, 30, 4))
    state = env.get_state()
    batches = {"apply_action": BatchRollout(new, 47, threads=1),
               "action_to_ctrl": BatchRollout(old, 47, threads=1)}
    times: dict[str, list[float]] = {k: [] for k in batches}
    for _ in range(args.rounds):
        for name, batch in batches.items():
            start = time.perf_counter()
            batch.evaluate(state, actions)
            batch.evaluate(state, actions)
            times[name].append(time.perf_counter() - start)
    for name, values in times.items():
        print(f"{name}: median {np.median(values):.3f} s per 2 x 47 x 30 rollouts "
              f"(rounds: {', '.join(f'{v:.3f}' for v in values)})")


if __name__ == "__main__":
    main()
