"""Physics throughput of the 4-DoF twin per task, and the cost of scoring a population.

Run from the repository root: ``python benchmarks/twin_step_rate.py``. Prints single-thread
physics steps per second (MjData stepping with random Fetch actions, 20 substeps per control step)
and the time of ``decode`` + ``reward`` for an (n, h) = (47, 30) population.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from franka_icem.tasks import TASK_NAMES
from franka_icem.twin import TwinEnv, default_twin


def physics_rate(env: TwinEnv, control_steps: int = 400) -> float:
    rng = np.random.default_rng(0)
    env.reset(0)
    actions = rng.uniform(-1.0, 1.0, size=(control_steps, 4))
    start = time.perf_counter()
    for a in actions:
        env.apply_action(env.data.qpos, env.data.qvel, env.data.ctrl, env.data.act, a)
        mujoco.mj_step(env.model, env.data, nstep=env.substeps)
    return control_steps * env.substeps / (time.perf_counter() - start)


def scoring_time(env: TwinEnv, n: int = 47, h: int = 30, repeats: int = 50) -> dict[str, float]:
    episode = env.reset(0)
    qpos = np.tile(env.data.qpos, (n, h, 1))
    qvel = np.tile(env.data.qvel, (n, h, 1))
    out = {}
    for kind in env.task.reward_kinds:
        start = time.perf_counter()
        for _ in range(repeats):
            env.task.reward(env.decode(qpos, qvel), episode, kind)
        out[kind] = (time.perf_counter() - start) / repeats
    return out


def main() -> None:
    print(f"mujoco {mujoco.__version__}; physics steps/s (1 thread), decode+reward for (47, 30) [ms]")
    for name in TASK_NAMES:
        env = TwinEnv(default_twin(name))
        rate = physics_rate(env)
        score = scoring_time(env)
        cost = ", ".join(f"{k} {1e3 * v:.2f}" for k, v in score.items())
        print(f"{name:15s} {rate / 1e3:6.1f}k steps/s   {cost}")


if __name__ == "__main__":
    main()
