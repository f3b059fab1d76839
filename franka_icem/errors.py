"""Exception hierarchy of franka-icem.

Every error the library raises on purpose derives from :class:`FrankaIcemError`, so a caller can
catch one type. Messages name the bad value and, where there is a fixed set, the valid choices.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "ExecutionError",
    "ExecutionRefused",
    "FrankaIcemError",
    "IKError",
    "ModelError",
    "OutputFileError",
    "PlanningError",
    "RobotUnavailable",
    "TimeParameterizationError",
    "TrajectoryFormatError",
    "ValidationFailed",
]


class FrankaIcemError(Exception):
    """Root of all errors raised by franka-icem."""


class ConfigError(FrankaIcemError, ValueError):
    """A configuration value, option or file field is invalid."""


class ModelError(FrankaIcemError):
    """A robot or scene model cannot be found, parsed or compiled."""


class PlanningError(FrankaIcemError):
    """The planner cannot run (bad setup), not merely an unsuccessful plan."""


class IKError(FrankaIcemError):
    """Differential IK cannot follow the plan within tolerance or limits."""


class TimeParameterizationError(FrankaIcemError):
    """A path cannot be time-parameterised under the given limits."""


class TrajectoryFormatError(FrankaIcemError, ValueError):
    """A trajectory or plan file is malformed."""


class OutputFileError(FrankaIcemError, OSError):
    """An output file cannot be written (a directory, read-only, or the write failed)."""


class ValidationFailed(FrankaIcemError):
    """A trajectory violates limits; carries the report."""

    def __init__(self, message: str, report: object | None = None) -> None:
        super().__init__(message)
        self.report = report


class ExecutionError(FrankaIcemError):
    """Running a trajectory on a robot cannot start or went wrong before the arm moved."""


class ExecutionRefused(ExecutionError, ValueError):
    """A pre-flight check refuses the run (no valid manifest, start pose, bad option)."""


class RobotUnavailable(ExecutionError):
    """The robot client (franky) is not installed or the robot cannot be reached."""
