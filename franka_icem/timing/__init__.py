"""Time parameterisation: JointPath -> JointTrajectory at 1 kHz inside the FR3 limits."""

from __future__ import annotations

from franka_icem.timing.check import LimitViolation, SampleCheck, check_samples, check_trajectory
from franka_icem.timing.config import RetimeConfig
from franka_icem.timing.jerk_filter import moving_average, path_deviation
from franka_icem.timing.retime import SegmentTiming, retime, retime_segment
from franka_icem.timing.ruckig_move import ruckig_move
from franka_icem.timing.toppra_segment import ToppraReference, toppra_reference

__all__ = [
    "LimitViolation",
    "RetimeConfig",
    "SampleCheck",
    "SegmentTiming",
    "ToppraReference",
    "check_samples",
    "check_trajectory",
    "moving_average",
    "path_deviation",
    "retime",
    "retime_segment",
    "ruckig_move",
    "toppra_reference",
]
