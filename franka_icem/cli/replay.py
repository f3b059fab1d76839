"""``franka-icem replay`` and ``franka-icem show-plan``: the FR3 sim-to-sim check and its videos."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal, cast

import typer
from rich.markup import escape
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors
from franka_icem.errors import ConfigError

if TYPE_CHECKING:
    from franka_icem.replay.report import ReplayReport
    from franka_icem.replay.video import VideoConfig

__all__ = ["replay", "show_plan"]


def _video_config(fps: int, width: int, height: int, camera: str, speed: float) -> VideoConfig:
    from franka_icem.replay.video import VideoConfig

    return VideoConfig(fps=fps, width=width, height=height, camera=camera, speed=speed)


def _print_report(report: ReplayReport) -> None:
    import numpy as np

    from franka_icem.limits import ARM_JOINT_NAMES
    verdict = "[bold green]PASSED[/]" if report.passed else "[bold red]FAILED[/]"
    console.print(f"Replay of [bold]{escape(report.task)}[/] on the FR3: {verdict}")
    for r in report.reasons:
        console.print(f"  [red]-[/] {escape(r)}")
    goal = ", ".join(f"{1e3 * e:.1f} mm" for e in report.object_errors)
    console.print(f"  task success: {report.success}; distance to goal: {goal} "
                  f"(threshold {1e3 * report.success_threshold:.0f} mm)")
    console.print(f"  TCP vs commanded: max {1e3 * report.tcp_tracking_max:.2f} mm, rms "
                  f"{1e3 * report.tcp_tracking_rms:.2f} mm; TCP vs plan: max "
                  f"{1e3 * report.plan_deviation_max:.1f} mm; gripper peak {report.peak_gripper_force:.1f} N")
    table = Table(title="Per joint")
    for col in ("joint", "tracking max [mrad]", "tracking rms [mrad]", "peak torque [Nm]", "limit [Nm]"):
        table.add_column(escape(col), justify="right")
    for j, name in enumerate(ARM_JOINT_NAMES):
        ratio = report.peak_torque[j] / report.tau_max[j]
        style = "red" if ratio >= 0.99 else ("yellow" if ratio > 0.8 else "")
        torque = f"{report.peak_torque[j]:.1f}"
        table.add_row(name, f"{1e3 * report.joint_tracking_max[j]:.2f}",
                      f"{1e3 * report.joint_tracking_rms[j]:.2f}",
                      f"[{style}]{torque}[/]" if style else torque, f"{report.tau_max[j]:.0f}")
    console.print(table)
    if report.gripper:
        grip = Table(title="Gripper actions")
        for col in ("#", "call", "width [mm]", "force [N]", "t [s]", "final width [mm]", "grasped", "object"):
            grip.add_column(escape(col))
        for g in report.gripper:
            grip.add_row(str(g.index), g.action.kind, f"{1e3 * g.action.width:.1f}", f"{g.action.force:.0f}",
                         f"{g.t_start:.2f}-{g.t_end:.2f}", f"{1e3 * g.final_width:.1f}",
                         "-" if g.grasped is None else str(g.grasped),
                         "-" if g.target_object is None else f"object{g.target_object}")
        console.print(grip)
    if report.unplanned_contacts:
        con = Table(title=f"Unplanned contacts ({report.num_unplanned_contacts})")
        for col in ("kind", "robot", "touches", "t [s]", "for [ms]", "depth [mm]", "force [N]"):
            con.add_column(escape(col))
        for e in report.unplanned_contacts:
            con.add_row(e.kind, escape(e.robot_geom), escape(e.other_geom), f"{e.t_start:.3f}",
                        f"{1e3 * (e.t_end - e.t_start) + 1:.0f}", f"{1e3 * e.max_penetration:.1f}",
                        f"{e.max_force:.1f}")
        console.print(con)
    for w in report.warnings:
        console.print(f"  [yellow]warning:[/] {escape(w)}")
    for note in report.source.get("notes", []):
        console.print(f"  [dim]{escape(note)}[/]")
    console.print(f"  [dim]{report.duration:.2f} s simulated in {report.wall_time:.2f} s "
                  f"({report.duration / max(report.wall_time, 1e-9):.1f}x real time); "
                  f"max joint error {1e3 * float(np.max(report.joint_tracking_max)):.2f} mrad[/]")


@app.command()
@handle_errors
def replay(
    trajectory: Annotated[Path, typer.Argument(
        help="Trajectory file to replay: csv, libfranka (with its sidecar), ros2 yaml or json.")],
    plan: Annotated[Path | None, typer.Option(
        help="The plan the trajectory was made from (default: named by the export manifest beside the "
             "file, or NAME.plan.json next to it).")] = None,
    twin: Annotated[Path | None, typer.Option(
        help="Twin config to build the FR3 scene from (default: the plan's twin file).")] = None,
    fmt: Annotated[str | None, typer.Option(
        "--format",
        help="Format of the trajectory file: csv, libfranka, ros2 or json (default: detected).")] = None,
    video: Annotated[Path | None, typer.Option(
        help="Render the replay offscreen into this MP4 file.")] = None,
    plots: Annotated[Path | None, typer.Option(
        help="Write PNG plots (joints against limits, tracking, torques, TCP path) into this "
             "directory.")] = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the report as JSON (only that) instead of tables.")] = False,
    report_out: Annotated[Path | None, typer.Option(
        "--report", help="Also write the report as JSON to this file.")] = None,
    settle_time: Annotated[float, typer.Option(
        help="Seconds the arm holds still after the trajectory before the task's success test.")] = 0.5,
    feedforward: Annotated[str, typer.Option(
        help="Servo command: 'velocity' (q_ref + (kv + damping)/kp * dq_ref) or 'none' (q_ref)."
    )] = "velocity",
    fps: Annotated[int, typer.Option(help="Video frames per second.")] = 25,
    width: Annotated[int, typer.Option(help="Video width in pixels (a multiple of 16).")] = 640,
    height: Annotated[int, typer.Option(help="Video height in pixels (a multiple of 16).")] = 480,
    camera: Annotated[str, typer.Option(
        help="Video camera: wide (table and whole arm), overview or top (the scene's cameras).")] = "wide",
    speed: Annotated[float, typer.Option(help="Video playback speed (2 = twice real time).")] = 1.0,
) -> None:
    """Replay a 1 kHz trajectory on the FR3 in the FR3 version of its twin scene.

    Exit code 0 when the task's own success test holds at the end and nothing unsafe happened
    (no unplanned contact, tracking within tolerance, no saturated torque, no joint limit);
    1 otherwise; 2 on bad input.
    """
    from franka_icem.replay import FEEDFORWARD_MODES, ReplayConfig, replay_file

    video_cfg = _video_config(fps, width, height, camera, speed) if video is not None else None
    if feedforward not in FEEDFORWARD_MODES:
        raise ConfigError(f"--feedforward {feedforward!r}: valid modes are {', '.join(FEEDFORWARD_MODES)}")
    try:
        mode = cast(Literal["velocity", "none"], feedforward)
        cfg = ReplayConfig(settle_time=settle_time, feedforward=mode)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (option --settle-time)") from exc
    report, scene = replay_file(trajectory, plan=plan, twin=twin, fmt=fmt, config=cfg)
    data = report.to_dict()
    robustness = _recorded_robustness(trajectory)
    if robustness is not None:
        data["robustness"] = robustness
    if video is not None and video_cfg is not None:
        from franka_icem.replay.video import render_replay_video

        data["video"] = str(render_replay_video(report, scene, video, video_cfg))
    if plots is not None:
        from franka_icem.replay.plots import write_plots

        data["plots"] = [str(p) for p in write_plots(report, plots)]
    if report_out is not None:
        from franka_icem.io_utils import atomic_write_text

        atomic_write_text(report_out, json.dumps(data, indent=1))
    if as_json:
        typer.echo(json.dumps(data, indent=1))
    else:
        _print_report(report)
        if robustness is not None:
            lo, hi = robustness.get("wilson95", [float("nan")] * 2)
            console.print(f"  robustness (franka-icem robustness, recorded in the manifest "
                          f"{escape(str(robustness.get('recorded', '')))}): {robustness.get('successes')}/"
                          f"{robustness.get('trials')} perturbed tables succeed ({lo:.0%}-{hi:.0%}), seed "
                          f"{robustness.get('seed')}")
        if video is not None:
            console.print(f"video: {escape(str(data['video']))}")
        if plots is not None:
            console.print(f"plots: {escape(str(plots))} ({len(data['plots'])} files)")
    if not report.passed:
        raise typer.Exit(code=1)


def _recorded_robustness(trajectory: Path) -> dict | None:
    """The robustness score recorded in the file's export manifest, if any (and still valid:
    ``record_in_manifest`` wrote it for the bytes the manifest lists)."""
    from franka_icem.errors import TrajectoryFormatError
    from franka_icem.export.manifest import load_manifest, manifest_path
    from franka_icem.io_utils import sha256_file

    path = manifest_path(trajectory)
    if not path.is_file():
        return None
    try:
        data = load_manifest(path)
    except TrajectoryFormatError:
        return None
    rob = data.get("robustness")
    listed = {e.get("path"): e.get("sha256") for e in data.get("files", [])}
    if not isinstance(rob, dict) or listed.get(Path(trajectory).name) != sha256_file(trajectory):
        return None
    return rob


@app.command("show-plan")
@handle_errors
def show_plan(
    plan: Annotated[Path, typer.Argument(help="Plan file (*.plan.json) to re-simulate in its twin.")],
    video: Annotated[Path, typer.Option(help="Output MP4 file.")],
    twin: Annotated[Path | None, typer.Option(
        help="Twin config (default: the plan's twin file).")] = None,
    fps: Annotated[int, typer.Option(help="Video frames per second.")] = 25,
    width: Annotated[int, typer.Option(help="Video width in pixels (a multiple of 16).")] = 640,
    height: Annotated[int, typer.Option(help="Video height in pixels (a multiple of 16).")] = 480,
    camera: Annotated[str, typer.Option(
        help="Video camera: wide (table and whole arm), overview or top (the scene's cameras).")] = "wide",
    speed: Annotated[float, typer.Option(help="Video playback speed (2 = twice real time).")] = 1.0,
) -> None:
    """Render a plan as the twin executed it (its actions re-simulated from its episode), with
    the same camera as ``replay --video``, to compare twin and FR3 side by side."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.replay.sources import twin_for_plan
    from franka_icem.replay.video import render_plan_video

    video_cfg = _video_config(fps, width, height, camera, speed)
    p = load_plan(plan)
    cfg, _, notes = twin_for_plan(p, twin, plan)
    result = render_plan_video(p, cfg, video, video_cfg)
    for note in notes:
        console.print(f"[dim]{escape(note)}[/]")
    dev = 1e3 * result.tcp_deviation_max
    style = "green" if dev <= 1.0 else "yellow"
    console.print(f"video: {escape(str(result.path))} ({result.frames} frames); twin TCP vs the plan's "
                  f"record: [{style}]{dev:.2f} mm[/]; task solved in the twin: {result.success}")
