"""Step a plan's actions through its twin again and print what happened at every control step.

For finding a failure's mechanism: per step the action, the applied gripper command, the finger
opening, the TCP and every object's position, which objects the hand holds, the smallest
housing-to-object distance (held objects included, unlike the contact rule) and, with
``--contacts``, every touching geom pair but the table's.

The twin is rebuilt from the plan's own twin file (``metadata["twin"]["source"]``), checked
against the hash the plan recorded, so a scene file edited since the plan was made is refused
instead of silently replaying another twin. The plan is deterministic: the replay is the plan's
own run, rest steps included.

Usage: python scripts/trace_plan.py PLAN.plan.json [--steps A-B] [--contacts]
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import mujoco
import numpy as np

from franka_icem.cartesian_plan import load_plan
from franka_icem.tasks import get_task
from franka_icem.twin.config import load_twin
from franka_icem.twin.contact_monitor import ContactMonitor
from franka_icem.twin.env import TwinEnv


def _step_range(text: str | None, n: int) -> range:
    if not text:
        return range(n)
    lo, _, hi = text.partition("-")
    return range(int(lo), min(n, int(hi or lo) + 1))


def _contacts(model: mujoco.MjModel, data: mujoco.MjData, seen: dict[str, float]) -> None:
    for c in data.contact[: data.ncon]:
        if c.dist >= 5e-4:
            continue
        names = []
        for g in (c.geom1, c.geom2):
            body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
            names.append(f"{body}/{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or g}")
        key = " - ".join(names)
        if "table" not in key:
            seen[key] = min(seen.get(key, 1.0), float(c.dist))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plan", type=Path)
    parser.add_argument("--steps", help="steps to print, e.g. 40-60 (default: all)")
    parser.add_argument("--contacts", action="store_true", help="also list the touching geom pairs")
    args = parser.parse_args()

    plan = load_plan(args.plan)
    twin = plan.metadata.get("twin") or {}
    source = twin.get("source")
    if not source or not Path(source).is_file():
        sys.exit(f"{args.plan}: the plan's twin file {source!r} is not here; trace needs it")
    digest = hashlib.sha256(Path(source).read_bytes()).hexdigest()
    if twin.get("source_sha256") not in (None, digest):
        sys.exit(f"{source} changed since the plan was made (sha256 {digest[:12]}, the plan "
                 f"recorded {twin['source_sha256'][:12]}); check out the scene it was made with")
    task = get_task(plan.task)
    env = TwinEnv(load_twin(source), task)
    episode = env.reset(int(plan.metadata.get("seed", 0)))
    monitor = ContactMonitor(env.model, task.name, episode.n_objects)
    shown = _step_range(args.steps, len(plan.actions))
    print("goals", np.round(episode.goals, 3).tolist())
    for i, action in enumerate(plan.actions):
        closest = [np.inf]
        touching: dict[str, float] = {}

        def measure(data: mujoco.MjData, step: int = i, best: list[float] = closest,
                    seen: dict[str, float] = touching) -> None:
            best[0] = min(best[0], monitor.update(data, step))
            if args.contacts:
                _contacts(env.model, data, seen)

        env.step(action, after_substep=measure)
        if i not in shown:
            continue
        state = env.state()
        objects = " ".join(f"o{k}=({p[0]:.3f},{p[1]:.3f},{p[2]:.4f})"
                           for k, p in enumerate(state.objects_pos))
        held = "".join(str(int(h)) for h in env.objects_held(env.data.qpos))
        a = ",".join(f"{x:+.2f}" for x in action)
        print(f"{i:4d} a=({a}) cmd={env.gripper_command:+.0f} w={env.finger_width * 1e3:5.1f}mm "
              f"tcp=({env.tcp[0]:.3f},{env.tcp[1]:.3f},{env.tcp[2]:.4f}) {objects} held={held} "
              f"housing={closest[0] * 1e3:6.1f}mm")
        for pair, dist in touching.items():
            print(f"       {pair}: {dist * 1e3:+.2f} mm")
    if plan.objects is not None:  # the replay is the plan's own run: say so, or say it is not
        end = env.state().objects_pos
        off = float(np.max(np.linalg.norm(end - plan.objects[-1].reshape(-1, 7)[:, :3], axis=-1)))
        print(f"end: objects {off * 1e3:.3f} mm from where the plan recorded them")


if __name__ == "__main__":
    main()
