"""``franka-icem tasks`` and ``franka-icem show``: the task suite and pictures of its scenes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors


@app.command("tasks")
@handle_errors
def tasks_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print the task list as JSON.")] = False,
) -> None:
    """List the tasks with a one-line description and their defaults (planner, reward, transfer
    source, elites, robust planning, episode limit of plan/pipeline, physics step)."""
    from franka_icem.plan_task import TASK_DEFAULTS
    from franka_icem.tasks import TASK_NAMES, get_task
    from franka_icem.twin.config import default_twin

    rows = []
    for name in TASK_NAMES:
        row = get_task(name).summary()
        d = TASK_DEFAULTS[name]
        physics = default_twin(name).physics
        row["defaults"] = {"planner": d.planner, "reward": d.reward, "transfer_from": d.transfer_from,
                           "samples": d.config.samples, "elites": d.config.elites,
                           "horizon": d.config.horizon, "robust_trials": d.config.robust_trials,
                           "max_steps": d.max_steps or row["episode_length"]}
        row["physics"] = {"timestep": physics.timestep, "substeps": physics.substeps}
        rows.append(row)
    if as_json:
        console.print_json(json.dumps(rows))
        return
    table = Table(title="franka-icem tasks (default twins in scenes/<task>.toml)")
    # names are never cut (on a narrow or no terminal the other columns wrap instead), so that
    # `franka-icem tasks | grep NAME` finds every task
    table.add_column("task", no_wrap=True, min_width=max(len(r["name"]) for r in rows))
    for col in ("description", "objects", "steps", "success", "rewards", "defaults", "physics"):
        table.add_column(col, overflow="fold")
    for r in rows:
        success = f"{r['success_threshold']:g} m" + (", at rest + released" if r["requires_rest"] else "")
        d = r["defaults"]
        source = f" <- {d['transfer_from']}" if d["transfer_from"] else ""
        defaults = (f"{d['planner']} ({d['reward']}){source}"
                    + f", N={d['samples']} K={d['elites']} h={d['horizon']}"
                    + (f", robust {d['robust_trials']}" if d["robust_trials"] > 1 else "")
                    + f", {d['max_steps']} steps")
        p = r["physics"]
        table.add_row(r["name"], r["description"], str(r["objects"]), str(r["episode_length"]), success,
                      ", ".join(r["reward_kinds"]), defaults,
                      f"{p['substeps']} x {1e3 * p['timestep']:g} ms")
    console.print(table)
    console.print("Control: 25 Hz (physics: substeps x timestep per control step); action [-1, 1]^4 = "
                  "TCP motion (0.05 m per step at full scale) + gripper (> 0 opens). steps: the task's "
                  "episode length; defaults: what plan and pipeline use (their own episode limit).")


@app.command("show")
@handle_errors
def show_command(
    output: Annotated[Path, typer.Option("-o", "--output", help="PNG file to write.")],
    task: Annotated[str | None, typer.Option("--task", help="Task name (see `franka-icem tasks`).")] = None,
    twin: Annotated[Path | None, typer.Option(
        "--twin", help="Twin description (TOML); default scenes/<task>.toml.")] = None,
    fr3: Annotated[bool, typer.Option(
        "--fr3", help="Render the FR3 scene (7-DoF arm at home) instead of the twin.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Episode seed: object starts and goals.")] = 0,
    camera: Annotated[str, typer.Option("--camera", help="Camera: overview or top.")] = "overview",
    width: Annotated[int, typer.Option("--width", help="Image width in pixels.")] = 960,
    height: Annotated[int, typer.Option("--height", help="Image height in pixels.")] = 720,
    workspace: Annotated[bool, typer.Option(
        "--workspace", help="Draw the twin's TCP workspace box (the slide ranges).")] = False,
) -> None:
    """Render a task's scene offscreen, to check that the twin matches the real table."""
    from franka_icem.twin.config import resolve_twin
    from franka_icem.twin.render import RenderConfig, render_scene, write_png

    cfg = resolve_twin(task, twin)
    rc = RenderConfig(seed=seed, fr3=fr3, camera=camera, width=width, height=height,
                      show_workspace=workspace)
    path = write_png(render_scene(cfg, rc), output)
    source = cfg.source if cfg.source is not None else "(built in)"
    console.print(f"{'FR3' if fr3 else 'twin'} scene of task [bold]{cfg.task}[/] from "
                  f"{escape(str(source))}, seed {seed}, camera {escape(camera)}: wrote {escape(str(path))}")
