"""The one definition of unplanned contact and clearance, shared by twin, validator and replay.

A plan, a trajectory file and an FR3 replay are judged by the same rules, so that a success in the
twin is not failed later for a contact or a clearance the twin allowed:

- **Clearance** (:data:`CLEARANCE`, 5 mm): the hand housing and the arm keep it from the table,
  the shelf and every object the hand does not hold. The validator checks it on the arm and hand
  geometry at every 1 kHz sample (``ValidationConfig.obstacle_clearance``), the IK keeps it from
  static geometry (``IKConfig.collision_margin``), and the twin checks the hand housing against
  every object at every physics step of the executed plan
  (:class:`franka_icem.twin.clearance.HandClearanceMonitor`); a plan that came closer is no twin
  success.
- **Unplanned contact**: any robot part other than the fingers touching an object, and a finger
  touching an object outside a grasp of that object; the fingers may touch the objects at any time
  in a pushing task (:data:`PUSHING_TASKS`), where the closed hand is the tool. A contact counts
  once its normal force exceeds :data:`MIN_CONTACT_FORCE` or its penetration
  :data:`MIN_PENETRATION` (below both it is numerical touching). The FR3 replay judges every
  contact of every 1 ms step by these rules (``ReplayConfig``); the twin's housing check above is
  the same rule seen from the twin, whose arm is not modelled.
- **Judged at rest**: the task's success test is read after the arm has stopped and held still
  for :data:`SETTLE_TIME` (``ReplayConfig.settle_time`` on the FR3, ``TaskPlanConfig.rest_time``
  in the twin), so an object still sliding or toppling is judged where it ends.
"""

from __future__ import annotations

__all__ = ["CLEARANCE", "MIN_CONTACT_FORCE", "MIN_PENETRATION", "PUSHING_TASKS", "SETTLE_TIME"]

CLEARANCE = 0.005
"""[m] distance the hand housing and the arm keep from static geometry and free objects."""

PUSHING_TASKS: tuple[str, ...] = ("push", "slide")
"""Tasks whose hand may touch the task's objects at any time (it pushes them)."""

MIN_CONTACT_FORCE = 0.05
"""[N] contacts with a smaller normal force and a penetration below :data:`MIN_PENETRATION` are
numerical touching, not contact."""

MIN_PENETRATION = 5e-5
"""[m] see :data:`MIN_CONTACT_FORCE`."""

SETTLE_TIME = 0.5
"""[s] how long the arm holds still after a trajectory (or plan) before the success test."""
