"""Planner throughput vs the raw batched-physics limit vs a naive per-candidate loop.

Measures, in one run on the same twin scene and thread count:

1. raw:     ``mujoco.batch`` stepping P simulations for h control steps of 20 substeps with
            fixed controls (no Python between substeps) -> the physics limit [steps/s];
2. planner: the iCEM planner's physics steps per second of planning time during MPC on the task
            (action mapping, state copies, reward and the CEM update included);
3. naive:   a per-candidate Python loop on one MjData (mj_setState, set ctrl, mj_step x 20, read
            qpos, reward), the pattern the batched rollout replaces.

Usage: python benchmarks/bench_planner.py --task stack --steps 10 --threads 2
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import mujoco.batch
import numpy as np

from franka_icem.plan_task import TASK_DEFAULTS, make_twin_problem
from franka_icem.planners import make_planner
from franka_icem.tasks import get_task
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv


def bench_raw(env: TwinEnv, nsim: int, horizon: int, threads: int, repeats: int) -> float:
    batch = mujoco.batch.Batch(env.model, nsim=nsim, nthread=threads)
    state = env.get_state()
    ctrl = batch.bind("ctrl")
    ids = np.arange(nsim, dtype=np.int32)
    rng = np.random.default_rng(0)
    steps = 0
    t0 = time.perf_counter()
    for _ in range(repeats):
        batch.state[:] = state
        for _t in range(horizon):
            ctrl[:] = env.action_to_ctrl(batch.bind("qpos"), batch.bind("qvel"), ctrl,
                                         rng.uniform(-1, 1, (nsim, 4)))
            batch.step(ids, nstep=env.substeps)
            steps += nsim * env.substeps
    return steps / (time.perf_counter() - t0)


def bench_naive(env: TwinEnv, nsim: int, horizon: int, reward, repeats: int) -> float:
    model, data = env.model, mujoco.MjData(env.model)
    state = env.get_state()
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    rng = np.random.default_rng(0)
    steps = 0
    t0 = time.perf_counter()
    for _ in range(repeats):
        for _c in range(nsim):
            mujoco.mj_setState(model, data, state, spec)
            qs, vs = [], []
            for _t in range(horizon):
                data.ctrl[:] = env.action_to_ctrl(data.qpos, data.qvel, data.ctrl, rng.uniform(-1, 1, 4))
                for _s in range(env.substeps):
                    mujoco.mj_step(model, data)
                qs.append(data.qpos.copy())
                vs.append(data.qvel.copy())
                steps += env.substeps
            reward(np.array(qs)[None], np.array(vs)[None], np.zeros((1, horizon, 4)))
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="stack")
    parser.add_argument("--steps", type=int, default=8, help="MPC steps measured")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    task = get_task(args.task)
    env = TwinEnv(default_twin(args.task), task)
    episode = env.reset(args.seed)
    defaults = TASK_DEFAULTS[args.task]
    config = defaults.config.replace(threads=args.threads)
    problem = make_twin_problem(env, task, episode, defaults.reward)
    planner = make_planner("icem", problem, config, seed=args.seed)
    nsim = config.samples + int(config.elites * config.fraction_elites_reused) + 1

    raw = bench_raw(env, nsim, config.horizon, args.threads, repeats=args.steps * config.iterations)
    t_plan, steps = 0.0, 0
    for _ in range(args.steps):
        t0 = time.perf_counter()
        action = planner.plan(env.get_state())
        t_plan += time.perf_counter() - t0
        assert planner.last is not None
        steps += planner.last.physics_steps
        env.step(action)
    planner_rate = steps / t_plan
    naive = bench_naive(env, nsim, config.horizon, problem.reward, repeats=1)
    result = {
        "task": args.task,
        "threads": args.threads,
        "population": nsim,
        "horizon": config.horizon,
        "substeps": env.substeps,
        "raw_steps_per_s": raw,
        "planner_steps_per_s": planner_rate,
        "planner_share_of_raw": planner_rate / raw,
        "naive_steps_per_s": naive,
        "planner_speedup_over_naive": planner_rate / naive,
        "seconds_per_control_step": t_plan / args.steps,
    }
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for k, v in result.items():
            print(f"{k:28s} {v:,.3f}" if isinstance(v, float) else f"{k:28s} {v}")


if __name__ == "__main__":
    main()
