"""Write the synthetic CartesianPlans in this directory (run from the repository root).

    python tests/data/plans/generate_plans.py

The planner is a separate stage; these plans imitate what it writes (TCP positions at 25 Hz in
the FR3 base frame, gripper commands in [-1, 1], finger widths measured in a twin whose table top
is at z = 0) for every task, plus hard cases for the IK. Each file's ``metadata["case"]`` says
what the tests expect from it. Seeded, so the files are reproducible.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.cartesian_plan import CartesianPlan, save_plan

HERE = Path(__file__).resolve().parent
HOME_TCP = (0.3069, 0.0, 0.4869)
"""TCP of the ready pose (HOME_Q)."""
OPEN, CUBE = 0.08, 0.05

Leg = tuple[Any, ...]


def build(task: str, legs: Sequence[Leg], seed: int, *, step: float = 0.02, noise: float = 3e-4,
          start: Sequence[float] = HOME_TCP, closed: bool = False,
          case: dict[str, Any] | None = None, min_height: float = 0.02) -> CartesianPlan:
    """A plan from legs ``("move", xyz[, step])``, ``("arc", radius, height, from, to)`` (about
    the base z axis, angles in rad), ``("grip", "open" | "close", width)`` and ``("wait", steps)``.

    Moves follow a smoothstep profile (speed up, slow down) with at most ``step`` [m] per control
    step, plus Gaussian jitter of ``noise`` [m] like a planner's; gripper actions hold the TCP for
    5 steps while the fingers move.
    """
    rng = np.random.default_rng(seed)
    tcp = [np.asarray(start, dtype=np.float64)]
    width = [CUBE if closed else OPEN]
    cmd: list[bool] = []  # True = closed
    state = closed
    for leg in legs:
        if leg[0] == "move":
            b = np.asarray(leg[1], dtype=np.float64)
            a = tcp[-1].copy()
            leg_step = leg[2] if len(leg) > 2 else step
            n = max(2, int(np.ceil(1.5 * np.linalg.norm(b - a) / leg_step)))
            for k in range(1, n + 1):
                x = k / n
                p = a + (b - a) * (3 * x * x - 2 * x * x * x)
                if k < n:
                    p = p + rng.normal(0.0, noise, 3)
                tcp.append(p)
                cmd.append(state)
                width.append(width[-1])
        elif leg[0] == "arc":  # ("arc", radius, height, from_angle, to_angle) about the base z axis
            _, radius, height, a0, a1 = leg
            n = max(2, int(np.ceil(1.5 * radius * abs(a1 - a0) / step)))
            for k in range(1, n + 1):
                x = k / n
                ang = a0 + (a1 - a0) * (3 * x * x - 2 * x * x * x)
                p = np.array([radius * np.cos(ang), radius * np.sin(ang), height])
                if k < n:
                    p = p + rng.normal(0.0, noise, 3)
                tcp.append(p)
                cmd.append(state)
                width.append(width[-1])
        elif leg[0] == "grip":
            state = leg[1] == "close"
            target = leg[2]
            w0 = width[-1]
            for k in range(1, 6):
                tcp.append(tcp[-1] + rng.normal(0.0, noise / 3, 3))
                cmd.append(state)
                width.append(w0 + (target - w0) * min(1.0, k / 3))
        elif leg[0] == "wait":
            for _ in range(leg[1]):
                tcp.append(tcp[-1] + rng.normal(0.0, noise / 3, 3))
                cmd.append(state)
                width.append(width[-1])
        else:
            raise ValueError(f"unknown leg {leg[0]!r}")
    tcp_arr = np.asarray(tcp)
    tcp_arr[:, 2] = np.maximum(tcp_arr[:, 2], min_height)
    magnitude = rng.uniform(0.2, 1.0, len(cmd))
    gripper = np.where(np.asarray(cmd), -magnitude, magnitude)
    actions = np.zeros((len(cmd), 4))
    actions[:, :3] = np.clip(np.diff(tcp_arr, axis=0) / 0.05, -1.0, 1.0)
    actions[:, 3] = gripper
    return CartesianPlan(
        tcp=tcp_arr, gripper=gripper, gripper_width=np.asarray(width), actions=actions, dt=0.04,
        task=task, success=True,
        metadata={"source": "tests/data/plans/generate_plans.py", "seed": seed,
                  "case": case or {"expect": "ok"}},
    )


def pick(xy: Sequence[float], z: float = 0.025) -> list[Leg]:
    x, y = xy
    return [("move", (x, y, z + 0.12)), ("move", (x, y, z), 0.01), ("grip", "close", CUBE),
            ("move", (x, y, z + 0.12), 0.01)]


def place(xyz: Sequence[float]) -> list[Leg]:
    x, y, z = xyz
    return [("move", (x, y, z + 0.08)), ("move", (x, y, z), 0.01), ("grip", "open", OPEN),
            ("move", (x, y, z + 0.1), 0.01)]


def wander(rng: np.random.Generator, n: int, centre: Sequence[float], radius: float) -> list[Leg]:
    """Planner-like exploration: ``n`` random moves around ``centre``."""
    legs: list[Leg] = []
    for _ in range(n):
        p = np.asarray(centre) + rng.uniform(-radius, radius, 3) * np.array([1.0, 1.0, 0.5])
        legs.append(("move", tuple(p)))
    return legs


def task_plans() -> dict[str, CartesianPlan]:
    """One plan per task of the project (Fetch-style Reach, Push, Slide, Pick&Place, Stack,
    Shelf)."""
    return {
        "reach": build("reach", [("move", (0.55, 0.12, 0.30)), ("wait", 5)], seed=1),
        "push": build("push", [
            ("grip", "close", 0.0), ("move", (0.38, -0.10, 0.10)), ("move", (0.38, -0.10, 0.03), 0.01),
            ("move", (0.60, -0.05, 0.03), 0.01), ("move", (0.60, -0.05, 0.15)),
        ], seed=2),
        "slide": build("slide", [
            ("grip", "close", 0.0), ("move", (0.36, 0.10, 0.10)), ("move", (0.36, 0.10, 0.03), 0.01),
            ("move", (0.56, 0.02, 0.03), 0.035), ("move", (0.50, 0.0, 0.25)),
        ], seed=3),
        "pick_and_place": build("pick_and_place", [
            *pick((0.50, 0.10)), *place((0.40, -0.15, 0.30)), ("move", (0.45, 0.0, 0.40)),
        ], seed=4),
        "stack": build("stack", [
            *pick((0.45, -0.12)), *place((0.60, 0.10, 0.075)),
            *pick((0.40, 0.15)), *place((0.60, 0.10, 0.125)), ("move", (0.5, 0.0, 0.35)),
        ], seed=5),
        "shelf": build("shelf", [
            *pick((0.45, 0.15)), ("move", (0.55, -0.05, 0.45)), *place((0.65, -0.15, 0.40)),
            ("move", (0.45, 0.0, 0.45)),
        ], seed=6),
    }


def long_plan(steps: int = 1000) -> CartesianPlan:
    """A 1000-step three-block stack with planner-like wandering between the grasps (for the
    benchmark and the slow end-to-end test)."""
    rng = np.random.default_rng(7)
    legs: list[Leg] = []
    blocks = [(0.40, -0.15), (0.45, 0.15), (0.55, -0.05)]
    tower = (0.60, 0.10)
    for k, xy in enumerate(blocks):
        legs += wander(rng, 4, (xy[0], xy[1], 0.2), 0.08)
        legs += pick(xy)
        legs += wander(rng, 3, (0.55, 0.05, 0.3), 0.08)
        legs += place((tower[0], tower[1], 0.025 + 0.05 * (k + 1)))
    plan = build("stack", legs, seed=7, step=0.012)
    n = plan.num_steps
    if n < steps:  # hold at the end like a planner that has finished early
        extra = steps - n
        tcp = np.vstack([plan.tcp, plan.tcp[-1] + rng.normal(0, 1e-4, (extra, 3))])
        grip = np.concatenate([plan.gripper, np.full(extra, abs(plan.gripper[-1]))])
        width = np.concatenate([plan.gripper_width, np.full(extra, plan.gripper_width[-1])])
        actions = np.vstack([plan.actions, np.zeros((extra, 4))])
        actions[n:, 3] = grip[n:]
        plan = CartesianPlan(tcp=tcp, gripper=grip, gripper_width=width, actions=actions, dt=0.04,
                             task="stack", success=True, metadata=plan.metadata)
    return plan


def hard_cases() -> dict[str, CartesianPlan]:
    """Plans that must fail loudly, or pass although they are awkward."""
    out: dict[str, CartesianPlan] = {}
    far = build("pick_and_place", [*pick((0.50, 0.10)), ("move", (0.95, 0.0, 0.05)),
                                    ("move", (0.5, 0.0, 0.3))], seed=11)
    k = int(np.argmax(np.linalg.norm(far.tcp[:, :2], axis=1)))
    far.metadata["case"] = {"expect": "error", "match": f"plan waypoint {_first_far(far)}",
                            "why": f"waypoint {k} lies 0.95 m in front of the base, out of reach"}
    out["hard_unreachable"] = far
    out["hard_below_table"] = build(
        "push", [("move", (0.5, 0.0, 0.1)), ("move", (0.5, 0.0, 0.0), 0.005), ("wait", 3)], seed=12,
        case={"expect": "error", "match": "missed by",
              "why": "the fingertips reach 9.5 mm below the TCP: a TCP at z = 0 puts them into the table"},
        min_height=-1.0,
    )
    out["hard_near_singular"] = build(
        "reach", [("move", (0.5, 0.0, 0.3)), ("move", (0.80, 0.0, 0.22), 0.01), ("wait", 3),
                  ("move", (0.5, 0.1, 0.3))], seed=13, noise=1e-4,
        case={"expect": "ok", "max_min_singular_value": 0.03,
              "why": "at (0.80, 0, 0.22) the arm is nearly stretched (elbow singularity): the "
                     "smallest singular value of the TCP Jacobian falls to about 0.015"},
    )
    arc = [("move", (0.45, 0.0, 0.3)), ("arc", 0.45, 0.3, 0.0, np.deg2rad(176.0))]
    out["hard_ends_near_joint_limit"] = build(
        "reach", arc, seed=14, noise=1e-4,
        case={"expect": "ok", "joint": 6, "within": 0.06,
              "why": "reaching round to 176 deg with the TCP's yaw fixed ends with fr3_joint7 on "
                     "the IK's bound, 0.05 rad inside the retiming envelope"},
    )
    out["hard_joint7_beyond_range"] = build(
        "reach", [("move", (0.45, 0.0, 0.3)), ("arc", 0.45, 0.3, 0.0, np.deg2rad(186.0))],
        seed=15, noise=1e-4,
        case={"expect": "error", "match": "fr3_joint7 at 2.946 rad",
              "why": "reaching round past 180 deg with the TCP's yaw fixed needs fr3_joint7 beyond "
                     "its range (it ends on its bound and the TCP falls behind the plan)"},
    )
    return out


def _first_far(plan: CartesianPlan) -> int:
    from franka_icem.ik.plan_to_path import MAX_WRIST_REACH, SHOULDER, TCP_TO_FLANGE_FRAME

    wrist = plan.tcp + np.array([0.0, 0.0, TCP_TO_FLANGE_FRAME])
    return int(np.argmax(np.linalg.norm(wrist - SHOULDER, axis=1) > MAX_WRIST_REACH + 1e-3))


def main() -> None:
    plans = {**task_plans(), **hard_cases(), "long_stack_1000": long_plan()}
    for name, plan in plans.items():
        save_plan(plan, HERE / f"{name}.plan.json")
        print(f"{name}: {plan.num_steps} steps")


if __name__ == "__main__":
    main()
