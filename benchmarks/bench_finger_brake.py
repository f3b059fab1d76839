"""What the finger brake costs in the planner's action path.

Times ``TwinEnv.action_to_ctrl`` on 400 random stack3 states (the TCP near block 0, random finger
openings, velocities and actions) with ``[physics] finger_brake`` on and off, in the same run:
best of 5 rounds of 100 calls each. Run: ``python benchmarks/bench_finger_brake.py`` (a few
seconds). Compare the ratio, not the absolute times, on a shared machine.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv


def _time(env: TwinEnv, n: int = 400, rounds: int = 5, calls: int = 100) -> float:
    env.reset(0)
    d = env.data
    rng = np.random.default_rng(0)
    q = np.repeat(d.qpos[None], n, 0)
    q[:, env.slide_qpos_idx] = q[:, env.object_qpos_idx[0, :3]] + rng.normal(0, 0.04, (n, 3))
    q[:, env.finger_qpos_idx] = rng.uniform(0.0, 0.04, (n, 2))
    v = rng.normal(0, 0.3, (n, env.nv))
    c = np.repeat(d.ctrl[None], n, 0)
    a = rng.uniform(-1, 1, (n, 4))
    best = np.inf
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(calls):
            env.action_to_ctrl(q, v, c, a)
        best = min(best, (time.perf_counter() - t) / calls)
    return best


def main() -> None:
    cfg = default_twin("stack3")
    times = {}
    for on in (True, False):
        env = TwinEnv(dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, finger_brake=on)))
        times[on] = _time(env)
    print(f"action_to_ctrl on 400 stack3 states: finger brake on {times[True] * 1e3:.2f} ms, "
          f"off {times[False] * 1e3:.2f} ms (x {times[True] / times[False]:.2f})")


if __name__ == "__main__":
    main()
