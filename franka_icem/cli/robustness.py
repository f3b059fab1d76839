"""``franka-icem robustness``: in how many plausible versions of the table does a trajectory work?"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from franka_icem.cli._app import app, console, err_console, handle_errors
from franka_icem.errors import ConfigError

if TYPE_CHECKING:
    from franka_icem.robustness import Perturbation, RobustnessReport, TrialResult

__all__ = ["robustness"]


def _print_perturbation(p: Perturbation) -> None:
    console.print(f"  table (seed {p.seed}, trial {p.trial}): height {1e3 * p.table_height:+.2f} mm, "
                  f"friction x{p.table_friction:.3f}; hand calls {1e3 * p.gripper_delay:.0f} ms late, "
                  f"arm {1e3 * p.tracking_delay:.0f} ms late")
    for i in range(p.object_offset.shape[0]):
        dx, dy = 1e3 * p.object_offset[i]
        size = ", ".join(f"{1e3 * v:+.2f}" for v in p.object_size[i])
        yaw = math.degrees(p.object_yaw[i])
        console.print(f"  object{i}: start {dx:+.2f}, {dy:+.2f} mm, yaw {yaw:+.2f} deg; "
                      f"size {size} mm; mass x{p.object_mass[i]:.3f}; friction x{p.object_friction[i]:.3f}")


def _print_report(report: RobustnessReport, manifest: Path | None) -> None:
    from franka_icem.robustness import FAILURE_KINDS

    lo, hi = report.interval
    style = "green" if report.rate >= 0.9 else ("yellow" if report.rate >= 0.5 else "red")
    console.print(f"Robustness of [bold]{escape(report.task)}[/] on the FR3: [{style}]{report.successes}/"
                  f"{report.trials} = {report.rate:.0%}[/] of the tables succeed (95 % Wilson interval "
                  f"{lo:.0%}-{hi:.0%}); seed {report.seed}, {report.workers} worker(s), "
                  f"{report.wall_time:.1f} s")
    if report.failures:
        table = Table(title="Failed trials by cause")
        for col in ("cause", "trials", "what it means"):
            table.add_column(col)
        for kind, count in report.failures.items():
            table.add_row(kind, str(count), FAILURE_KINDS[kind])
        console.print(table)
    worst: TrialResult | None = report.worst
    if worst is not None:
        errors = ", ".join(f"{1e3 * e:.1f} mm" for e in worst.object_errors)
        what = "failed: " + "; ".join(worst.reasons[:2]) if not worst.passed else "passed"
        console.print(f"worst trial {worst.trial} ({escape(what)}); distance to goal {errors} (threshold "
                      f"{1e3 * worst.success_threshold:.0f} mm). Reproduce with --seed {report.seed} "
                      f"--trial {worst.trial}")
        _print_perturbation(worst.perturbation)
    e = report.envelope
    console.print(f"[dim]envelope: objects +-{1e3 * e.object_position:g} mm, "
                  f"+-{math.degrees(e.object_yaw):.1f} deg, size +-{1e3 * e.object_size:g} mm, mass "
                  f"+-{e.mass:.0%}; friction +-{e.friction:.0%}; table height +-{1e3 * e.table_height:g} mm; "
                  f"hand calls up to {1e3 * e.gripper_delay:g} ms late, arm up to "
                  f"{1e3 * e.tracking_delay:g} ms late (the twin's \\[robustness] table)[/]")
    if manifest is not None:
        console.print(f"score recorded in {escape(str(manifest))}")


@app.command("robustness")
@handle_errors
def robustness(
    trajectory: Annotated[Path, typer.Argument(
        help="Exported trajectory file: csv, libfranka (with its sidecar), ros2 yaml or json.")],
    trials: Annotated[int, typer.Option(
        "--trials", "-n", help="Number of perturbed tables to replay on.")] = 20,
    seed: Annotated[int, typer.Option(
        help="Seed of the draws: trial T of seed S is the same table on every machine.")] = 0,
    workers: Annotated[int, typer.Option(
        "--workers", "-j", help="Worker processes (0 = one per core).")] = 0,
    trial: Annotated[int | None, typer.Option(
        help="Replay only this trial of --seed in detail (the full replay report); e.g. the worst "
             "trial a run named.")] = None,
    plan: Annotated[Path | None, typer.Option(
        help="The plan the trajectory was made from (default: named by the export manifest, or "
             "NAME.plan.json next to it).")] = None,
    twin: Annotated[Path | None, typer.Option(
        help="Twin config whose [robustness] table is the envelope (default: the plan's twin file).")] = None,
    fmt: Annotated[str | None, typer.Option(
        "--format",
        help="Format of the trajectory file: csv, libfranka, ros2 or json (default: detected).")] = None,
    min_score: Annotated[float | None, typer.Option(
        help="Exit with code 1 when the score (success rate) is below this, in [0, 1].")] = None,
    record: Annotated[bool, typer.Option(
        "--record/--no-record",
        help="Write the score into the export manifest beside the file (when it lists this file).")] = True,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the report (every trial) as JSON, only that.")] = False,
    report_out: Annotated[Path | None, typer.Option(
        "--report", help="Also write the report (every trial) as JSON to this file.")] = None,
    video: Annotated[Path | None, typer.Option(
        help="With --trial: render that trial's replay into this MP4 file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Replay a trajectory open loop, as the robot runs it, on N FR3 tables drawn from the twin's
    robustness envelope (object pose, size, mass and friction, table height, hand-call and
    tracking delays) and report in how many the task still succeeds, the failures by cause and
    the worst trial with the seed that reproduces it.

    Exit code 0 (1 with --min-score when the score is below it, or with --trial when that trial
    fails); 2 on bad input. See docs/replay.md, "Robustness".
    """
    if min_score is not None and not 0.0 <= min_score <= 1.0:
        raise ConfigError(f"--min-score {min_score!r}: expected a success rate in [0, 1]")
    if trial is not None:
        _one_trial(trajectory, plan, twin, fmt, seed, trial, video, as_json, report_out)
        return
    if video is not None:
        raise ConfigError("--video renders one trial: give --trial T as well")
    from franka_icem.export.manifest import record_in_manifest
    from franka_icem.io_utils import check_output_file
    from franka_icem.robustness import score_file

    if report_out is not None:
        check_output_file(report_out, "--report file")
    columns = (TextColumn("trials"), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f}"),
               TextColumn("passed {task.fields[ok]}"), TimeElapsedColumn(), TextColumn("ETA"),
               TimeRemainingColumn())
    with Progress(*columns, console=err_console if as_json else console, disable=quiet,
                  transient=as_json) as bar:
        job = bar.add_task("trials", total=trials, ok="0/0")
        passed = [0]

        def on_trial(done: int, total: int, result: TrialResult) -> None:
            passed[0] += result.passed
            bar.update(job, completed=done, ok=f"{passed[0]}/{done}")

        report = score_file(trajectory, plan=plan, twin=twin, fmt=fmt, trials=trials, seed=seed,
                            workers=workers, progress=on_trial)
    manifest = record_in_manifest(trajectory, "robustness", report.summary()) if record else None
    data = report.to_dict()
    data["manifest"] = None if manifest is None else str(manifest)
    if report_out is not None:
        from franka_icem.io_utils import atomic_write_text

        atomic_write_text(report_out, json.dumps(data, indent=1) + "\n", "--report file")
    if as_json:
        typer.echo(json.dumps(data, indent=1))
    else:
        _print_report(report, manifest)
    if min_score is not None and report.rate < min_score:
        if not as_json:
            console.print(f"[red]score {report.rate:.0%} is below --min-score {min_score:.0%}[/]")
        raise typer.Exit(code=1)


def _one_trial(trajectory: Path, plan: Path | None, twin: Path | None, fmt: str | None, seed: int,
               trial: int, video: Path | None, as_json: bool, report_out: Path | None) -> None:
    """``--trial T``: the full replay report of one trial's table."""
    from franka_icem.cli.replay import _print_report as print_replay
    from franka_icem.replay.sources import load_replay_inputs
    from franka_icem.robustness import failure_kinds, replay_trial

    if trial < 0 or seed < 0:
        raise ConfigError(f"--trial {trial} / --seed {seed}: both must be integers >= 0")
    inputs = load_replay_inputs(trajectory, plan, twin, fmt)
    report, scene, p = replay_trial(inputs.trajectory, inputs.plan, inputs.twin, seed, trial)
    data = {**report.to_dict(), "perturbation": p.to_dict(), "failure_kinds": list(failure_kinds(report))}
    if video is not None:
        from franka_icem.replay.video import VideoConfig, render_replay_video

        data["video"] = str(render_replay_video(report, scene, video, VideoConfig()))
    if report_out is not None:
        from franka_icem.io_utils import atomic_write_text

        atomic_write_text(report_out, json.dumps(data, indent=1) + "\n", "--report file")
    if as_json:
        typer.echo(json.dumps(data, indent=1))
    else:
        print_replay(report)
        _print_perturbation(p)
        if data["failure_kinds"]:
            console.print(f"  failure kinds: {', '.join(data['failure_kinds'])}")
        if video is not None:
            console.print(f"video: {escape(str(data['video']))}")
    if not report.passed:
        raise typer.Exit(code=1)
