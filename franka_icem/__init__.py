"""franka-icem: iCEM / iCEM+TL planning in a MuJoCo digital twin, turned into validated 1 kHz
Franka Research 3 trajectories.

Pipeline: twin scene + task -> planner -> CartesianPlan -> IK -> JointPath -> time
parameterisation -> JointTrajectory -> validation -> export / replay. See docs/architecture.md.
"""

from __future__ import annotations

from franka_icem.cartesian_plan import CartesianPlan, load_plan, save_plan
from franka_icem.errors import FrankaIcemError
from franka_icem.gripper import GripperAction
from franka_icem.joint_path import JointPath, PathSegment
from franka_icem.joint_trajectory import JointTrajectory, TrajectorySegment
from franka_icem.limits import FR3_LIMITS, FR3Limits

__version__ = "0.1.0.dev0"

__all__ = [
    "FR3_LIMITS",
    "CartesianPlan",
    "FR3Limits",
    "FrankaIcemError",
    "GripperAction",
    "JointPath",
    "JointTrajectory",
    "PathSegment",
    "TrajectorySegment",
    "__version__",
    "load_plan",
    "save_plan",
]
