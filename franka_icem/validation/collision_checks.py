"""Self-collision and collision with the scene: coal distances on the URDF's collision geometry.

Every sample is covered, without computing every distance at every sample, by conservative
advancement per geometry pair. For a pair (A, B), the motion of B relative to A between two
samples is bounded by ``sum_i r_i |q_i(m) - q_i(m-1)|`` over the joints between A and B, with
``r_i`` an upper bound on the distance of B's points from joint i's axis (from the URDF, see
:attr:`ValidationModel.reach`; A is fixed for scene obstacles). So if the pair is ``d`` apart at
sample ``c``, it stays more than ``clearance`` apart at every sample ``m`` (and on the straight
joint-space interpolation between samples) while the accumulated bound from ``c`` to ``m`` is
below ``d - clearance``. Each pair is recomputed only where its bound runs out; a pair closer
than the clearance is recomputed at every sample, so violations are exact to the sample.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.trajectory_io.timeline import Timeline
from franka_icem.validation.context import CheckContext
from franka_icem.validation.obstacles import SceneBox
from franka_icem.validation.report import Violation
from franka_icem.validation.robot_model import ValidationModel

__all__ = ["CollisionStats", "check_obstacle_collision", "check_self_collision", "min_distances"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]
BLOCK = 4096
"""Samples per block of accumulated bounds (limits memory to BLOCK x pairs)."""


@dataclass
class CollisionStats:
    """Work done by one collision check (for benchmarks).

    Attributes:
        samples: rows covered.
        pairs: geometry pairs checked.
        distance_calls: coal distance computations made.
        placement_updates: forward-kinematics updates of the geometry placements.
    """

    samples: int = 0
    pairs: int = 0
    distance_calls: int = 0
    placement_updates: int = 0


def _ancestors(model: Any, joint: int) -> list[int]:
    out = []
    while joint != 0:
        out.append(joint)
        joint = int(model.parents[joint])
    return out


def _geometry_reach(vm: ValidationModel, g: int) -> Array:
    """(7,) [m] distance bound from each arm joint's axis to geometry g (0 if not moved by it)."""
    model = vm.model
    gobj = vm.geom_model.geometryObjects[g]
    gobj.geometry.computeLocalAABB()
    length = (float(np.linalg.norm(gobj.placement.translation))
              + float(np.linalg.norm(gobj.geometry.aabb_center)) + float(gobj.geometry.aabb_radius))
    out = np.zeros(7)
    arm_ids = [model.getJointId(j) for j in vm.spec.arm_joints]
    j = int(vm.geom_joint[g])
    while j != 0:
        if j in arm_ids:
            out[arm_ids.index(j)] = length
        length += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = int(model.parents[j])
    return out


def _pair_weights(vm: ValidationModel, a: int, b: int) -> Array:
    """(7,) weights: relative displacement of a and b <= weights . |dq| per step."""
    model = vm.model
    ja, jb = int(vm.geom_joint[a]), int(vm.geom_joint[b])
    anc_a, anc_b = set(_ancestors(model, ja)), set(_ancestors(model, jb))
    common = anc_a & anc_b
    ra, rb = _geometry_reach(vm, a), _geometry_reach(vm, b)
    arm_ids = [model.getJointId(j) for j in vm.spec.arm_joints]
    w = np.zeros(7)
    for k, jid in enumerate(arm_ids):
        if jid in common:
            continue
        if jid in anc_a:
            w[k] = ra[k]
        elif jid in anc_b:
            w[k] = rb[k]
    return w


def _advance(
    vm: ValidationModel,
    geom_model: Any,
    geom_data: Any,
    pair_ids: list[int],
    weights: Array,
    q_full: Array,
    q_arm: Array,
    clearance: float,
    stats: CollisionStats,
) -> dict[int, list[tuple[int, float]]]:
    """Conservative advancement over rows of one phase; returns violating (row, distance) per pair.

    Args:
        q_full: (n, nq) model configurations of the rows.
        q_arm: (n, 7) arm positions of the rows.
        weights: (P, 7) displacement weights per pair.
    """
    import pinocchio as pin

    model, data = vm.model, vm.data
    n = q_full.shape[0]
    bad: dict[int, list[tuple[int, float]]] = {}
    if not pair_ids or n == 0:
        return bad
    for b0 in range(0, n, BLOCK):
        b1 = min(n, b0 + BLOCK)
        step = np.abs(np.diff(q_arm[b0:b1], axis=0))          # (m-1, 7)
        cum = np.zeros((b1 - b0, len(pair_ids)))
        if b1 - b0 > 1:
            cum[1:] = np.cumsum(step @ weights.T, axis=0)      # (m, P) accumulated bound
        due = np.zeros(len(pair_ids), dtype=np.int64)          # next local row to compute
        while True:
            c = int(due.min())
            if c >= b1 - b0:
                break
            now = np.flatnonzero(due == c)
            pin.updateGeometryPlacements(model, data, geom_model, geom_data, q_full[b0 + c])
            stats.placement_updates += 1
            for p in now.tolist():
                res = pin.computeDistance(geom_model, geom_data, pair_ids[p])
                stats.distance_calls += 1
                dist = float(res.min_distance)
                slack = dist - clearance
                if slack <= 0.0:
                    bad.setdefault(pair_ids[p], []).append((b0 + c, dist))
                    due[p] = c + 1
                else:
                    # first local row m with cum[m] - cum[c] >= slack is not certified
                    m = int(np.searchsorted(cum[:, p], cum[c, p] + slack, side="left"))
                    due[p] = max(m, c + 1)
    return bad


def _violations(
    kind: str,
    bad: dict[int, list[tuple[int, float]]],
    names: dict[int, str],
    clearance: float,
    tl: Timeline,
) -> list[Violation]:
    """One violation per run of rows per link pair (geometry pairs of one link pair merged)."""
    times = tl.nominal_time()
    by_name: dict[str, dict[int, float]] = {}
    for pair, hits in bad.items():
        best = by_name.setdefault(names[pair], {})
        for r, d in hits:
            best[r] = min(d, best.get(r, np.inf))
    out = []
    for name, nearest in sorted(by_name.items()):
        idx = np.array(sorted(nearest))
        dist = np.array([nearest[r] for r in idx.tolist()])
        breaks = np.flatnonzero(np.diff(idx) > 1)
        for a, b in zip(np.concatenate(([0], breaks + 1)), np.concatenate((breaks, [idx.size - 1])),
                        strict=True):
            w = a + int(np.argmin(dist[a : b + 1]))
            out.append(Violation(
                kind=kind, joint=name, time=float(times[idx[a]]), value=float(dist[w]),
                bound=clearance, sample=int(idx[a]), end_time=float(times[idx[b]]),
                worst_time=float(times[idx[w]]), count=int(b - a + 1),
                detail="distance [m] below the clearance" if dist[w] > 0 else "penetration [m] (<= 0)",
            ))
    return out


def _link(geom_model: Any, g: int) -> str:
    name = geom_model.geometryObjects[g].name
    return name.rsplit("_", 1)[0] if name.rsplit("_", 1)[-1].isdigit() else name


def check_self_collision(ctx: CheckContext, stats: CollisionStats | None = None) -> list[Violation]:
    """Pairs of robot geometries (SRDF-disabled pairs skipped) closer than the clearance."""
    import pinocchio as pin

    stats = stats if stats is not None else CollisionStats()
    vm = ctx.model
    gm = vm.geom_model
    gd = pin.GeometryData(gm)
    pair_ids = []
    for a, b in vm.self_pairs.tolist():
        pair_ids.append(int(gm.findCollisionPair(pin.CollisionPair(a, b))))
    weights = np.array([_pair_weights(vm, a, b) for a, b in vm.self_pairs.tolist()]).reshape(-1, 7)
    names = {pid: f"{_link(gm, a)} / {_link(gm, b)}" for pid, (a, b) in zip(pair_ids, vm.self_pairs.tolist(),
                                                                           strict=True)}
    q_full = vm.full_q(ctx.tl.q, ctx.widths)
    stats.samples += ctx.tl.num_rows
    stats.pairs += len(pair_ids)
    bad = _advance(vm, gm, gd, pair_ids, weights, q_full, ctx.tl.q, ctx.cfg.self_collision_clearance, stats)
    return _violations("self_collision", bad, names, ctx.cfg.self_collision_clearance, ctx.tl)


def _scene_model(vm: ValidationModel, boxes: tuple[SceneBox, ...]) -> tuple[Any, dict[str, int]]:
    """A copy of the robot's geometry model with the boxes added on the universe."""
    import coal
    import pinocchio as pin

    gm = vm.geom_model.copy()
    gm.removeAllCollisionPairs()
    ids = {}
    for box in boxes:
        obj = pin.GeometryObject(f"scene:{box.name}", 0, 0, pin.SE3(box.rotation, box.position),
                                 coal.Box(*(2.0 * box.half_extents)))
        ids[box.name] = int(gm.addGeometryObject(obj))
    return gm, ids


def check_obstacle_collision(ctx: CheckContext, stats: CollisionStats | None = None) -> list[Violation]:
    """Robot geometry (except what is fixed to the base) closer than the clearance to a box.

    Objects follow the grasp phases: a held object is no obstacle, a released one is an obstacle
    where it was put down. The fingers (only they, not the hand or the arm) may touch objects:
    any object with ``finger_object_contact`` (the default), else only the object of the grasp
    window they are in: the object grasped at the end of the phase (the approach) and the object
    released at its start (the retreat). Objects the twin moved during a phase without holding
    them (``GraspPhase.moving``: pushed, or settling) are no obstacle in that phase. Every other
    robot/obstacle pair keeps the clearance.
    """
    import pinocchio as pin

    stats = stats if stats is not None else CollisionStats()
    vm = ctx.model
    boxes = ctx.boxes
    gm, ids = _scene_model(vm, boxes)
    moving = vm.moving_geoms.tolist()
    for g in moving:
        for bid in ids.values():
            gm.addCollisionPair(pin.CollisionPair(g, bid))
    pair_of = {(g, name): int(gm.findCollisionPair(pin.CollisionPair(g, bid)))
               for g in moving for name, bid in ids.items()}
    names = {pid: f"{_link(gm, g)} / {name}" for (g, name), pid in pair_of.items()}
    weight_of = {g: _geometry_reach(vm, g) for g in moving}
    q_full_all = vm.full_q(ctx.tl.q, ctx.widths)
    out: list[Violation] = []
    phases = ctx.phases
    fingers = {g for g in moving if "finger" in _link(gm, g)}
    objects = {b.name for b in boxes if b.kind == "object"}
    for k, phase in enumerate(phases):
        window = {p.held for p in (phases[k - 1] if k > 0 else None,
                                   phases[k + 1] if k + 1 < len(phases) else None)
                  if p is not None and p.held is not None and p.held != phase.held}
        if ctx.cfg.finger_object_contact:
            window = objects
        for box in boxes:
            if box.kind == "object" and box.name in phase.object_poses:
                T = phase.object_poses[box.name]
                gm.geometryObjects[ids[box.name]].placement = pin.SE3(T[:3, :3], T[:3, 3])
        active = [(g, name) for (g, name) in pair_of
                  if name != phase.held and name not in phase.moving
                  and not (g in fingers and name in window)]
        pair_ids = [pair_of[key] for key in active]
        weights = np.array([weight_of[g] for g, _ in active]).reshape(-1, 7)
        # where the twin nudged a free object during the phase, it is where it was at the rows'
        # plan waypoint (GraspPhase.object_track), else at the phase's end
        pieces = phase.object_track or ((phase.first_row, phase.last_row, {}),)
        bad_rows: dict[int, list[tuple[int, float]]] = {}
        for first_row, last_row, poses in pieces:
            for name, T in poses.items():
                gm.geometryObjects[ids[name]].placement = pin.SE3(T[:3, :3], T[:3, 3])
            gd = pin.GeometryData(gm)
            rows = np.arange(first_row, last_row + 1)
            stats.samples += rows.size
            stats.pairs += len(pair_ids)
            bad = _advance(vm, gm, gd, pair_ids, weights, q_full_all[rows], ctx.tl.q[rows],
                           ctx.cfg.obstacle_clearance, stats)
            for p, hits in bad.items():  # map local rows back to timeline rows
                bad_rows.setdefault(p, []).extend((int(rows[r]), d) for r, d in hits)
        out.extend(_violations("obstacle_collision", bad_rows, names, ctx.cfg.obstacle_clearance, ctx.tl))
    return out


def min_distances(ctx: CheckContext, rows: NDArray[np.int64]) -> Array:
    """(len(rows),) [m] smallest self-collision distance at the given rows (for tests/benchmarks)."""
    import pinocchio as pin

    vm = ctx.model
    gm = vm.geom_model
    gd = pin.GeometryData(gm)
    q_full = vm.full_q(ctx.tl.q[rows], ctx.widths[rows])
    pair_ids = [int(gm.findCollisionPair(pin.CollisionPair(a, b))) for a, b in vm.self_pairs.tolist()]
    out = np.empty(len(rows))
    for i, q in enumerate(q_full):
        pin.updateGeometryPlacements(vm.model, vm.data, gm, gd, q)
        out[i] = min(float(pin.computeDistance(gm, gd, p).min_distance) for p in pair_ids)
    return out
