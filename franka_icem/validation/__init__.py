"""Offline validation of FR3 trajectories: the safety gate before a real robot.

``validate_trajectory(traj, config, plan, obstacles) -> ValidationReport`` runs every check
family (kinematics, dynamics, self-collision, obstacles, Cartesian, plan) on the 1 kHz samples.
"""

from __future__ import annotations

from franka_icem.validation.config import CHECK_FAMILIES, ValidationConfig
from franka_icem.validation.obstacles import SceneBox, default_scene_boxes
from franka_icem.validation.report import KINDS, CheckResult, ValidationReport, Violation
from franka_icem.validation.validator import validate_file, validate_timeline, validate_trajectory

__all__ = [
    "CHECK_FAMILIES",
    "KINDS",
    "CheckResult",
    "SceneBox",
    "ValidationConfig",
    "ValidationReport",
    "Violation",
    "default_scene_boxes",
    "validate_file",
    "validate_timeline",
    "validate_trajectory",
]
