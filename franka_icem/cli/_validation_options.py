"""Validation options shared by ``franka-icem validate`` and ``franka-icem export``."""

from __future__ import annotations

from typing import Annotated

import typer

from franka_icem.validation.config import CHECK_FAMILIES

__all__ = [
    "CartesianMarginOption",
    "MarginOption",
    "PayloadMassOption",
    "PlanToleranceOption",
    "PositionPaddingOption",
    "SkipOption",
    "StartQOption",
    "TorqueMarginOption",
]

MarginOption = Annotated[float, typer.Option(
    help="Safety factor in (0, 1] on joint velocity, acceleration and jerk limits.")]
PositionPaddingOption = Annotated[float, typer.Option(
    help="Inward shift of the joint position limits [rad].")]
TorqueMarginOption = Annotated[float | None, typer.Option(
    help="Safety factor on torque limits (default: --margin).")]
CartesianMarginOption = Annotated[float | None, typer.Option(
    help="Safety factor on TCP and elbow limits (default: --margin).")]
StartQOption = Annotated[str | None, typer.Option(
    help="The robot's current configuration: 7 comma-separated values [rad].")]
PayloadMassOption = Annotated[float | None, typer.Option(
    help="Mass of a grasped object [kg] (default: the heaviest scene object, else 0.5).")]
PlanToleranceOption = Annotated[float, typer.Option(
    help="Largest distance of the TCP from the plan's path [m].")]
SkipOption = Annotated[list[str] | None, typer.Option(
    help=f"Check family to skip (repeatable): {', '.join(CHECK_FAMILIES)}.")]
