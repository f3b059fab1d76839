"""Write ``stack_scripted.plan.json``: the default stack task solved by the scripted policy.

    python tests/data/execute/generate_stack_plan.py

The scripted (oracle) policy of ``franka_icem.tasks.scripted`` drives the default stack twin
(scenes/stack.toml, seed 0) as the MPC loop would, and the plan records what the planner records
(TCP path, applied hand commands, finger widths, object poses, the twin and the episode), so the
export and ``franka-icem execute`` treat it like any plan. It takes seconds instead of the
minutes an iCEM+TL plan takes, which keeps the execute tests inside CI's time.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.cartesian_plan import CartesianPlan, save_plan
from franka_icem.plan_task import twin_workspace
from franka_icem.tasks.scripted import scripted_policy
from franka_icem.twin.config import default_twin
from franka_icem.twin.env import TwinEnv
from franka_icem.versions import software_versions

HERE = Path(__file__).resolve().parent
TASK = "stack"
SEED = 0
SETTLE_STEPS = 10
"""Control steps with the hand open and the TCP still after the policy's last move."""


def build_plan(seed: int = SEED) -> CartesianPlan:
    """Run the scripted stack policy in the default twin and record it as a plan."""
    cfg = default_twin(TASK)
    env = TwinEnv(cfg)
    episode = env.reset(seed)
    policy = scripted_policy(TASK, cfg, episode)

    def objects() -> Any:
        s = env.state()
        return np.concatenate([s.objects_pos, s.objects_quat], axis=-1).reshape(-1, 7)

    tcp, width, objs = [env.tcp.copy()], [env.finger_width], [objects()]
    actions, applied = [], []
    steps = 0
    for _ in range(env.task.default_episode_length):
        action = policy(env.state())
        env.step(action)
        steps += 1
        actions.append(action)
        applied.append(env.gripper_command)
        tcp.append(env.tcp.copy())
        width.append(env.finger_width)
        objs.append(objects())
        if env.success():
            break
    for _ in range(SETTLE_STEPS):  # hold still, hand open, as the MPC loop's settle steps do
        hold = np.array([0.0, 0.0, 0.0, 1.0])
        env.step(hold)
        actions.append(hold)
        applied.append(env.gripper_command)
        tcp.append(env.tcp.copy())
        width.append(env.finger_width)
        objs.append(objects())
    success = bool(env.success())
    final = env.state()
    metadata: dict[str, Any] = {
        "seed": seed,
        "planner": "scripted (tests/data/execute/generate_stack_plan.py)",
        "reward": None,
        "twin_file": f"scenes/{TASK}.toml (default)",
        "twin_sha256": None,
        "twin": json.loads(json.dumps(dataclasses.asdict(cfg), default=str)),
        "workspace": twin_workspace(cfg),
        "episode": episode.to_dict(),
        "steps": steps,
        "final_object_error": np.linalg.norm(final.objects_pos - episode.goals, axis=-1).tolist(),
        "software": software_versions(),
    }
    return CartesianPlan(
        tcp=np.asarray(tcp), gripper=np.asarray(applied), gripper_width=np.asarray(width),
        actions=np.asarray(actions), dt=env.control_dt, task=TASK, success=success,
        metadata=metadata, objects=np.asarray(objs),
    )


if __name__ == "__main__":
    plan = build_plan()
    out = HERE / "stack_scripted.plan.json"
    save_plan(plan, out)
    print(f"wrote {out}: {len(plan.actions)} steps, success={plan.success}")
