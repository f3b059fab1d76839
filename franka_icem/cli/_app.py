"""The typer application object and the shared error handling."""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from typing import Any, TypeVar

import typer
from rich.console import Console

from franka_icem.errors import FrankaIcemError

__all__ = ["app", "console", "err_console", "handle_errors", "main"]

app = typer.Typer(
    name="franka-icem",
    help=(
        "Plan manipulation tasks with iCEM / iCEM+TL in a MuJoCo digital twin and turn the "
        "plans into validated 1 kHz Franka Research 3 trajectories."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts carry units in brackets ("[m]"), not rich markup
)
console = Console()
err_console = Console(stderr=True)

F = TypeVar("F", bound=Callable[..., Any])


def handle_errors(func: F) -> F:
    """Turn a :class:`FrankaIcemError` into a one-line message and exit code 2."""

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except FrankaIcemError as exc:
            err_console.print(f"[bold red]error:[/] {exc}")
            raise typer.Exit(code=2) from exc

    return wrapper  # type: ignore[return-value]


def main() -> None:
    """Entry point for ``python -m franka_icem``."""
    app(prog_name="franka-icem")
    sys.exit(0)
