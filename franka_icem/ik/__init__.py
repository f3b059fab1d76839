"""Differential IK: CartesianPlan -> JointPath (mink on the FR3 MJCF, placo on the FR3 URDF)."""

from __future__ import annotations

from franka_icem.ik.base import IKBackend, IKStep, TrackingError, TrackingReport, orientation_error
from franka_icem.ik.config import IK_BACKENDS, HandActionConfig, IKConfig
from franka_icem.ik.obstacles import BoxObstacle, default_obstacles, obstacles_from_dicts
from franka_icem.ik.plan_to_path import GripperEvent, gripper_events, make_backend, plan_to_joint_path

__all__ = [
    "IK_BACKENDS",
    "BoxObstacle",
    "GripperEvent",
    "HandActionConfig",
    "IKBackend",
    "IKConfig",
    "IKStep",
    "TrackingError",
    "TrackingReport",
    "default_obstacles",
    "gripper_events",
    "make_backend",
    "obstacles_from_dicts",
    "orientation_error",
    "plan_to_joint_path",
]
