"""The typer application object and the shared error handling.

Errors go to stderr as one line of plain text (:func:`print_error`): no rich markup, so brackets
in paths and units (``[rad]``) print as they are, and no wrapping, so logs and pipes get the whole
message on one line.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from typing import Any, TypeVar

import typer
from rich.console import Console

from franka_icem.errors import FrankaIcemError

__all__ = ["app", "console", "err_console", "handle_errors", "main", "one_line", "print_error"]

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
console = Console(soft_wrap=True)
"""Standard output (tables, progress); plain text lines are not wrapped (``soft_wrap``)."""
err_console = Console(stderr=True, soft_wrap=True)

F = TypeVar("F", bound=Callable[..., Any])


def one_line(text: object) -> str:
    """``text`` as a single line: its lines joined with spaces, surrounding blanks removed."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def print_error(message: object, prefix: str = "error") -> None:
    """Print ``PREFIX: MESSAGE`` to stderr as one plain line (no markup, no wrapping)."""
    print(f"{prefix}: {one_line(message)}", file=sys.stderr, flush=True)


def _os_error_message(exc: OSError) -> str:
    what = exc.strerror or str(exc) or type(exc).__name__
    if exc.filename is not None:
        return f"cannot access {str(exc.filename)!r}: {what}"
    return what


def handle_errors(func: F) -> F:
    """Turn a :class:`FrankaIcemError` (and an ``OSError`` the library did not turn into one,
    e.g. a file that vanished while it was read) into a one-line message and exit code 2."""

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except FrankaIcemError as exc:
            print_error(exc)
            raise typer.Exit(code=2) from exc
        except OSError as exc:
            print_error(_os_error_message(exc))
            raise typer.Exit(code=2) from exc

    return wrapper  # type: ignore[return-value]


def main() -> None:
    """Entry point for ``python -m franka_icem``."""
    app(prog_name="franka-icem")
    sys.exit(0)
