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
    """List the tasks with a one-line description and their defaults."""
    from franka_icem.tasks import TASK_NAMES, get_task

    rows = [get_task(name).summary() for name in TASK_NAMES]
    if as_json:
        console.print_json(json.dumps(rows))
        return
    table = Table(title="franka-icem tasks (default twins in scenes/<task>.toml)")
    # names are never cut (on a narrow or no terminal the other columns wrap instead), so that
    # `franka-icem tasks | grep NAME` finds every task
    table.add_column("task", no_wrap=True, min_width=max(len(r["name"]) for r in rows))
    for col in ("description", "objects", "steps", "success", "rewards"):
        table.add_column(col, overflow="fold")
    for r in rows:
        success = f"{r['success_threshold']:g} m" + (", at rest + released" if r["requires_rest"] else "")
        table.add_row(r["name"], r["description"], str(r["objects"]), str(r["episode_length"]), success,
                      ", ".join(r["reward_kinds"]))
    console.print(table)
    console.print("Control: 25 Hz (20 x 2 ms physics steps); action [-1, 1]^4 = TCP motion "
                  "(0.05 m per step at full scale) + gripper (> 0 opens).")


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
