"""HandClearanceMonitor: the twin's side of the shared clearance rule, at every physics step.

The FR3 judge (validator and replay) fails a trajectory whose hand housing comes closer than
:data:`franka_icem.contact_rules.CLEARANCE` to an object it does not hold, or touches one
(:mod:`franka_icem.contact_rules`). The twin's planner used to allow it: the housing brushed a
block (stack, 5.9 N) or came within 0.6 mm of one (stack3) in plans that the twin called a success.
This monitor measures, on the executed plan only (never inside the planner's batched rollouts),
the smallest distance between the hand housing's collision geometry and every object after each
physics step, so that such a plan is no twin success. Pushing tasks are exempt, as on the FR3:
their closed hand is the pushing tool.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.contact_rules import CLEARANCE, PUSHING_TASKS
from franka_icem.twin.builder import OBJECT_PREFIX
from franka_icem.twin.hand import HAND_BODY

__all__ = ["ClearanceRecord", "HandClearanceMonitor"]

_DISTMAX = 0.05
"""[m] distances beyond this are not computed exactly (they cannot matter)."""


@dataclass(frozen=True)
class ClearanceRecord:
    """The closest the hand housing came to an object over an executed plan.

    Attributes:
        distance: [m] smallest signed distance (negative: penetration); ``inf`` when exempt or
            nothing came within 5 cm.
        step: control step (0-based) of the physics step where it happened, or -1.
        object_index: the object, or -1.
        clearance: [m] the rule's clearance.
        exempt: a pushing task (the hand may touch the objects).
    """

    distance: float
    step: int
    object_index: int
    clearance: float = CLEARANCE
    exempt: bool = False

    @property
    def passed(self) -> bool:
        """The housing kept the clearance from every object (or the task is exempt)."""
        return self.exempt or self.distance >= self.clearance

    def describe(self) -> str:
        """One line for logs and reports."""
        if self.exempt:
            return "hand clearance: not judged (pushing task)"
        if not np.isfinite(self.distance):
            return "hand clearance: no object within 5 cm of the hand housing"
        verdict = "ok" if self.passed else f"below the {self.clearance * 1e3:g} mm clearance"
        return (f"hand clearance: the hand housing came {self.distance * 1e3:.1f} mm from object"
                f"{self.object_index} at step {self.step} ({verdict})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy (``distance`` None for inf)."""
        return {"distance": float(self.distance) if np.isfinite(self.distance) else None,
                "step": self.step, "object": self.object_index, "clearance": self.clearance,
                "exempt": self.exempt, "passed": self.passed}


class HandClearanceMonitor:
    """Tracks the smallest hand-housing-to-object distance of one twin's executed steps.

    Args:
        model: the twin's model.
        task_name: the task (pushing tasks are exempt).
        n_objects: objects ``object0 .. object<n-1>`` in the model.
    """

    def __init__(self, model: mujoco.MjModel, task_name: str, n_objects: int) -> None:
        self.model = model
        self.exempt = task_name in PUSHING_TASKS
        hand = model.body(HAND_BODY).id
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        self._housing = [g for g in range(model.ngeom) if model.geom_bodyid[g] == hand and collides[g]]
        self._objects: list[tuple[int, list[int]]] = []
        for k in range(n_objects):
            body = model.body(f"{OBJECT_PREFIX}{k}").id
            self._objects.append((k, [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]))
        self._fromto = np.zeros(6)
        self.distance = float("inf")
        self.step = -1
        self.object_index = -1

    def update(self, data: mujoco.MjData, step: int, held: NDArray[np.bool_] | None = None) -> float:
        """Measure the state in ``data`` (its geometry is recomputed from ``qpos``) at control
        step ``step``, skipping the objects flagged in ``held`` (n_objects,); returns the smallest
        distance of this state [m]."""
        if self.exempt or not self._objects:
            return float("inf")
        mujoco.mj_kinematics(self.model, data)
        best, which = float("inf"), -1
        for k, geoms in self._objects:
            if held is not None and held[k]:
                continue
            for g_obj in geoms:
                for g_hand in self._housing:
                    d = mujoco.mj_geomDistance(self.model, data, g_hand, g_obj, _DISTMAX, self._fromto)
                    if d < _DISTMAX and d < best:  # at distmax it means "at least that far"
                        best, which = float(d), k
        if best < self.distance:
            self.distance, self.step, self.object_index = best, step, which
        return best

    def record(self) -> ClearanceRecord:
        """What was measured so far."""
        return ClearanceRecord(distance=self.distance, step=self.step, object_index=self.object_index,
                               exempt=self.exempt)
