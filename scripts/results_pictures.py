"""Render one picture per task for docs/results.md: the FR3 replay's last frame of one episode of
the pipeline sweep (``docs/experiments/pipeline_all_tasks.toml``).

For each task it takes the first seed whose FR3 replay succeeded, else the first seed that was
replayed at all, replays that episode's exported trajectory on the FR3 and renders its first and
last frames side by side from the scene's ``overview`` camera, with the goal markers shown. A
task with no replayed episode gets the twin's execution of its first successful plan instead.

Usage: python scripts/results_pictures.py docs/results/pipeline_all_tasks.csv docs/results/pictures
"""

from __future__ import annotations

import csv
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen, before MuJoCo loads

import mujoco
import numpy as np

from franka_icem.replay import replay_file
from franka_icem.twin.render import write_png


def pick(rows: list[dict[str, str]]) -> dict[str, str] | None:
    replayed = [r for r in rows if r["status"] == "ok" and r["fr3_success"] in ("true", "false")]
    for r in sorted(replayed, key=lambda r: int(r["seed"])):
        if r["fr3_success"] == "true":
            return r
    return min(replayed, key=lambda r: int(r["seed"])) if replayed else None


def render_frames(model: mujoco.MjModel, data: mujoco.MjData, frames: Sequence[Callable[[], None]],
                  out: Path) -> None:
    """Render one frame per state-setter from the ``overview`` camera, side by side, to ``out``."""
    renderer = mujoco.Renderer(model, height=368, width=480)
    images = []
    try:
        for set_state in frames:
            set_state()
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="overview")
            images.append(np.asarray(renderer.render(), dtype=np.uint8))
    finally:
        renderer.close()
    write_png(np.concatenate(images, axis=1), out)


def render(row: dict[str, str], out: Path) -> str:
    folder = Path(row["artifacts"])
    trajectory = next(folder.glob("*.csv"))
    plan = next(folder.glob("*.plan.json"))
    report, scene = replay_file(trajectory, plan=plan)
    rec = report.recording
    assert rec is not None
    m = scene.model
    data = scene.new_data()
    data.mocap_pos[scene.goal_mocap] = rec.goals[: len(scene.goal_mocap)]

    def at_row(r: int) -> Callable[[], None]:
        def set_state() -> None:
            data.qpos[:] = rec.qpos[r]
        return set_state

    render_frames(m, data, [at_row(0), at_row(rec.num_rows - 1)], out)
    errors = ", ".join(f"{1e3 * e:.0f} mm" for e in report.object_errors)
    verdict = "succeeded" if report.passed else "failed: " + "; ".join(report.reasons[:1])
    return f"seed {row['seed']}, FR3 replay {verdict} (object errors {errors or '-'})"


def render_twin(row: dict[str, str], out: Path) -> str:
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.twin.config import default_twin
    from franka_icem.twin.env import TwinEnv

    plan = load_plan(next(Path(row["artifacts"]).glob("*.plan.json")))
    env = TwinEnv(default_twin(plan.task), plan.task)
    env.reset(int(plan.metadata["seed"]))
    m, d = env.model, env.data
    n_obj = 0 if plan.objects is None else plan.objects.shape[1]
    obj_adr = [m.joint(f"object{i}_joint").qposadr[0] for i in range(n_obj)]

    def at_step(k: int) -> Callable[[], None]:
        # the recorded twin states (the twin may have changed since the plan was made)
        def set_state() -> None:
            d.qpos[env.slide_qpos_idx] = plan.tcp[k]
            d.qpos[env.finger_qpos_idx] = 0.5 * plan.gripper_width[k]
            if plan.objects is not None:
                for i, adr in enumerate(obj_adr):
                    d.qpos[adr:adr + 7] = plan.objects[k, i]
        return set_state

    render_frames(m, d, [at_step(0), at_step(plan.num_steps)], out)
    return f"seed {row['seed']}, the twin's execution (no FR3 replay: {row['export_error'][:80]})"


def main(results: str, out_dir: str) -> None:
    rows = list(csv.DictReader(open(results, newline="")))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for task in dict.fromkeys(r["task"] for r in rows):
        row = pick([r for r in rows if r["task"] == task])
        if row is not None:
            print(f"{task}: {render(row, out / f'{task}.png')}")
            continue
        planned = [r for r in rows if r["task"] == task and r["success"] == "true"]
        if planned:
            print(f"{task}: {render_twin(min(planned, key=lambda r: int(r['seed'])), out / f'{task}.png')}")
        else:
            print(f"{task}: no successful episode")


if __name__ == "__main__":
    main(*sys.argv[1:3])
