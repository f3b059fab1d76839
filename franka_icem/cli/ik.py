"""``franka-icem ik`` (CartesianPlan -> JointPath) and ``franka-icem retime`` (JointPath ->
JointTrajectory)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors
from franka_icem.errors import ConfigError

__all__ = ["ik", "retime"]


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".plan.json", ".path.json", ".traj.json", ".json"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def _parse_start_q(text: str | None) -> np.ndarray | None:
    if text is None or text.strip() == "home":
        return None
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError as exc:
        raise ConfigError(f"--start-q must be 'home' or 7 numbers (rad), got {text!r}") from exc
    if len(values) != 7:
        raise ConfigError(f"--start-q must be 'home' or 7 numbers (rad), got {len(values)} numbers")
    return np.asarray(values)


@app.command()
@handle_errors
def ik(
    plan_file: Annotated[Path, typer.Argument(help="Plan file (*.plan.json) written by the planner.")],
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Joint path file to write (default: PLAN's name with .path.json)."
    )] = None,
    backend: str = typer.Option("mink", "--ik", help="IK backend: mink (MJCF) or placo (URDF)."),
    start_q: str | None = typer.Option(
        None, "--start-q",
        help="Robot configuration at the start: 'home' (default) or 7 joint angles (rad), comma-separated.",
    ),
    yaw: float = typer.Option(0.0, help="TCP yaw about the base z axis (rad); the TCP points down."),
    tolerance_mm: float = typer.Option(2.0, "--tolerance-mm", help="Position tolerance per waypoint (mm)."),
    tolerance_deg: float = typer.Option(
        1.0, "--tolerance-deg", help="Orientation tolerance per waypoint (deg)."
    ),
    densify_mm: float = typer.Option(5.0, "--densify-mm", help="Largest TCP step between IK targets (mm)."),
    margin: float = typer.Option(0.9, help="Safety factor (0, 1] of the joint limits the IK keeps to."),
    min_distance: float = typer.Option(
        0.05, "--min-distance-from-limits", help="Distance (rad) the IK keeps from the padded joint limits."
    ),
    obstacles_file: Annotated[Path | None, typer.Option(
        "--obstacles",
        help="JSON file with a list of boxes {name, pos, half_size, quat} in the base frame (m) "
             "(default: a table whose top is at z = 0).",
    )] = None,
    table_height: float = typer.Option(0.0, help="Height (m) of the default table's top."),
    no_obstacles: bool = typer.Option(False, "--no-obstacles", help="Ignore every obstacle."),
) -> None:
    """Convert a Cartesian plan into a continuous FR3 joint path (differential IK)."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.ik import (
        BoxObstacle,
        IKConfig,
        default_obstacles,
        obstacles_from_dicts,
        plan_to_joint_path,
    )
    from franka_icem.io_utils import check_output_file
    from franka_icem.joint_path import save_joint_path

    plan = load_plan(plan_file)
    out = output or plan_file.with_name(_stem(plan_file) + ".path.json")
    check_output_file(out, "joint path file")
    config = IKConfig(
        backend=backend,  # type: ignore[arg-type]
        yaw=yaw, tolerance_pos=tolerance_mm * 1e-3, tolerance_rot_deg=tolerance_deg,
        densify_step=densify_mm * 1e-3, margin=margin, min_distance_from_limits=min_distance,
    )
    obstacles: tuple[BoxObstacle, ...]
    if no_obstacles:
        obstacles = ()
    elif obstacles_file is not None:
        from franka_icem.io_utils import load_json_input

        items = load_json_input(obstacles_file, "obstacles file", ConfigError)
        if not isinstance(items, list):
            raise ConfigError(f"{str(obstacles_file)!r} must hold a JSON list of boxes")
        obstacles = obstacles_from_dicts(items)
    else:
        obstacles = default_obstacles(table_height)
    path = plan_to_joint_path(plan, config, start_q=_parse_start_q(start_q), obstacles=obstacles)
    save_joint_path(path, out)
    tracking = path.metadata["ik"]["tracking"]
    table = Table(title=f"joint path ({config.backend})")
    for col in ("segment", "kind", "waypoints", "then"):
        table.add_column(col)
    for i, seg in enumerate(path.segments):
        then = path.gripper_actions[i] if i < len(path.gripper_actions) else None
        table.add_row(str(i), seg.kind, str(seg.q.shape[0]),
                      "" if then is None else f"{then.kind} to {then.width * 1e3:.0f} mm")
    console.print(table)
    console.print(
        f"{tracking['waypoints']} plan waypoints, max error "
        f"{tracking['max_position_error_m'] * 1e3:.3f} mm / "
        f"{tracking['max_orientation_error_deg']:.3f} deg (tolerance {tolerance_mm:g} mm / "
        f"{tolerance_deg:g} deg), IK {path.metadata['ik']['wall_time_s']:.2f} s"
    )
    console.print(f"wrote {escape(str(out))}")


@app.command()
@handle_errors
def retime(
    path_file: Annotated[Path, typer.Argument(help="Joint path file (*.path.json) written by `ik`.")],
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Trajectory file to write (default: PATH's name with .traj.json)."
    )] = None,
    timing: str = typer.Option(
        "plan", help="plan: the plan's own timing where the limits allow (a path made from a plan); "
                     "optimal: the path alone, as fast as --speed-scale / --accel-scale allow."),
    plan_speed: float = typer.Option(
        1.0, help="With --timing plan: largest fraction (0, 1] of the plan's speed."),
    speed_scale: float = typer.Option(
        0.5, help="With --timing optimal: fraction (0, 1] of the velocity limits to plan with."),
    accel_scale: float = typer.Option(
        0.5, help="With --timing optimal: fraction (0, 1] of the acceleration limits to plan with."),
    jerk_scale: float = typer.Option(0.5, help="Fraction (0, 1] of the jerk limit enforced at 1 kHz."),
    margin: float = typer.Option(
        0.9, help="Safety factor (0, 1] of the envelope every sample must hold (FR3 limits x margin)."
    ),
) -> None:
    """Time-parameterise a joint path at 1 kHz inside the FR3 limits (toppra, jerk filter, ruckig)."""
    from franka_icem.io_utils import check_output_file
    from franka_icem.joint_path import load_joint_path
    from franka_icem.joint_trajectory import save_trajectory_json
    from franka_icem.timing import RetimeConfig, check_trajectory
    from franka_icem.timing import retime as retime_path

    path = load_joint_path(path_file)
    out = output or path_file.with_name(_stem(path_file) + ".traj.json")
    check_output_file(out, "trajectory file")
    config = RetimeConfig(timing=timing, plan_speed=plan_speed, speed_scale=speed_scale,
                          accel_scale=accel_scale, jerk_scale=jerk_scale, margin=margin)
    traj = retime_path(path, config)
    save_trajectory_json(traj, out)
    check = check_trajectory(traj, config.envelope())
    table = Table(title="trajectory (1 kHz)")
    for col in ("segment", "kind", "timing", "samples", "duration (s)", "x plan", "attempts"):
        table.add_column(col)
    for seg in traj.metadata["retime"]["segments"]:
        scale = seg.get("time_scale")
        table.add_row(str(seg["index"]), seg["kind"], str(seg.get("timing", "")), str(seg["num_samples"]),
                      f"{seg['duration']:.3f}", "" if scale is None else f"{scale:.2f}", str(seg["attempts"]))
    console.print(table)
    peak = check.peak_ratio
    console.print(
        f"duration {traj.duration:.2f} s (arm {sum(s.duration for s in traj.segments):.2f} s); peak "
        f"velocity {peak['velocity']:.2f}, acceleration {peak['acceleration']:.2f}, jerk "
        f"{peak['jerk']:.2f} of the envelope (margin {margin:g}); check "
        f"{'passed' if check.passed else 'FAILED'}"
    )
    console.print(f"wrote {escape(str(out))}")
