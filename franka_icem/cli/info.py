"""``franka-icem version`` and ``franka-icem limits``."""

from __future__ import annotations

import json

import typer
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors
from franka_icem.limits import ARM_JOINT_NAMES, FR3_LIMITS


@app.command()
def version() -> None:
    """Print the versions of franka-icem and the libraries it runs on."""
    from franka_icem.versions import software_versions

    for name, ver in software_versions().items():
        console.print(f"{name:20s} {ver}")


@app.command()
@handle_errors
def limits(
    margin: float = typer.Option(1.0, help="Safety factor in (0, 1] applied to the limits."),
    as_json: bool = typer.Option(False, "--json", help="Print the limits as JSON."),
) -> None:
    """Show the FR3 joint and Cartesian limits that every stage uses."""
    lim = FR3_LIMITS if margin == 1.0 else FR3_LIMITS.with_margin(margin)
    if as_json:
        console.print_json(json.dumps(lim.to_dict()))
        return
    table = Table(title=f"FR3 joint limits (margin {lim.margin:g})")
    for col in ("joint", "q_min", "q_max", "dq_max", "ddq_max", "dddq_max", "tau_max"):
        table.add_column(col, justify="right")
    for i, name in enumerate(ARM_JOINT_NAMES):
        table.add_row(
            name, f"{lim.q_min[i]:.4f}", f"{lim.q_max[i]:.4f}", f"{lim.dq_max[i]:.3f}",
            f"{lim.ddq_max[i]:.2f}", f"{lim.dddq_max[i]:.0f}", f"{lim.tau_max[i]:.1f}",
        )
    console.print(table)
    c = lim.cartesian
    console.print(
        f"TCP translation v/a/j: {c.translation}  rotation: {c.rotation}  elbow: {c.elbow}"
    )
