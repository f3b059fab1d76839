"""Time parameterisation: JointPath -> JointTrajectory at 1 kHz inside the FR3 limits (at the plan's
own timing wherever the limits allow)."""

from __future__ import annotations

from franka_icem.timing.check import LimitViolation, SampleCheck, check_samples, check_trajectory
from franka_icem.timing.config import RetimeConfig
from franka_icem.timing.jerk_filter import moving_average, path_deviation
from franka_icem.timing.retime import SegmentTiming, plan_waypoints, retime, retime_segment, timing_summary
from franka_icem.timing.ruckig_move import ruckig_move
from franka_icem.timing.toppra_segment import ToppraReference, plan_timed_reference, toppra_reference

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
    "plan_timed_reference",
    "plan_waypoints",
    "retime",
    "retime_segment",
    "ruckig_move",
    "timing_summary",
    "toppra_reference",
]
