"""Does the TCP follow the Cartesian plan? Path distance both ways and the gripper events.

The trajectory is time-parameterised anew, so the check is geometric:

- every trajectory sample between the first one within ``plan_tolerance`` of the plan's first
  point and the last one within it of the plan's last point (the moves from and to the robot's
  rest configuration are excluded) lies within ``plan_tolerance`` of the plan's TCP polyline
  (``plan_deviation``);
- every plan point lies within ``plan_tolerance`` of some trajectory sample (``plan_point_missed``);
- the gripper actions match the plan's gripper command changes in number, kind and place
  (``plan_gripper_mismatch``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.gripper import HAND_MAX_WIDTH, GripperAction
from franka_icem.validation.context import CheckContext
from franka_icem.validation.report import Violation, exceedances

__all__ = ["check_plan", "distance_to_polyline", "plan_gripper_events"]

Array = NDArray[np.float64]
_CHUNK = 1024


def distance_to_polyline(points: Array, polyline: Array) -> Array:
    """(N,) [m] distance of each point (N, 3) to a polyline (M, 3) (M >= 1)."""
    if polyline.shape[0] == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    a = polyline[:-1]
    ab = polyline[1:] - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    out = np.empty(points.shape[0])
    for s in range(0, points.shape[0], _CHUNK):
        p = points[s : s + _CHUNK]
        ap = p[:, None, :] - a[None, :, :]
        t = np.clip(np.einsum("nmj,mj->nm", ap, ab) / denom, 0.0, 1.0)
        d = ap - t[..., None] * ab[None]
        out[s : s + _CHUNK] = np.sqrt(np.min(np.einsum("nmj,nmj->nm", d, d), axis=1))
    return out


def _nearest(points: Array, samples: Array) -> tuple[Array, NDArray[np.int64]]:
    dist = np.empty(points.shape[0])
    idx = np.empty(points.shape[0], dtype=np.int64)
    for s in range(0, points.shape[0], _CHUNK):
        d2 = np.sum((points[s : s + _CHUNK, None, :] - samples[None]) ** 2, axis=2)
        idx[s : s + _CHUNK] = np.argmin(d2, axis=1)
        dist[s : s + _CHUNK] = np.sqrt(d2[np.arange(d2.shape[0]), idx[s : s + _CHUNK]])
    return dist, idx


def plan_gripper_events(plan: CartesianPlan, min_hold: int = 3) -> tuple[bool, list[tuple[int, bool]]]:
    """The plan's gripper state changes.

    The hand starts closed when the twin's finger opening is below half the stroke. A command
    (> 0 open, <= 0 close) that differs from the current state and then holds for ``min_hold``
    steps within the plan changes it at that step; shorter flickers (and changes in the last
    steps) move nothing in the twin and are not hand calls.

    Returns:
        (initially closed, [(step, closed after the change), ...]).
    """
    closed = bool(plan.gripper_width[0] < 0.5 * HAND_MAX_WIDTH)
    initial = closed
    commands = (plan.gripper <= 0.0).tolist()
    events = []
    for k, command in enumerate(commands):
        if (command != closed and k + min_hold <= len(commands)
                and all(c == command for c in commands[k : k + min_hold])):
            closed = command
            events.append((k, closed))
    return initial, events


def _closes(action: GripperAction) -> bool:
    """Whether the hand is closed after an action (a grasp, or a move to under half the stroke)."""
    return action.kind == "grasp" or action.width < 0.5 * HAND_MAX_WIDTH


def check_plan(ctx: CheckContext, plan: CartesianPlan) -> list[Violation]:
    """Path deviation, missed plan points and gripper event mismatches."""
    tl = ctx.tl
    tol = ctx.cfg.plan_tolerance
    pos, _ = ctx.tcp
    times = tl.nominal_time()
    rows = np.arange(tl.num_rows)
    out: list[Violation] = []
    near_start = np.flatnonzero(np.linalg.norm(pos - plan.tcp[0], axis=1) <= tol)
    near_end = np.flatnonzero(np.linalg.norm(pos - plan.tcp[-1], axis=1) <= tol)
    if near_start.size == 0 or near_end.size == 0:
        which = "first" if near_start.size == 0 else "last"
        point = plan.tcp[0] if near_start.size == 0 else plan.tcp[-1]
        d = float(np.min(np.linalg.norm(pos - point, axis=1)))
        out.append(Violation(kind="plan_point_missed", joint=None, time=float(times[0]), value=d,
                             bound=tol, detail=f"the trajectory never reaches the plan's {which} point"))
        return out
    a, b = int(near_start[0]), int(near_end[-1])
    if b > a:
        dev = distance_to_polyline(pos[a : b + 1], plan.tcp)
        out.extend(exceedances("plan_deviation", dev[:, None], None, tol, times[a : b + 1], rows[a : b + 1],
                               ("tcp",), unit="m", detail="distance from the plan's TCP path"))
    dist, idx = _nearest(plan.tcp, pos)
    for k in np.flatnonzero(dist > tol).tolist():
        out.append(Violation(kind="plan_point_missed", joint=None, time=float(times[idx[k]]),
                             value=float(dist[k]), bound=tol, sample=int(idx[k]),
                             detail=f"plan step {k} at {np.round(plan.tcp[k], 4).tolist()} m"))
    initial, events = plan_gripper_events(plan, ctx.cfg.plan_gripper_min_hold)
    acts = list(zip(tl.action_rows, tl.gripper_actions, strict=True))
    if len(acts) == len(events) + 1 and acts:
        # the IK puts the hand in the plan's initial state after the move to the first pose
        (first, _), act = acts[0]
        at_start = float(np.linalg.norm(pos[max(first - 1, 0)] - plan.tcp[0])) <= tol
        if at_start and _closes(act) == initial:
            acts = acts[1:]
    plan_states = ["close" if c else "open" for _, c in events]
    traj_states = ["close" if _closes(a) else "open" for _, a in acts]
    if plan_states != traj_states:
        out.append(Violation(
            kind="plan_gripper_mismatch", joint=None, time=float(times[0]), value=float(len(acts)),
            bound=float(len(events)),
            detail=f"plan gripper changes {plan_states}, trajectory actions {traj_states}",
        ))
        return out
    for (step, closed), ((first, _), _) in zip(events, acts, strict=True):
        row = max(first - 1, 0)
        d = float(np.linalg.norm(pos[row] - plan.tcp[step]))
        if d > tol:
            what = "close" if closed else "open"
            out.append(Violation(kind="plan_gripper_mismatch", joint=None, time=float(times[row]), value=d,
                                 bound=tol, sample=row,
                                 detail=f"gripper {what} at plan step {step}: TCP {d:.4f} m from the plan's"))
    return out
