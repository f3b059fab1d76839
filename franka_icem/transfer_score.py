"""The paper's transfer criterion dR(U -> D): do upstream elites already score well downstream?

    dR(U -> D) = E_{tau ~ elites of U} [R_D(tau)]  -  E_{tau ~ initial downstream samples} [R_D(tau)]

Both expectations are taken over sequences simulated from the downstream episode's start state
with the downstream reward over the planning horizon; positive values mean the upstream task is
expected to help. Averaged over several downstream seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from franka_icem.plan_task import TASK_DEFAULTS, make_twin_problem
from franka_icem.planners import ICEM, BatchRollout, PlannerConfig, TransferLibrary
from franka_icem.planners.transfer import fit_horizon
from franka_icem.tasks import get_task
from franka_icem.twin.config import TwinConfig, default_twin
from franka_icem.twin.env import TwinEnv

__all__ = ["TransferScore", "transfer_score"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TransferScore:
    """dR(U -> D) over seeds.

    Attributes:
        upstream, downstream: task names.
        per_seed: (S,) dR of each downstream seed.
        upstream_return: (S,) mean downstream return of the upstream elites.
        baseline_return: (S,) mean downstream return of the initial samples.
    """

    upstream: str
    downstream: str
    reward: str
    per_seed: Array
    upstream_return: Array
    baseline_return: Array

    @property
    def mean(self) -> float:
        """Mean dR over seeds."""
        return float(np.mean(self.per_seed))

    @property
    def std(self) -> float:
        """Standard deviation of dR over seeds."""
        return float(np.std(self.per_seed))


def transfer_score(
    library: TransferLibrary,
    downstream: str,
    seeds: range | list[int],
    reward: str | None = None,
    config: PlannerConfig | None = None,
    twin: TwinConfig | None = None,
    upstream_steps: int = 0,
) -> TransferScore:
    """Compute dR(U -> D) for one upstream library and one downstream task.

    Args:
        library: the upstream library: its elite sets of the first ``upstream_steps`` steps
            (0, the default: of every step of the upstream episode) form E_U.
        downstream: downstream task name.
        seeds: downstream episode seeds.
        reward: downstream reward kind (default: the task's default).
        config: downstream planner settings (horizon, samples, init_std, beta) for the baseline.
        twin: downstream twin (default ``scenes/<downstream>.toml``).
        upstream_steps: how many upstream steps' elites enter the expectation.
    """
    defaults = TASK_DEFAULTS[downstream]
    reward = reward or defaults.reward
    config = config or defaults.config
    task = get_task(downstream)
    env = TwinEnv(twin or default_twin(downstream), task)
    steps = library.num_steps if upstream_steps <= 0 else upstream_steps
    elites = library.elites[:steps].reshape(-1, *library.elites.shape[2:])
    elites = fit_horizon(elites, config.horizon)
    per_seed, up_ret, base_ret = [], [], []
    for seed in seeds:
        episode = env.reset(seed)
        problem = make_twin_problem(env, task, episode, reward)
        sampler = ICEM(problem, config, seed=seed)
        baseline = sampler.sample(config.samples)
        rollout = BatchRollout(problem, max(len(elites), len(baseline)), threads=config.threads)
        state = env.get_state()
        r_up = float(np.mean(rollout.evaluate(state, np.clip(elites, -1, 1)).returns))
        r_base = float(np.mean(rollout.evaluate(state, baseline).returns))
        per_seed.append(r_up - r_base)
        up_ret.append(r_up)
        base_ret.append(r_base)
    return TransferScore(
        upstream=library.task,
        downstream=downstream,
        reward=reward,
        per_seed=np.asarray(per_seed),
        upstream_return=np.asarray(up_ret),
        baseline_return=np.asarray(base_ret),
    )
