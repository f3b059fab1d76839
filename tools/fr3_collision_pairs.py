"""Which FR3 link pairs come close inside the joint limits (evidence for the SRDF's "Never" pairs).

Samples configurations uniformly inside the joint limits (seeded), and records for every pair of
non-adjacent bodies the smallest distance between their collision geoms seen below ``--margin``.
A pair that never comes within the margin is a candidate for ``disable_collisions reason="Never"``;
the final list in ``franka_icem/robot/fr3_description.py`` also needs a geometric argument.

    python tools/fr3_collision_pairs.py --samples 200000 --margin 0.02
"""

from __future__ import annotations

import argparse
import itertools

import mujoco
import numpy as np

from franka_icem.robot import load_fr3_spec
from franka_icem.robot.fr3_description import FR3
from franka_icem.robot.mjcf import COLLISION_GROUP


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--samples", type=int, default=200_000, help="random configurations")
    parser.add_argument("--margin", type=float, default=0.02, help="distance of interest [m]")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    args = parser.parse_args()

    adjacent = {frozenset((p.link1, p.link2)) for p in FR3.disabled_pairs if p.reason == "Adjacent"}
    spec = load_fr3_spec()
    for ex in list(spec.excludes):  # keep only the adjacent-pair excludes
        if frozenset((ex.bodyname1, ex.bodyname2)) not in adjacent:
            spec.delete(ex)
    model = spec.compile()
    col = model.geom_group == COLLISION_GROUP
    model.geom_margin[col] = args.margin
    data = mujoco.MjData(model)
    rng = np.random.default_rng(args.seed)
    lo = model.jnt_range[:, 0]
    hi = model.jnt_range[:, 1]
    names = [model.body(i).name for i in range(model.nbody)]
    closest: dict[tuple[str, str], float] = {}
    contact_count: dict[tuple[str, str], int] = {}
    for _ in range(args.samples):
        data.qpos[:] = lo + (hi - lo) * rng.random(model.nq)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        seen: set[tuple[str, str]] = set()
        for c in data.contact[: data.ncon]:
            n1, n2 = names[model.geom_bodyid[c.geom1]], names[model.geom_bodyid[c.geom2]]
            key = (min(n1, n2), max(n1, n2))
            closest[key] = min(closest.get(key, np.inf), float(c.dist))
            if c.dist < 0 and key not in seen:
                contact_count[key] = contact_count.get(key, 0) + 1
                seen.add(key)
    bodies = list(FR3.link_names)
    print(f"{args.samples} samples, margin {args.margin} m")
    print(f"{'pair':45s} {'min dist [m]':>12s} {'in contact':>10s}")
    for first, second in itertools.combinations(bodies, 2):
        pair = (min(first, second), max(first, second))
        if frozenset(pair) in adjacent:
            continue
        dist = closest.get(pair)
        count = contact_count.get(pair, 0)
        text = f"> {args.margin}" if dist is None else f"{dist:.4f}"
        print(f"{pair[0] + ' - ' + pair[1]:45s} {text:>12s} {count / args.samples:>10.2%}")


if __name__ == "__main__":
    main()
