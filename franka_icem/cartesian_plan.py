"""CartesianPlan: what the planner executed in the twin, in the FR3 base frame.

A plan is the planner's output and the IK's input. It is stored as JSON (``*.plan.json``), small
enough to read and diff (1000 steps are about 100 kB).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, TrajectoryFormatError

__all__ = ["PLAN_FORMAT", "CartesianPlan", "check_same_plan", "load_plan", "save_plan"]

PLAN_FORMAT = "franka-icem/cartesian-plan/1"

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CartesianPlan:
    """A TCP path with gripper commands at the control rate.

    Attributes:
        tcp: (T + 1, 3) [m] TCP position in the FR3 base frame at the start and after each of the
            T control steps (what the twin's gripper reached, not the commanded target).
        gripper: (T,) [-] gripper command of each step in [-1, 1]; > 0 opens, <= 0 closes
            (Fetch convention). Planned in a twin with the blocking hand, it is the command the
            twin applied (+1 or -1), which differs from ``actions[:, 3]`` where a command was
            issued while the hand was busy and never reached it.
        gripper_width: (T + 1,) [m] finger opening measured in the twin, same instants as ``tcp``.
        actions: (T, 4) [-] the raw actions in [-1, 1]^4 (xyz motion, gripper).
        dt: control period [s] (0.04 s at 25 Hz).
        task: task name.
        success: whether the task's success test held at the end.
        metadata: everything else (seed, planner config, twin file and hash, wall time, versions).
        objects: (T + 1, n, 7) [m, -] pose of each of the twin's n objects at the same instants
            as ``tcp``: position and unit quaternion (w, x, y, z); None when the plan does not
            carry them (plans from other sources, or written before they were recorded). The
            validator places objects where the twin had them instead of guessing.
    """

    tcp: Array
    gripper: Array
    gripper_width: Array
    actions: Array
    dt: float
    task: str
    success: bool
    metadata: dict[str, Any] = field(default_factory=dict)
    objects: Array | None = None

    def __post_init__(self) -> None:
        tcp = np.asarray(self.tcp, dtype=np.float64)
        gripper = np.asarray(self.gripper, dtype=np.float64)
        width = np.asarray(self.gripper_width, dtype=np.float64)
        actions = np.asarray(self.actions, dtype=np.float64)
        if tcp.ndim != 2 or tcp.shape[1] != 3 or tcp.shape[0] < 1:
            raise TrajectoryFormatError(f"tcp must have shape (T+1, 3), got {tcp.shape}")
        n = tcp.shape[0] - 1
        if gripper.shape != (n,):
            raise TrajectoryFormatError(f"gripper must have shape ({n},), got {gripper.shape}")
        if width.shape != (n + 1,):
            raise TrajectoryFormatError(
                f"gripper_width must have shape ({n + 1},), got {width.shape}"
            )
        if actions.shape != (n, 4):
            raise TrajectoryFormatError(f"actions must have shape ({n}, 4), got {actions.shape}")
        for name, arr in (("tcp", tcp), ("gripper", gripper), ("gripper_width", width),
                          ("actions", actions)):
            if not np.all(np.isfinite(arr)):
                raise TrajectoryFormatError(f"{name} contains NaN or inf")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise TrajectoryFormatError(f"dt must be a positive number of seconds, got {self.dt!r}")
        for name, arr in (("tcp", tcp), ("gripper", gripper), ("gripper_width", width),
                          ("actions", actions)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.objects is not None:
            objects = np.asarray(self.objects, dtype=np.float64)
            if objects.ndim != 3 or objects.shape[0] != n + 1 or objects.shape[2] != 7:
                raise TrajectoryFormatError(
                    f"objects must have shape ({n + 1}, n_objects, 7), got {objects.shape}"
                )
            if not np.all(np.isfinite(objects)):
                raise TrajectoryFormatError("objects contains NaN or inf")
            objects.setflags(write=False)
            object.__setattr__(self, "objects", objects)

    @property
    def num_steps(self) -> int:
        """Number of control steps T."""
        return int(self.gripper.shape[0])

    @property
    def duration(self) -> float:
        """T * dt [s]."""
        return self.num_steps * self.dt

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the on-disk format)."""
        out: dict[str, Any] = {
            "format": PLAN_FORMAT,
            "task": self.task,
            "success": bool(self.success),
            "dt": float(self.dt),
            "frame": "fr3_base",
            "tcp": self.tcp.tolist(),
            "gripper": self.gripper.tolist(),
            "gripper_width": self.gripper_width.tolist(),
            "actions": self.actions.tolist(),
            "metadata": self.metadata,
        }
        if self.objects is not None:  # absent, not null, so older plans keep their hash
            out["objects"] = self.objects.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CartesianPlan:
        """Inverse of :meth:`to_dict`.

        Raises:
            TrajectoryFormatError: on a missing field or an unknown format tag.
        """
        if data.get("format") != PLAN_FORMAT:
            raise TrajectoryFormatError(
                f"not a franka-icem plan: format is {data.get('format')!r}, "
                f"expected {PLAN_FORMAT!r}"
            )
        try:
            return cls(
                tcp=np.asarray(data["tcp"], dtype=np.float64),
                gripper=np.asarray(data["gripper"], dtype=np.float64),
                gripper_width=np.asarray(data["gripper_width"], dtype=np.float64),
                actions=np.asarray(data["actions"], dtype=np.float64).reshape(-1, 4),
                dt=float(data["dt"]),
                task=str(data["task"]),
                success=bool(data["success"]),
                metadata=dict(data.get("metadata", {})),
                objects=(None if data.get("objects") is None
                         else np.asarray(data["objects"], dtype=np.float64)),
            )
        except KeyError as exc:
            raise TrajectoryFormatError(f"plan file is missing the field {exc.args[0]!r}") from exc

    def sha256(self) -> str:
        """Hash of the canonical JSON text of this plan."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def check_same_plan(recorded: object, plan: CartesianPlan, plan_name: str = "the plan") -> None:
    """Refuse a plan that is not the one a trajectory records it was made from.

    Args:
        recorded: the trajectory's ``metadata["plan_sha256"]`` (anything but a string, e.g. a
            file from elsewhere that records none, is not checked).
        plan: the plan given with it.
        plan_name: how to name the plan in the message (e.g. its path).

    Raises:
        ConfigError: when the hashes differ.
    """
    if isinstance(recorded, str) and recorded != plan.sha256():
        raise ConfigError(
            f"the trajectory was made from another plan than {plan_name} (it records plan_sha256 "
            f"{recorded[:12]}..., {plan_name} has {plan.sha256()[:12]}...); give the plan it was "
            "made from"
        )


def save_plan(plan: CartesianPlan, path: str | Path) -> Path:
    """Write ``plan`` as JSON atomically (a temporary file renamed into place).

    Returns:
        The path written.
    """
    from franka_icem.io_utils import atomic_write_text

    path = Path(path)
    atomic_write_text(path, json.dumps(plan.to_dict(), indent=1))
    return path


def load_plan(path: str | Path) -> CartesianPlan:
    """Read a plan written by :func:`save_plan`.

    Raises:
        TrajectoryFormatError: if the file is missing, a directory, not UTF-8 JSON, or not a
            plan.
    """
    from franka_icem.io_utils import load_json_input

    path = Path(path)
    data = load_json_input(path, "plan file")
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"plan file {str(path)!r} does not hold a JSON object")
    return CartesianPlan.from_dict(data)
