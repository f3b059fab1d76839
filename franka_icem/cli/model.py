"""``franka-icem model generate`` and ``franka-icem model check``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors

model_app = typer.Typer(
    help="Generate and check the FR3 + Franka Hand model files (robots/fr3).",
    no_args_is_help=True,
)
app.add_typer(model_app, name="model")


@model_app.command("generate")
@handle_errors
def generate(
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="Directory to write into (default: robots/fr3)."),
    ] = None,
) -> None:
    """Regenerate fr3.xml, hand.xml, scene.xml, fr3.urdf and fr3.srdf from the description."""
    from franka_icem.paths import fr3_dir
    from franka_icem.robot import generate_model_files

    out = output if output is not None else fr3_dir()
    for path in generate_model_files(out):
        console.print(f"wrote {escape(str(path))}")


@model_app.command("check")
@handle_errors
def check(
    directory: Annotated[
        Path | None,
        typer.Option("--dir", "-d", help="Model directory to check (default: robots/fr3)."),
    ] = None,
    configurations: int = typer.Option(
        300, help="Random configurations for the MuJoCo-vs-pinocchio FK comparison."
    ),
    seed: int = typer.Option(0, help="Seed of the random configurations."),
) -> None:
    """Compile and simulate every scene, compare MuJoCo with pinocchio; exit 1 on any failure."""
    from franka_icem.robot.check import ModelCheckConfig, check_model_files

    report = check_model_files(directory, ModelCheckConfig(n_configurations=configurations, seed=seed))
    table = Table(title=f"FR3 model check: {report.model_dir}")
    table.add_column("check")
    table.add_column("result")
    table.add_column("detail")
    for r in report.results:
        table.add_row(r.name, "[green]ok[/]" if r.passed else "[bold red]FAILED[/]", r.detail)
    console.print(table)
    if not report.passed:
        console.print(f"[bold red]{len(report.failures)} check(s) failed[/]")
        raise typer.Exit(code=1)
    console.print("[green]all checks passed[/]")
