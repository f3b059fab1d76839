"""The one definition of unplanned contact and clearance, shared by twin, validator and replay.

A plan, a trajectory file and an FR3 replay are judged by the same rules, so that a success in the
twin is not failed later for a contact or a clearance the twin allowed:

- **Clearance** (:data:`CLEARANCE`, 5 mm): the hand housing and the arm keep it from the table,
  the shelf and every object the hand does not hold. The validator checks it on the arm and hand
  geometry at every 1 kHz sample (``ValidationConfig.obstacle_clearance``), the IK keeps it from
  static geometry (``IKConfig.collision_margin``), and the twin checks the hand housing against
  every object at every physics step of the executed plan
  (:class:`franka_icem.twin.contact_monitor.ContactMonitor`); a plan that came closer is no twin
  success.
- **Unplanned contact**: any robot part other than the fingers touching an object, and a finger
  touching an object outside a grasp window of that object (:func:`grasp_windows`: from the end
  of the previous grasp's window to the retreat after the hand lets it go); the fingers may touch
  the objects at any time in a pushing task (:data:`PUSHING_TASKS`), where the closed hand is the
  tool. A contact counts
  once its normal force exceeds :data:`MIN_CONTACT_FORCE` or its penetration
  :data:`MIN_PENETRATION` (below both it is numerical touching). The FR3 replay judges every
  contact of every 1 ms step by these rules (``ReplayConfig``); the twin's housing check above is
  the same rule seen from the twin, whose arm is not modelled.
- **Judged at rest**: the task's success test is read after the arm has stopped and held still
  for :data:`SETTLE_TIME` (``ReplayConfig.settle_time`` on the FR3, ``TaskPlanConfig.rest_time``
  in the twin), so an object still sliding or toppling is judged where it ends.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["CLEARANCE", "MIN_CONTACT_FORCE", "MIN_PENETRATION", "PUSHING_TASKS", "SETTLE_TIME", "HandEvent",
           "grasp_windows"]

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


@dataclass(frozen=True)
class HandEvent:
    """A hand call in a plan or trajectory, for :func:`grasp_windows`.

    Attributes:
        index: where it happens (a control step of a plan, a row of a trajectory).
        closes: the call closes the hand (a grasp, or a move to a smaller width).
        opens: the call opens it.
        target: for a closing call, the object it closes on (None: none).
    """

    index: int
    closes: bool
    opens: bool
    target: int | None = None


def grasp_windows(events: Sequence[HandEvent], end: int) -> list[tuple[int, int, int]]:
    """Where the fingers may touch which object: the rule's grasp windows.

    A closing call on object k opens a window from the start of the approach to it (the hand call
    before it; the start for the first) or the end of the previous window, whichever is earlier,
    to the end of the retreat after the next opening call, i.e. the next hand call after it
    (``end`` when there is none); a closing call before any opening ends it there. So the fingers
    may touch the object they go on to grasp on their way to it, and the one they let go until
    they have retreated from it (the FR3 replay's rule, ``replay.judges.grasp_windows``, in
    rows of the trajectory).

    Args:
        events: the hand calls in order of ``index``.
        end: the index where the plan or trajectory ends.

    Returns:
        ``(object, start, stop)`` per window, ``start <= index <= stop`` inclusive.
    """
    windows: list[tuple[int, int, int]] = []
    previous_end = 0
    for i, ev in enumerate(events):
        if not ev.closes or ev.target is None:
            continue
        stop = end
        for j in range(i + 1, len(events)):
            if events[j].opens:
                stop = events[j + 1].index if j + 1 < len(events) else end
                break
            if events[j].closes:
                stop = events[j].index
                break
        approach = events[i - 1].index if i > 0 else 0
        windows.append((ev.target, min(previous_end, approach), stop))
        previous_end = stop
    return windows
