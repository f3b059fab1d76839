"""``franka-icem export``: plan or trajectory -> validated csv / libfranka / ros2 / json + manifest."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from franka_icem.cli._app import app, console, err_console, handle_errors, print_error
from franka_icem.cli._validation_options import (
    CartesianMarginOption,
    MarginOption,
    PayloadMassOption,
    PlanToleranceOption,
    PositionPaddingOption,
    SkipOption,
    StartQOption,
    TorqueMarginOption,
)
from franka_icem.cli.validate import config_from_options, print_report
from franka_icem.errors import ConfigError, ValidationFailed
from franka_icem.validation.report import ValidationReport

__all__ = ["export"]


@app.command()
@handle_errors
def export(
    fmt: Annotated[str, typer.Option(
        "--format", help="Output format: csv, libfranka, ros2 or json.")] = "csv",
    plan: Annotated[Path | None, typer.Option(
        help="Plan to convert (IK, time parameterisation, validation). Default: the newest "
             "*.plan.json under trajectories/.")] = None,
    trajectory: Annotated[Path | None, typer.Option(
        help="Export this existing trajectory file (any format) instead of converting a plan; "
             "with --plan too, the trajectory is checked against that plan.")] = None,
    out: Annotated[Path | None, typer.Option(
        "-o", "--out", help="Output file (default: beside the source, named after it).")] = None,
    force: Annotated[bool, typer.Option(
        help="Write even if validation fails; the manifest marks the export as failed.")] = False,
    twin: Annotated[Path | None, typer.Option(
        help="Twin config whose table, shelf and objects are the obstacles (default: a table at z = 0)."
    )] = None,
    timing: Annotated[str, typer.Option(
        help="Arm timing when converting a plan: plan (default: the twin's own timing, slowed only "
             "where an FR3 limit requires it, so pushes and slides happen at the twin's speed) or "
             "optimal (the path alone, as fast as half the FR3 limits allow).")] = "plan",
    plan_speed: Annotated[float, typer.Option(
        help="With --timing plan: largest fraction (0, 1] of the twin's speed (0.5: half speed, e.g. "
             "for a first run on hardware; dynamic tasks then miss).")] = 1.0,
    margin: MarginOption = 0.9,
    position_padding: PositionPaddingOption = 0.02,
    torque_margin: TorqueMarginOption = None,
    cartesian_margin: CartesianMarginOption = None,
    start_q: StartQOption = None,
    payload_mass: PayloadMassOption = None,
    plan_tolerance: PlanToleranceOption = 0.01,
    skip: SkipOption = None,
) -> None:
    """Validate and export a trajectory with a manifest; refuses one that fails validation."""
    from franka_icem.export.pipeline import export_from_file, export_from_plan
    from franka_icem.timing.config import RetimeConfig
    from franka_icem.trajectory_io import FORMATS
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r} is not a format; valid: {', '.join(FORMATS)}")
    cfg = config_from_options(margin, position_padding, torque_margin, cartesian_margin, start_q,
                              payload_mass, plan_tolerance, skip)
    try:
        if trajectory is not None:
            result = export_from_file(trajectory, fmt, out, cfg, force=force, plan_path=plan, twin=twin)
        else:
            result = export_from_plan(plan, fmt, out, cfg, force=force, twin=twin,
                                      retime_config=RetimeConfig(timing=timing, plan_speed=plan_speed))
    except ValidationFailed as exc:
        if isinstance(exc.report, ValidationReport):
            print_report(exc.report)
        print_error(exc, "not exported")
        raise typer.Exit(code=1) from exc
    if not result.passed:
        print_report(result.report)
        err_console.print("[bold red]FORCED:[/] the trajectory fails validation; the manifest says so")
    for f in result.files:
        console.print(f"wrote {escape(str(f))}")
    console.print(f"wrote {escape(str(result.manifest))}")
    verdict = "[bold green]validated[/]" if result.passed else "[bold red]FAILED validation (forced)[/]"
    console.print(f"{verdict}: {result.report.num_samples} samples, {result.report.duration:.3f} s")
