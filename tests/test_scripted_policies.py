"""Every task is solvable in the twin: a scripted policy succeeds, doing nothing does not.

This checks geometry (reachability of starts and goals, shelf and tower clearances), physics
(grasp, lift, push, slide, stack) and the success tests together.
"""

from __future__ import annotations

import numpy as np
import pytest

from franka_icem.tasks import TASK_NAMES
from franka_icem.tasks.scripted import scripted_policy
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv

SEEDS = range(5)
SLIDE_SEEDS = range(20)


def run_episode(env: TwinEnv, seed: int, scripted: bool) -> tuple[bool, bool]:
    """Run one default-length episode; return (success at the end, success at any step)."""
    episode = env.reset(seed)
    policy = scripted_policy(env.task.name, env.cfg, episode) if scripted else None
    ever = False
    for _ in range(env.task.default_episode_length):
        action = policy(env.state()) if policy is not None else np.zeros(4)
        env.step(action)
        ever = ever or env.success()
    return env.success(), ever


@pytest.mark.parametrize("name", [n for n in TASK_NAMES if n != "slide"])
def test_scripted_policy_solves_task(name: str) -> None:
    env = TwinEnv(default_twin(name))
    results = [run_episode(env, seed, scripted=True)[0] for seed in SEEDS]
    assert all(results), f"{name}: failed seeds {[s for s, ok in zip(SEEDS, results, strict=True) if not ok]}"


def test_scripted_policy_solves_slide_mostly() -> None:
    # the puck leaves the fingers with the pusher's peak speed within a control step (the servo
    # lags its target), so the scripted release lands within 5 cm on about 4 of 5 seeds (16 of
    # 20 with bound_brake, 19 of 20 without); require 70 %
    env = TwinEnv(default_twin("slide"))
    results = [run_episode(env, seed, scripted=True)[0] for seed in SLIDE_SEEDS]
    assert sum(results) >= 14, f"slide: {sum(results)} / {len(results)}"


@pytest.mark.parametrize("name", TASK_NAMES)
def test_doing_nothing_never_succeeds(name: str) -> None:
    env = TwinEnv(default_twin(name))
    for seed in SEEDS:
        _, ever = run_episode(env, seed, scripted=False)
        assert not ever, f"{name}, seed {seed}: success without doing anything"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["shelf1", "shelf2"])
def test_every_sampled_shelf_goal_is_reachable_with_the_clearance(name: str) -> None:
    """Reachable goals: over 30 episodes the scripted policy places every block on the goal the
    sampler drew, with the twin's hand clearance around the boards (the hand cannot get closer
    than 9 mm to them), so a planner that misses a goal misses it for its own reasons."""
    env = TwinEnv(default_twin(name))
    missed = []
    for seed in range(30):
        episode = env.reset(seed)
        policy = scripted_policy(name, env.cfg, episode)
        for _ in range(400):
            env.step(policy(env.state()))
            if env.success():
                break
        else:
            missed.append(seed)
    assert missed == []
