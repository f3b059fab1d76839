"""``franka-icem sim-robot``: a simulated FR3 (franky-sim) on 127.0.0.1 for ``execute``."""

from __future__ import annotations

import json
import signal
import threading
from pathlib import Path
from typing import Annotated, Any

import typer

from franka_icem.cli._app import app, console, handle_errors

__all__ = ["sim_robot"]


@app.command("sim-robot")
@handle_errors
def sim_robot(
    trajectory: Annotated[Path | None, typer.Argument(
        help="Exported trajectory: its plan's twin objects are placed at the plan's episode, and the "
             "task's success test is applied to the final state.")] = None,
    at_start: Annotated[bool, typer.Option(help="Start the arm at the trajectory's first sample (default: "
                                           "franky-sim's own start pose).")] = False,
    objects: Annotated[bool, typer.Option(help="Add the twin's table, shelf and objects.")] = True,
    state_out: Annotated[Path | None, typer.Option(help="Write the final state and task outcome as JSON "
                                                   "when stopped.")] = None,
) -> None:
    """Serve a simulated FR3 + Franka Hand on 127.0.0.1 until Ctrl-C (or SIGTERM)."""
    import numpy as np

    from franka_icem.execute.sim_server import SimServerConfig, serve, task_outcome

    twin = episode = None
    start_q = None
    width = 0.08
    if trajectory is not None:
        from franka_icem.replay.replayer import episode_from_plan
        from franka_icem.replay.sources import load_replay_inputs

        inputs = load_replay_inputs(trajectory)
        if objects:
            twin, episode = inputs.twin, episode_from_plan(inputs.plan)
        width = inputs.trajectory.initial_gripper_width
        if at_start:
            start_q = tuple(float(x) for x in inputs.trajectory.start_q)
    cfg = SimServerConfig(start_q=start_q, start_width=width, twin=twin, episode=episode)
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    def ready(host: str) -> None:
        console.print(f"franky-sim FR3 ready on {host} (Ctrl-C stops)", highlight=False)

    final = serve(cfg, stop, on_ready=ready)
    out: dict[str, Any] = {"final_state": final.to_dict()}
    console.print(f"stopped after {final.sim_time:.3f} s simulated; q = {np.round(final.q, 4).tolist()}, "
                  f"hand {1e3 * final.finger_width:.1f} mm", highlight=False)
    if twin is not None and episode is not None:
        outcome = task_outcome(final, twin, episode)
        out["task"] = {"name": twin.task, "success": outcome.success,
                       "goal_errors": outcome.goal_errors.tolist(), "threshold": outcome.threshold}
        console.print(outcome.describe(), highlight=False)
    if state_out is not None:
        state_out.write_text(json.dumps(out, indent=1) + "\n")
