"""ContactMonitor: the twin's side of the shared contact and clearance rules, at every physics step.

The FR3 judge (validator and replay) fails a trajectory whose hand housing comes closer than
:data:`franka_icem.contact_rules.CLEARANCE` to an object it does not hold, or touches one
(:mod:`franka_icem.contact_rules`). The twin's planner used to allow it: the housing brushed a
block (stack, 5.9 N) or came within 0.6 mm of one (stack3) in plans that the twin called a success.
The FR3 replay also fails a finger touching an object outside a grasp of it (a block pushed to its
goal by a finger in pick_and_place, 14 N). This monitor measures, on the executed plan only (never
inside the planner's batched rollouts), after each physics step

- the smallest distance between the hand housing's collision geometry and every object the hand
  does not hold, and
- every finger contact (above the rule's force or penetration threshold) with an object, judged
  at the end against the plan's grasp windows (:func:`franka_icem.contact_rules.grasp_windows`,
  the rule the FR3 replay applies),

so that such a plan is no twin success. Pushing tasks are exempt, as on the FR3: their closed hand
is the pushing tool.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.contact_rules import CLEARANCE, MIN_CONTACT_FORCE, MIN_PENETRATION, PUSHING_TASKS
from franka_icem.twin.builder import OBJECT_PREFIX
from franka_icem.twin.hand import HAND_BODY

__all__ = ["ContactMonitor", "ContactRecord"]

_DISTMAX = 0.05
"""[m] distances beyond this are not computed exactly (they cannot matter)."""


@dataclass(frozen=True)
class ContactRecord:
    """What the rules found over an executed plan.

    Attributes:
        distance: [m] smallest signed hand-housing-to-object distance (negative: penetration);
            ``inf`` when exempt or nothing came within 5 cm.
        step: control step (0-based) where it happened, or -1.
        object_index: the object, or -1.
        finger_contacts: physics steps with a finger on an object outside its grasp windows.
        finger_step: control step of the first of them, or -1.
        finger_object: its object, or -1.
        finger_force: [N] its largest normal force.
        clearance: [m] the rule's clearance.
        exempt: a pushing task (the hand may touch the objects).
    """

    distance: float
    step: int
    object_index: int
    finger_contacts: int = 0
    finger_step: int = -1
    finger_object: int = -1
    finger_force: float = 0.0
    clearance: float = CLEARANCE
    exempt: bool = False

    @property
    def passed(self) -> bool:
        """The housing kept the clearance and no finger touched an object outside a grasp (or
        the task is exempt)."""
        return self.exempt or (self.distance >= self.clearance and self.finger_contacts == 0)

    def describe(self) -> str:
        """One line for logs and reports."""
        if self.exempt:
            return "contact rules: not judged (pushing task)"
        parts = []
        if not np.isfinite(self.distance):
            parts.append("no object within 5 cm of the hand housing")
        else:
            verdict = ("ok" if self.distance >= self.clearance
                       else f"below the {self.clearance * 1e3:g} mm clearance")
            parts.append(f"the hand housing came {self.distance * 1e3:.1f} mm from object{self.object_index} "
                         f"at step {self.step} ({verdict})")
        if self.finger_contacts:
            parts.append(f"a finger touched object{self.finger_object} outside a grasp at step "
                         f"{self.finger_step} ({self.finger_force:.1f} N, {self.finger_contacts} "
                         "physics steps)")
        return "contact rules: " + "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy (``distance`` None for inf)."""
        return {"distance": float(self.distance) if np.isfinite(self.distance) else None,
                "step": self.step, "object": self.object_index,
                "finger_contacts": self.finger_contacts, "finger_step": self.finger_step,
                "finger_object": self.finger_object, "finger_force": self.finger_force,
                "clearance": self.clearance, "exempt": self.exempt, "passed": self.passed}


class ContactMonitor:
    """Applies the contact and clearance rules to one twin's executed steps.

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
        fingers = {model.body(f"fr3_{side}finger").id for side in ("left", "right")}
        self._finger = np.array([model.geom_bodyid[g] in fingers for g in range(model.ngeom)])
        self._geom_object = np.full(model.ngeom, -1)
        for k, geoms in self._objects:
            self._geom_object[geoms] = k
        self._fromto = np.zeros(6)
        self._force = np.zeros(6)
        self.distance = float("inf")
        self.step = -1
        self.object_index = -1
        self.finger_touches: list[tuple[int, int, float]] = []
        """(control step, object, largest normal force [N]) of every physics step with a finger
        on an object."""

    def update(self, data: mujoco.MjData, step: int, held: NDArray[np.bool_] | None = None) -> float:
        """Measure the state in ``data`` (its geometry is recomputed from ``qpos``; its contacts
        are those of the last physics step) at control step ``step``.

        Args:
            data: the twin's data after a physics step.
            step: the control step, for the record.
            held: (n_objects,) objects the closed hand holds: the housing clearance skips them.

        Returns:
            The smallest housing distance of this state [m].
        """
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
        self._finger_contacts(data, step)
        return best

    def _finger_contacts(self, data: mujoco.MjData, step: int) -> None:
        """Record this physics step's finger-object contacts above the rule's thresholds."""
        touched: dict[int, float] = {}
        for i in range(data.ncon):
            con = data.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            if self._finger[g1] and self._geom_object[g2] >= 0:
                k = int(self._geom_object[g2])
            elif self._finger[g2] and self._geom_object[g1] >= 0:
                k = int(self._geom_object[g1])
            else:
                continue
            mujoco.mj_contactForce(self.model, data, i, self._force)
            force = abs(float(self._force[0]))
            if force > MIN_CONTACT_FORCE or -float(con.dist) > MIN_PENETRATION:
                touched[k] = max(touched.get(k, 0.0), force)
        for k, force in touched.items():
            self.finger_touches.append((step, k, force))

    def snapshot(self) -> tuple[float, int, int, int]:
        """What :meth:`restore` needs to undo the updates made after this call."""
        return (self.distance, self.step, self.object_index, len(self.finger_touches))

    def restore(self, snapshot: tuple[float, int, int, int]) -> None:
        """Forget every update made since ``snapshot`` was taken."""
        self.distance, self.step, self.object_index, n = snapshot
        del self.finger_touches[n:]

    def record(self, windows: Sequence[tuple[int, int, int]] | None = None) -> ContactRecord:
        """What was measured so far, judged with the plan's grasp windows.

        Args:
            windows: ``(object, first step, last step)`` where the fingers may touch that object
                (:func:`franka_icem.contact_rules.grasp_windows`); None: nowhere.
        """
        windows = list(windows or ())
        outside = [(s, k, f) for s, k, f in self.finger_touches
                   if not any(k == w_obj and lo <= s <= hi for w_obj, lo, hi in windows)]
        first = outside[0] if outside else (-1, -1, 0.0)
        return ContactRecord(distance=self.distance, step=self.step, object_index=self.object_index,
                             finger_contacts=len(outside), finger_step=first[0], finger_object=first[1],
                             finger_force=max((f for _, _, f in outside), default=0.0), exempt=self.exempt)
