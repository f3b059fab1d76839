"""Test inputs for the replayer: scripted pick-and-place plans in the default pick_and_place twin,
turned into 1 kHz trajectories by the project's IK (mink) and retiming stages.

The plan is written by hand from TCP waypoints (a planner would produce the same kind of file):
over the block, down, grasp, lift, over the goal, down, open, up. ``shift`` moves every waypoint
after the start, so the re-solved trajectory grasps beside the block.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.ik import IKConfig, plan_to_joint_path
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.tasks import Episode
from franka_icem.timing import retime
from franka_icem.twin import TwinConfig, default_twin

Array = NDArray[np.float64]

OPEN = 0.08
BLOCK = 0.05
DT = 0.04
TRAVEL_Z = 0.13


def twin() -> TwinConfig:
    """The default pick_and_place twin (scenes/pick_and_place.toml)."""
    return default_twin("pick_and_place")


def episode(cfg: TwinConfig, block: Sequence[float] = (0.56, -0.06), goal: Sequence[float] = (0.44, 0.10),
            goal_lift: float = 0.0) -> Episode:
    """A pick_and_place episode with the block and goal where the test wants them."""
    half = 0.5 * cfg.objects[0].size[2]
    top = cfg.table.top_z
    return Episode(
        task="pick_and_place", seed=None,
        gripper_start=np.array(cfg.gripper.start), gripper_start_width=cfg.gripper.start_width,
        object_start=np.array([[block[0], block[1], top + half, 1.0, 0.0, 0.0, 0.0]]),
        object_size=np.array([cfg.objects[0].size]),
        goals=np.array([[goal[0], goal[1], top + half + goal_lift]]),
        extras={"goal_in_air": [goal_lift > 0]},
    )


def _smooth(a: Array, b: Array, max_step: float) -> list[Array]:
    n = max(2, int(np.ceil(1.5 * np.linalg.norm(b - a) / max_step)))
    x = np.arange(1, n + 1) / n
    s = 3 * x**2 - 2 * x**3
    return [a + (b - a) * si for si in s]


def pick_place_plan(cfg: TwinConfig, ep: Episode, shift: Sequence[float] = (0.0, 0.0, 0.0),
                    grasp_depth: float = 0.0025, place_z: float | None = None,
                    release: bool = True) -> CartesianPlan:
    """A 25 Hz plan that picks the episode's block and places it at the goal.

    Args:
        cfg: the twin.
        ep: the episode.
        shift: [m] added to every waypoint after the start (a plan that misses the block).
        grasp_depth: [m] TCP below the block centre at the grasp.
        place_z: [m] TCP height at the place (default: block centre at the goal height).
        release: open the hand at the goal (False for in-air goals, where it holds the block).
    """
    start = np.array(ep.gripper_start)
    obj = ep.object_start[0, :3]
    goal = ep.goals[0]
    d = np.asarray(shift, dtype=np.float64)
    grasp = np.array([obj[0], obj[1], obj[2] - grasp_depth]) + d
    above_obj = np.array([obj[0], obj[1], TRAVEL_Z]) + d
    place = np.array([goal[0], goal[1], (goal[2] - grasp_depth) if place_z is None else place_z]) + d
    above_goal = np.array([goal[0], goal[1], max(TRAVEL_Z, place[2] + 0.05)]) + d
    tcp: list[Array] = [start]
    closed: list[bool] = []
    width: list[float] = [OPEN]

    def go(target: Array, max_step: float = 0.02) -> None:
        for p in _smooth(tcp[-1], target, max_step):
            tcp.append(p)
            closed.append(closed[-1] if closed else False)
            width.append(width[-1])

    def grip(close: bool, steps: int = 5) -> None:
        for _ in range(steps):
            tcp.append(tcp[-1].copy())
            closed.append(close)
            width.append(BLOCK if close else OPEN)

    go(above_obj)
    go(grasp, 0.01)
    grip(True)
    go(above_obj, 0.01)
    go(above_goal)
    go(place, 0.01)
    if release:
        grip(False)
        go(place + np.array([0.0, 0.0, 0.08]), 0.01)
    else:
        grip(True, 3)
    cmd = np.where(np.array(closed), -1.0, 1.0)
    tcp_arr = np.array(tcp)
    actions = np.zeros((len(closed), 4))
    actions[:, :3] = np.clip(np.diff(tcp_arr, axis=0) / cfg.physics.action_scale, -1, 1)
    actions[:, 3] = cmd
    meta: dict[str, Any] = {
        "seed": 0,
        "planner": "scripted (tests/replay_cases.py)",
        "twin_file": "scenes/pick_and_place.toml (default)",
        "twin_sha256": None,
        "twin": json.loads(json.dumps(dataclasses.asdict(cfg), default=str)),
        "episode": ep.to_dict(),
        "shift": d.tolist(),
    }
    return CartesianPlan(tcp=tcp_arr, gripper=cmd, gripper_width=np.array(width), actions=actions, dt=DT,
                         task="pick_and_place", success=not np.any(d), metadata=meta)


def trajectory(plan: CartesianPlan, obstacles: Any = None) -> JointTrajectory:
    """IK (mink, default settings) and retiming of a plan."""
    path = plan_to_joint_path(plan, IKConfig(), obstacles=obstacles)
    return retime(path)


def scripted_twin_plan(task: str, seed: int, max_steps: int | None = None) -> CartesianPlan:
    """A plan recorded from the twin executing the task's scripted policy, with the metadata the
    planner writes (seed, default twin file, recorded twin, episode).

    The episode ends once the task is solved and every object has been placed (or after
    ``max_steps``, default three times the task's episode length).
    """
    from franka_icem.tasks.scripted import scripted_policy
    from franka_icem.twin import TwinEnv

    cfg = default_twin(task)
    env = TwinEnv(cfg)
    ep = env.reset(seed)
    policy = scripted_policy(task, cfg, ep)
    tcp, width, actions, applied = [env.tcp], [env.finger_width], [], []
    limit = max_steps or 3 * env.task.default_episode_length
    for _ in range(limit):
        a = policy(env.state())
        env.step(a)
        actions.append(a)
        applied.append(env.gripper_command)
        tcp.append(env.tcp)
        width.append(env.finger_width)
        if env.success() and getattr(policy, "index", ep.n_objects) >= ep.n_objects:
            break
    acts = np.array(actions)
    meta: dict[str, Any] = {
        "seed": seed,
        "planner": f"scripted {task} policy (tests/replay_cases.py)",
        "twin_file": f"scenes/{task}.toml (default)",
        "twin_sha256": None,
        "twin": json.loads(json.dumps(dataclasses.asdict(cfg), default=str)),
        "episode": ep.to_dict(),
    }
    return CartesianPlan(tcp=np.array(tcp), gripper=np.array(applied), gripper_width=np.array(width),
                         actions=acts, dt=env.control_dt, task=task, success=env.success(), metadata=meta)
