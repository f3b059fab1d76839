"""``franka-icem execute``: run a validated trajectory on an FR3 through franky."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from franka_icem.cli._app import app, console, err_console, handle_errors

__all__ = ["EXIT_FAILED", "EXIT_INTERRUPTED", "execute"]

EXIT_FAILED = 1
"""Exit code when the robot aborted a motion (control exception) or a hand call failed."""
EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (the arm was stopped with a stop motion)."""


@app.command()
@handle_errors
def execute(
    trajectory: Annotated[Path, typer.Argument(help="Exported trajectory (csv, libfranka, ros2 or json) "
                                               "with its NAME.manifest.json.")],
    host: Annotated[str, typer.Option(help="FCI address of the robot (e.g. 172.16.0.2; 127.0.0.1 for "
                                      "franky-sim).")],
    speed_factor: Annotated[float, typer.Option(
        help="Play the file 1/F times slower, F in (0, 1] (same path). Start with 0.1-0.3 on "
             "hardware.")] = 1.0,
    dry_run: Annotated[bool, typer.Option(help="Connect and check everything; move nothing.")] = False,
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Move to the trajectory's start without asking "
                                      "when the robot is elsewhere.")] = False,
    force: Annotated[bool, typer.Option(help="Run a file whose manifest is missing, not 'validated' or does "
                                        "not match (warned about and recorded in the log).")] = False,
    log: Annotated[Path | None, typer.Option(help="Write commanded and measured joint states and hand "
                                             "results to this CSV.")] = None,
    motion: Annotated[str, typer.Option(
        help="stream (every 1 kHz sample as a joint impedance reference) or waypoints (Ruckig "
             "through every --waypoint-step ms).")] = "stream",
    waypoint_step: Annotated[int, typer.Option(help="Waypoint spacing [ms] with --motion waypoints.")] = 10,
    report_json: Annotated[Path | None, typer.Option(help="Also write the report as JSON.")] = None,
) -> None:
    """Run a validated trajectory on the robot; refuses files without a validated manifest."""
    from franka_icem.execute import ExecuteConfig, execute_trajectory

    cfg = ExecuteConfig(host=host, speed_factor=speed_factor, dry_run=dry_run, assume_yes=yes, force=force,
                        motion=motion, waypoint_step=waypoint_step)  # type: ignore[arg-type]

    def confirm(question: str) -> bool:
        if not sys.stdin.isatty():
            return False
        return bool(typer.confirm(question, default=False))

    try:
        report = execute_trajectory(trajectory, cfg, confirm=confirm, log_path=log,
                                    progress=lambda line: console.print(escape(line), highlight=False))
    except KeyboardInterrupt:
        err_console.print("[bold red]interrupted[/] before any motion started; nothing moved")
        raise typer.Exit(code=EXIT_INTERRUPTED) from None
    lines = report.summary_lines()
    style = {"completed": "bold green", "dry_run": "bold cyan"}.get(report.status, "bold red")
    console.print(f"[{style}]{escape(lines[0])}[/]")
    for line in lines[1:]:
        console.print(escape(line))
    if report.log_path is not None:
        console.print(f"log: {report.log_path}")
    if report_json is not None:
        report_json.write_text(json.dumps(report.to_dict(), indent=1, allow_nan=True) + "\n")
    if report.status == "interrupted":
        raise typer.Exit(code=EXIT_INTERRUPTED)
    if report.status in ("hand_failed", "control_error"):
        raise typer.Exit(code=EXIT_FAILED)
