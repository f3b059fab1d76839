"""Running a validated trajectory on an FR3 through franky (``franka-icem execute``).

- :mod:`~franka_icem.execute.config`: :class:`ExecuteConfig`;
- :mod:`~franka_icem.execute.preflight`: the file must be the validated export of its manifest;
- :mod:`~franka_icem.execute.reference`: a segment as the 1 kHz reference at a speed factor;
- :mod:`~franka_icem.execute.franky_link`: the only module that talks to franky;
- :mod:`~franka_icem.execute.runner`: :func:`execute_trajectory`;
- :mod:`~franka_icem.execute.log`, :mod:`~franka_icem.execute.report`: what the run did;
- :mod:`~franka_icem.execute.sim_server`: a franky-sim FR3 on 127.0.0.1 with a twin's objects.

See docs/execution.md.
"""

from __future__ import annotations

from franka_icem.execute.config import DEFAULT_STIFFNESS, MOTION_TYPES, ExecuteConfig, MotionType
from franka_icem.execute.log import LOG_COLUMNS, ExecutionLog, SampleBlock
from franka_icem.execute.preflight import PreflightResult, StartOffset, check_trajectory_file, start_offset
from franka_icem.execute.reference import SegmentReference, segment_reference
from franka_icem.execute.report import ExecutionReport, ExecutionStatus, HandResult, SegmentResult
from franka_icem.execute.runner import execute_trajectory

__all__ = [
    "DEFAULT_STIFFNESS",
    "LOG_COLUMNS",
    "MOTION_TYPES",
    "ExecuteConfig",
    "ExecutionLog",
    "ExecutionReport",
    "ExecutionStatus",
    "HandResult",
    "MotionType",
    "PreflightResult",
    "SampleBlock",
    "SegmentReference",
    "SegmentResult",
    "StartOffset",
    "check_trajectory_file",
    "execute_trajectory",
    "segment_reference",
    "start_offset",
]
