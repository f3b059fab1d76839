"""Planner throughput vs the raw batched-physics limit vs a naive per-candidate loop.

Measures, in one run on the same twin scene and thread count:

1. raw:     ``mujoco.batch`` stepping P simulations for h control steps of 20 substeps with
            fixed controls (no Python between substeps) -> the physics limit [steps/s];
2. planner: the iCEM planner's physics steps per second of planning time during MPC on the task
            (action mapping, state copies, reward and the CEM update included);
3. naive:   a per-candidate Python loop on one MjData (mj_setState, set ctrl, mj_step x 20, read
            qpos, reward), the pattern the batched rollout replaces.

The raw limit and the planner are measured in alternating rounds (``--rounds``, each a block of
raw stepping, then ``--steps`` MPC steps), and the planner's share of the raw limit is reported
per round and as the median over rounds: on a shared machine the raw rate itself drifts by
10-20 % within minutes, so one raw block followed by one planner block measures the drift as much
as the planner.

Usage: python benchmarks/bench_planner.py --task stack --steps 8 --rounds 5 --threads 2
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
            env.apply_action(batch.bind("qpos"), batch.bind("qvel"), ctrl, batch.bind("act"),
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
                env.apply_action(data.qpos, data.qvel, data.ctrl, data.act, rng.uniform(-1, 1, 4))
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
    parser.add_argument("--steps", type=int, default=8, help="MPC steps measured per round")
    parser.add_argument("--rounds", type=int, default=5, help="alternating raw/planner rounds")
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

    raws, rates, t_plan = [], [], 0.0
    repeats = args.steps * config.iterations
    for _ in range(args.rounds):
        raws.append(bench_raw(env, nsim, config.horizon, args.threads, repeats=repeats))
        t_round, steps = 0.0, 0
        for _ in range(args.steps):
            t0 = time.perf_counter()
            action = planner.plan(env.get_state())
            t_round += time.perf_counter() - t0
            assert planner.last is not None
            steps += planner.last.physics_steps
            env.step(action)
        rates.append(steps / t_round)
        t_plan += t_round
    shares = [p / r for p, r in zip(rates, raws, strict=True)]
    naive = bench_naive(env, nsim, config.horizon, problem.reward, repeats=1)
    planner_rate = float(np.median(rates))
    result = {
        "task": args.task,
        "threads": args.threads,
        "population": nsim,
        "horizon": config.horizon,
        "substeps": env.substeps,
        "rounds": args.rounds,
        "raw_steps_per_s": float(np.median(raws)),
        "planner_steps_per_s": planner_rate,
        "planner_share_of_raw": float(np.median(shares)),
        "planner_share_min": min(shares),
        "planner_share_max": max(shares),
        "planner_share_per_round": shares,
        "naive_steps_per_s": naive,
        "planner_speedup_over_naive": planner_rate / naive,
        "seconds_per_control_step": t_plan / (args.steps * args.rounds),
    }
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for k, v in result.items():
            if isinstance(v, list):
                print(f"{k:28s} " + " ".join(f"{x:.3f}" for x in v))
            else:
                print(f"{k:28s} {v:,.3f}" if isinstance(v, float) else f"{k:28s} {v}")


if __name__ == "__main__":
    main()
