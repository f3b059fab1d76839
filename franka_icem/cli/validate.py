"""``franka-icem validate``: the offline safety gate for a trajectory file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors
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
from franka_icem.errors import ConfigError
from franka_icem.validation.config import CHECK_FAMILIES, ValidationConfig
from franka_icem.validation.report import ValidationReport

__all__ = ["config_from_options", "print_report", "validate"]


def _parse_q(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(x) for x in text.replace(" ", ",").split(",") if x]
    except ValueError as exc:
        raise ConfigError(f"--start-q must be 7 comma-separated numbers [rad], got {text!r}") from exc
    if len(values) != 7:
        raise ConfigError(f"--start-q must be 7 comma-separated numbers [rad], got {len(values)}")
    return values


def config_from_options(
    margin: float,
    position_padding: float,
    torque_margin: float | None,
    cartesian_margin: float | None,
    start_q: str | None,
    payload_mass: float | None,
    plan_tolerance: float,
    skip: list[str] | None,
) -> ValidationConfig:
    """Build the :class:`ValidationConfig` from command-line options."""
    import numpy as np

    skip = skip or []
    bad = [s for s in skip if s not in CHECK_FAMILIES]
    if bad:
        raise ConfigError(f"--skip {bad}: unknown check family; valid: {', '.join(CHECK_FAMILIES)}")
    q = _parse_q(start_q)
    return ValidationConfig(
        margin=margin,
        position_padding=position_padding,
        torque_margin=torque_margin,
        cartesian_margin=cartesian_margin,
        start_q=None if q is None else np.array(q),
        payload_mass=payload_mass,
        plan_tolerance=plan_tolerance,
        checks=tuple(c for c in CHECK_FAMILIES if c not in skip),
    )


def print_report(report: ValidationReport, max_rows: int = 30) -> None:
    """Print a report as rich tables: checks, the first errors, warnings counted by kind."""
    checks = Table(title=f"Validation of {report.source}")
    for col in ("check", "status", "time [s]", "detail"):
        checks.add_column(col)
    style = {"passed": "green", "failed": "bold red", "skipped": "yellow"}
    for c in report.checks:
        checks.add_row(c.name, f"[{style[c.status]}]{c.status}[/]", f"{c.seconds:.3f}", escape(c.detail))
    console.print(checks)
    if report.violations:
        shown = report.violations[:max_rows]
        more = sum(report.counts().values()) - len(shown)
        table = Table(title="Violations" + (f" (first {len(shown)}; {more} more)" if more > 0 else ""))
        for col in ("kind", "joint / link", "t [s]", "value", "bound", "rows", "detail"):
            table.add_column(col, overflow="fold")
        for v in shown:
            table.add_row(f"[red]{v.kind}[/]", escape(v.joint or ""), f"{v.time:.3f}", f"{v.value:.6g}",
                          f"{v.bound:.6g}", str(v.count), escape(v.detail))
        console.print(table)
    if report.warnings:
        kinds: dict[str, int] = {}
        for w in report.warnings:
            kinds[w.kind] = kinds.get(w.kind, 0) + 1
        for k, n in report.suppressed_warnings.items():
            kinds[k] = kinds.get(k, 0) + n
        console.print("[yellow]warnings:[/] " + ", ".join(f"{k}: {n}" for k, n in sorted(kinds.items()))
                      + " (use --json for all)")
    verdict = "[bold green]PASSED[/]" if report.passed else "[bold red]FAILED[/]"
    counts = ", ".join(f"{k}: {n}" for k, n in report.counts().items()) or "no violations"
    console.print(f"{verdict} {report.num_samples} samples, {report.duration:.3f} s; {counts}")


@app.command()
@handle_errors
def validate(
    file: Annotated[Path, typer.Argument(help="Trajectory file (csv, libfranka csv, ros2 yaml or json).")],
    fmt: Annotated[str | None, typer.Option(
        "--format", help="File format: csv, libfranka, ros2 or json (default: detect).")] = None,
    plan: Annotated[Path | None, typer.Option(help="Cartesian plan the TCP must follow.")] = None,
    twin: Annotated[Path | None, typer.Option(
        help="Twin config whose table, shelf and objects are the obstacles (default: the scene "
             "recorded in --plan, else a table at z = 0)."
    )] = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the report as JSON instead of tables.")] = False,
    report_path: Annotated[Path | None, typer.Option(
        "--report", help="Also write the JSON report to this file.")] = None,
    margin: MarginOption = 0.9,
    position_padding: PositionPaddingOption = 0.02,
    torque_margin: TorqueMarginOption = None,
    cartesian_margin: CartesianMarginOption = None,
    start_q: StartQOption = None,
    payload_mass: PayloadMassOption = None,
    plan_tolerance: PlanToleranceOption = 0.01,
    skip: SkipOption = None,
) -> None:
    """Check a trajectory file against everything the FR3 would reject; exit 0 only if it passes."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.validation.obstacles import SceneBox
    from franka_icem.validation.scene import obstacles_from_plan, obstacles_from_twin
    from franka_icem.validation.validator import validate_file

    cfg = config_from_options(margin, position_padding, torque_margin, cartesian_margin, start_q,
                              payload_mass, plan_tolerance, skip)
    if report_path is not None:
        from franka_icem.io_utils import check_output_file

        check_output_file(report_path, "report file")
    plan_obj = load_plan(plan) if plan is not None else None
    obstacles: tuple[SceneBox, ...] | None = None
    if twin is not None:
        obstacles = obstacles_from_twin(twin, plan_obj)
    else:
        obstacles = obstacles_from_plan(plan_obj) if plan_obj is not None else None
    report = validate_file(file, cfg, fmt=fmt, plan=plan_obj, obstacles=obstacles)
    if report_path is not None:
        from franka_icem.io_utils import atomic_write_text

        atomic_write_text(report_path, json.dumps(report.to_dict(), indent=1) + "\n")
    if as_json:
        typer.echo(json.dumps(report.to_dict(), indent=1))
    else:
        print_report(report)
    if not report.passed:
        raise typer.Exit(code=1)
