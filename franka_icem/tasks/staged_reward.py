"""A staged placement reward that MPC can climb: franka-icem's default for stack and shelf.

The paper's redesigned reward (:mod:`franka_icem.tasks.redesigned_reward`) is kept exact for
reproduction, but as written it has cliffs (placing object 0 lowers the reward) and rewards
pushing the upper block against the lower one. This reward keeps the paper's decomposition (one
active object at a time, the gripper drawn to it, the next object's terms switched on once the
previous one is placed) and removes those traps:

For objects j = 0 .. n-1 with smooth gates ``g_j = prod_{i<j} sigmoid((r - d_i) / w)``::

    R = sum_j  g_j * (-d_j - c * clear_j)  +  (1 - g_j) * (-F)        progress of object j
      - sum_j  a_j * |p_tcp - p_j|                                      reach the active object
      + g_n * o * open                                                  release at the end
      + g_n * u * open * clip(z_tcp - z_{n-1}, 0, h_r)                  and retreat from it

* ``d_j``: distance of object j from its goal; ``F`` (``far_penalty``) is charged while object j's
  gate is closed, so placing an object always raises the reward (no cliff).
* ``clear_j = max(0, h_goal_j + clearance - h_j) * sigmoid((dxy_j - r_xy) / w)``: while object j
  is away from its goal in xy it should travel at least ``clearance`` above its goal height, i.e.
  be carried over the tower, not pushed into it.
* ``a_j = g_j - g_{j+1}``: the active object's weight (the gates telescope, so the weights sum to
  one); ``open`` is the finger opening over the hand's stroke, rewarded once every object is in
  place so the last object is released. Optionally (``u`` > 0, off by default) the open hand
  then rises, up to ``h_r`` above the last object, so the fingers leave the object they let go
  before the arm holds still: a pad left resting on the released block is unplanned contact on
  the FR3 (shelf2 seed 8).
* ``- h * sum_j overlap_j``: the hand body (not the fingers) must not touch any object, as on the
  FR3 where replay and the validator reject such contact: ``overlap_j`` is the smallest per-axis
  overlap of object j's box (grown by ``hand_clearance``) with the hand's collision box, zero when
  they are apart.
* ``- f * sum_j sum_fingers finger_overlap_jf * (1 - near_j)``: a finger touches an object only to
  grasp it, i.e. when the object is between the fingers (``near_j`` below). ``finger_overlap`` is
  the smallest per-axis overlap of object j's box (grown by ``finger_clearance``) with the box
  around one finger (pad and finger body). Without it MPC found a local optimum that the FR3
  judge fails: a finger resting on a block's top edge, dragging the block slowly towards its goal
  for 250 steps without ever closing the hand (stack seed 6; slow pushes pass the push term's dead
  band).
* ``- k * sum_j max(0, |v_xy_j| - v_0) * low_j * (1 - near_j)`` with
  ``low_j = sigmoid((s + h_push - z_j) / w)`` and ``near_j = sigmoid((r_h - |p_j - p_tcp|) / w)``:
  an object must not slide over the table (``s`` its half size, so ``z_j = s`` when it rests
  there) faster than ``v_0`` unless it is between the fingers (within ``r_h`` of the TCP): it is
  to be grasped and carried, not pushed or flicked. The dead band ``v_0`` leaves the small
  nudges of an approach or a closing grasp unpunished, so the planner still dares to go near
  an object. Pushing survives neither the FR3's retiming (the arm moves at other speeds and stops
  at every gripper event) nor the pads' other contact, so a pushed placement that succeeds in the
  twin misses on the FR3 replay.
* ``- q * sum_j max(0, -v_z_j - v_d) * (1 - grip_j)`` with ``grip_j = near_j *
  sigmoid((2 s + m_g - width) / w)``: an object the fingers do not grip must not fall faster than
  ``v_d``. It is to be set down on its support and then released, not dropped from above the
  tower: a block dropped from 2-3 cm lands wherever the release kicks it, which the twin's
  fingers and the FR3's hand do differently (stack seeds 0 and 2 landed on the tower in the twin
  and fell off it on the FR3 replay). The dead band ``v_d`` (0.2 m/s, a 2 mm fall) leaves
  releasing a block that rests on its support unpunished.
* (off by default, see ``setdown_weight``)
  ``- e * sum_j max(0, -v_z_j - v_s) * grip_j * sigmoid((h_goal_j + h_s - z_j) / w)``: a gripped
  object is set down slowly. Within ``h_s`` above its goal height it must not descend faster
  than ``v_s``: a block that lands on its board at 0.4 m/s stops while the fingers go on down
  (the twin's TCP brakes at 2.5 m/s^2, about 3 cm from 0.4 m/s), so the fingers slip down the
  block and the housing ends 4.9 mm above it once the hand opens, inside the 5 mm clearance
  (shelf2 seed 3 of the session-8 sweep; shelf1 seed 5 failed on the FR3 the same way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = ["StagedRewardConfig", "finger_overlap", "staged_reward", "transfer_penalty"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StagedRewardConfig:
    """Parameters of :func:`staged_reward`.

    Attributes:
        place_radius: r [m], distance at which an object counts as placed (gate at 0.5).
        gate_width: w [m], logistic width of the gates.
        far_penalty: F [m], charged per object whose gate is closed; must exceed what the next
            object's stage costs once it opens (its distance to its goal, ``clearance_weight``
            times its carry-height shortfall, the reach to it), so that placing always pays. 3:
            at most about 0.7 + 0.7 + 5 * 0.23 = 2.55 m in the twins' workspace. At 1, placing
            block 0 lowered the reward in shelf2 (block 1 starts 0.46 m from a goal 0.13 m up
            and 0.5 m from the hand: placed block 0 scored -1.13 against -1.10 hovering 5 cm
            off, -1.52 with the carry weight at 5), so plans held block 0 just outside the
            place radius and never went on to block 1.
        clearance: [m] travel height above the goal height while away from the goal in xy.
        clearance_weight: c [-]. 5: at 1, stack plans carried the top block in at the tower's
            height with 3 mm to spare, which the twin survives and the FR3 replay does not (the
            carried block knocks the lower one 35-65 mm off; stack seeds 5 and 9 of two sweeps).
        clearance_radius: r_xy [m], xy distance from the goal below which the object may descend.
        open_weight: o [-], weight of the finger opening once everything is placed.
        retreat_weight: u [1/m], weight of the open hand's height above the last object once
            everything is placed (0, the default, switches the term off; 4 gives up to 0.2 at
            ``retreat_height``, as much as opening the hand; see ``setdown_weight``).
        retreat_height: h_r [m], height of the TCP above the last object's centre beyond which
            rising pays no more: 5 cm, where the open fingers' tips (14 mm below the TCP) are
            above a 5 cm block.
        max_width: [m] hand stroke (normalises the opening).
        hand_weight: h [1/m], weight of the hand/object overlap (0 switches the term off).
        hand_offset: [m] centre of the hand's collision box above the TCP (TCP pointing down).
        hand_half_extents: [m] half sizes of that box along world x, y, z (hand yaw 0).
        finger_weight: f [1/m], weight of a finger's overlap with an object that is not between
            the fingers (0 switches the term off).
        finger_clearance: [m] the object box is grown by this for the finger term.
        finger_half_extents: [m] half sizes (world x, y, z) of the box around one finger, pad and
            finger body (our FR3 hand model, hand pointing down, yaw 0).
        finger_offset: [m] (y beyond half the opening, z above the TCP) of that box's centre.
        finger_free_radius: [m] an object whose centre is within this of the TCP is between the
            fingers, where they may touch it (a grasp).
        hand_clearance: [m] distance the hand should keep from the objects: 8 mm, 3 mm more
            than the validator's 5 mm, because the hand box only approximates the FR3 hand's
            collision geometry (with 5 mm, shelf1 plans failed validation with the hand 4.1-4.9
            mm from the block just placed, and a stack replay brushed a block with the hand).
        object_half_size: [m] half edge of the objects (the tasks' 5 cm blocks).
        push_weight: k [s/m], weight of an object's horizontal speed while it rests low on the
            table (0 switches the term off).
        push_height: h_push [m], height above resting on the table below which a moving object
            counts as pushed rather than carried.
        held_radius: r_h [m], distance of an object's centre from the TCP within which it is
            between the fingers (being grasped or held), so its motion is no push.
        push_speed: v_0 [m/s], horizontal speed below which a sliding object costs nothing.
        obstacle_weight: b [1/m], weight of an object's overlap with the static boxes (0
            switches the term off). At 20 a carried block cut the corner of the shelf's higher
            board on its way down to the lower one (shelf2 seed 8 of the session-8 sweep), caught
            on its edge, slipped up between the fingers into the housing and was pressed into
            its board; 100 fixed that seed but was not adopted (see ``setdown_weight``).
        obstacle_clearance: [m] horizontal distance objects should keep from those boxes.
        drop_weight: q [s/m], weight of the downward speed of an object the fingers do not grip
            (0 switches the term off).
        drop_speed: v_d [m/s], downward speed below which a released object costs nothing.
        grip_margin: m_g [m], the fingers grip an object between them while open less than its
            width plus this.
        tumble_weight: weight [s/rad] of an object's angular speed above ``tumble_speed`` while
            it is not between the fingers (0 switches the term off).
        tumble_speed: [rad/s] angular speed below which a free object costs nothing (a block
            settling or nudged turns slower; a tipped one at 5-15 rad/s).
        setdown_weight: e [s/m], weight of a gripped object's downward speed near its goal
            height (0, the default, switches the term off). Session 9 measured 20 together
            with ``retreat_weight`` 4, ``obstacle_weight`` 100, a 20 N twin grip and two stricter
            twin contact rules on the 10-seed sweep: stack3 8/10, shelf2 6/10 and pick_and_place
            9/10 on the FR3 as before, shelf1 7/10 instead of 9/10 (three blocks parked 5 cm
            from their goal), so none of them became a default (docs/results.md, issue 14).
        setdown_speed: v_s [m/s], downward speed below which setting an object down costs
            nothing: 0.1 (4 mm a control step), from which the twin's TCP stops within 2 mm.
        setdown_height: h_s [m], height above its goal height below which a gripped object is
            being set down: the carry clearance, so the set-down is the last 3 cm.
    """

    place_radius: float = 0.02
    gate_width: float = 0.005
    far_penalty: float = 3.0
    clearance: float = 0.03
    clearance_weight: float = 5.0
    clearance_radius: float = 0.02
    open_weight: float = 0.2
    retreat_weight: float = 0.0
    retreat_height: float = 0.05
    max_width: float = 0.08
    hand_weight: float = 100.0
    hand_offset: float = 0.0834
    hand_half_extents: tuple[float, float, float] = (0.033, 0.1035, 0.047)
    hand_clearance: float = 0.008
    finger_weight: float = 50.0
    finger_clearance: float = 0.002
    finger_half_extents: tuple[float, float, float] = (0.011, 0.0132, 0.0273)
    finger_offset: tuple[float, float] = (0.0132, 0.0178)
    finger_free_radius: float = 0.03
    object_half_size: float = 0.025
    push_weight: float = 6.0
    push_height: float = 0.01
    held_radius: float = 0.02
    push_speed: float = 0.1
    obstacle_weight: float = 20.0
    obstacle_clearance: float = 0.01
    drop_weight: float = 4.0
    drop_speed: float = 0.2
    tumble_weight: float = 0.3
    tumble_speed: float = 1.0
    grip_margin: float = 0.015
    setdown_weight: float = 0.0
    setdown_speed: float = 0.1
    setdown_height: float = 0.03

    def __post_init__(self) -> None:
        for name in ("place_radius", "gate_width", "far_penalty", "clearance_radius", "max_width"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"StagedRewardConfig.{name} must be > 0, got {v!r}")
        for name in ("clearance", "clearance_weight", "open_weight", "retreat_weight", "retreat_height",
                     "hand_weight", "hand_clearance",
                     "object_half_size", "finger_weight", "finger_clearance", "finger_free_radius",
                     "push_weight", "push_height", "held_radius", "push_speed",
                     "obstacle_weight", "obstacle_clearance", "drop_weight", "drop_speed",
                     "grip_margin", "tumble_weight", "tumble_speed", "setdown_weight",
                     "setdown_speed", "setdown_height"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"StagedRewardConfig.{name} must be >= 0, got {v!r}")


def _sigmoid(x: Array) -> Array:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def staged_reward(
    objects_pos: Array,
    tcp: Array,
    finger_width: Array,
    goals: Array,
    config: StagedRewardConfig | None = None,
    objects_linvel: Array | None = None,
    obstacles: Array | None = None,
    objects_angvel: Array | None = None,
) -> Array:
    """The staged reward for states of any leading shape ``...``.

    Args:
        objects_pos: (..., n, 3) [m] object centres, in placing order.
        tcp: (..., 3) [m] TCP position.
        finger_width: (...,) [m] finger opening.
        goals: (n, 3) [m] goal centres.
        config: parameters.
        objects_linvel: (..., n, 3) [m/s] object velocities, for the push and drop terms (None:
            neither).
        obstacles: (m, 6) [m] static boxes objects keep clear of: centre (3) and half extents
            (3), axis-aligned (None: no obstacle term).
        objects_angvel: (..., n, 3) [rad/s] object angular velocities, for the tumble term
            (None: none).

    Returns:
        (...,) reward (higher is better; at most ``open_weight + retreat_weight *
        retreat_height``).
    """
    cfg = config or StagedRewardConfig()
    p = np.asarray(objects_pos, dtype=np.float64)
    g = np.asarray(goals, dtype=np.float64)
    n = p.shape[-2]
    if g.shape != (n, 3):
        raise ConfigError(f"staged reward: goals must have shape ({n}, 3), got {g.shape}")
    diff = p - g
    d = np.linalg.norm(diff, axis=-1)  # (..., n)
    dxy = np.linalg.norm(diff[..., :2], axis=-1)
    placed = _sigmoid((cfg.place_radius - d) / cfg.gate_width)
    ones = np.ones_like(d[..., :1])
    gates = np.concatenate([ones, np.cumprod(placed, axis=-1)], axis=-1)  # (..., n + 1)
    g_j, g_all = gates[..., :n], gates[..., n]
    low = np.maximum(0.0, g[:, 2] + cfg.clearance - p[..., 2])
    away = _sigmoid((dxy - cfg.clearance_radius) / cfg.gate_width)
    clear = low * away
    progress = g_j * (-d - cfg.clearance_weight * clear) + (1.0 - g_j) * (-cfg.far_penalty)
    active = g_j - gates[..., 1:]
    reach = np.linalg.norm(p - np.asarray(tcp)[..., None, :], axis=-1)
    opening = np.clip(np.asarray(finger_width) / cfg.max_width, 0.0, 1.0)
    total = np.sum(progress, axis=-1) - np.sum(active * reach, axis=-1) + cfg.open_weight * g_all * opening
    if cfg.retreat_weight > 0.0:
        rise = np.clip(np.asarray(tcp)[..., 2] - p[..., -1, 2], 0.0, cfg.retreat_height)
        total = total + cfg.retreat_weight * g_all * opening * rise
    total = total - transfer_penalty(p, tcp, finger_width, cfg, objects_linvel, objects_angvel)
    if cfg.finger_weight > 0.0:
        total = total - cfg.finger_weight * finger_overlap(p, tcp, finger_width, cfg)
    if cfg.obstacle_weight > 0.0 and obstacles is not None and len(obstacles):
        boxes = np.asarray(obstacles, dtype=np.float64).reshape(-1, 6)
        grow = np.array([cfg.obstacle_clearance, cfg.obstacle_clearance, 0.0])
        reach_out = boxes[:, 3:] + cfg.object_half_size + grow  # (m, 3)
        overlap = _box_overlap(p[..., :, None, :] - boxes[:, :3], reach_out)  # (..., n, m)
        total = total - cfg.obstacle_weight * np.sum(overlap, axis=(-2, -1))
    if cfg.setdown_weight > 0.0 and objects_linvel is not None:
        v_down = -np.asarray(objects_linvel, dtype=np.float64)[..., 2]
        near_goal = _sigmoid((g[:, 2] + cfg.setdown_height - p[..., 2]) / cfg.gate_width)
        fast = np.maximum(0.0, v_down - cfg.setdown_speed) * near_goal * _gripped(reach, finger_width, cfg)
        total = total - cfg.setdown_weight * np.sum(fast, axis=-1)
    return np.asarray(total)


def finger_overlap(objects_pos: Array, tcp: Array, finger_width: Array,
                   config: StagedRewardConfig | None = None) -> Array:
    """Sum over objects and both fingers of a finger's overlap [m] with an object that is not
    between the fingers (the staged reward's finger term, before its weight).

    Args:
        objects_pos: (..., n, 3) [m] object centres.
        tcp: (..., 3) [m] TCP position.
        finger_width: (...,) [m] finger opening.
        config: parameters.

    Returns:
        (...,) the summed overlap, >= 0.
    """
    cfg = config or StagedRewardConfig()
    p = np.asarray(objects_pos, dtype=np.float64)
    t = np.asarray(tcp, dtype=np.float64)
    half_w = 0.5 * np.asarray(finger_width, dtype=np.float64)[..., None]  # (..., 1)
    dy, dz = cfg.finger_offset
    reach_out = np.asarray(cfg.finger_half_extents) + cfg.object_half_size + cfg.finger_clearance
    rel = p - t[..., None, :]  # (..., n, 3) object relative to the TCP
    free = 1.0 - _sigmoid((cfg.finger_free_radius - np.linalg.norm(rel, axis=-1)) / cfg.gate_width)
    total = np.zeros(p.shape[:-2])
    for side in (-1.0, 1.0):
        offset = rel.copy()  # object relative to this finger's box
        offset[..., 1] -= side * (half_w + dy)
        offset[..., 2] -= dz
        total = total + np.sum(_box_overlap(offset, reach_out) * free, axis=-1)
    return total


def _gripped(reach: Array, finger_width: Array, cfg: StagedRewardConfig) -> Array:
    """(..., n) soft indicator of the objects the fingers grip: between them (``reach``, each
    object's distance from the TCP, within ``held_radius``) while they are open less than the
    object's width plus ``grip_margin``."""
    held = _sigmoid((cfg.held_radius - reach) / cfg.gate_width)
    closed = _sigmoid((2.0 * cfg.object_half_size + cfg.grip_margin
                       - np.asarray(finger_width)[..., None]) / cfg.gate_width)
    return held * closed


def _box_overlap(offset: Array, reach_out: Array) -> Array:
    """Smallest per-axis overlap [m] of two axis-aligned boxes whose centres are ``offset``
    (..., 3) apart and whose half extents sum to ``reach_out`` (3,); 0 when they are apart."""
    return np.maximum(0.0, reach_out - np.abs(offset)).min(axis=-1)


def transfer_penalty(
    objects_pos: Array,
    tcp: Array,
    finger_width: Array,
    config: StagedRewardConfig | None = None,
    objects_linvel: Array | None = None,
    objects_angvel: Array | None = None,
) -> Array:
    """The staged reward's three terms that make a plan transfer to the FR3, as a penalty >= 0.

    The hand body keeps ``hand_clearance`` from every object (``hand_weight``); objects do not
    slide over the table faster than ``push_speed`` unless they are between the fingers
    (``push_weight``); objects the closed fingers do not grip do not fall faster than
    ``drop_speed`` (``drop_weight``); objects that are not between the fingers do not turn faster
    than ``tumble_speed`` (``tumble_weight``: a finger that lands on a block's edge tips it over,
    and the tumbling block rises into the hand housing, stack seeds 0 and 1). Used by
    :func:`staged_reward` and by the one-object tasks' ``careful`` reward.

    Args:
        objects_pos: (..., n, 3) [m] object centres.
        tcp: (..., 3) [m] TCP position.
        finger_width: (...,) [m] finger opening.
        config: parameters.
        objects_linvel: (..., n, 3) [m/s] object velocities (None: no push and drop terms).
        objects_angvel: (..., n, 3) [rad/s] object angular velocities (None: no tumble term).

    Returns:
        (...,) the penalty (subtract it from a reward).
    """
    cfg = config or StagedRewardConfig()
    p = np.asarray(objects_pos, dtype=np.float64)
    reach = np.linalg.norm(p - np.asarray(tcp)[..., None, :], axis=-1)
    total = np.zeros(p.shape[:-2])
    if cfg.hand_weight > 0.0:
        hand = np.asarray(tcp)[..., None, :] + np.array([0.0, 0.0, cfg.hand_offset])
        reach_out = np.asarray(cfg.hand_half_extents) + cfg.object_half_size + cfg.hand_clearance
        overlap = _box_overlap(p - hand, reach_out)  # (..., n)
        total = total + cfg.hand_weight * np.sum(overlap, axis=-1)
    if objects_linvel is not None and (cfg.push_weight > 0.0 or cfg.drop_weight > 0.0):
        v = np.asarray(objects_linvel, dtype=np.float64)
        held = _sigmoid((cfg.held_radius - reach) / cfg.gate_width)  # between the fingers
        if cfg.push_weight > 0.0:
            low = _sigmoid((cfg.object_half_size + cfg.push_height - p[..., 2]) / cfg.gate_width)
            fast = np.maximum(0.0, np.linalg.norm(v[..., :2], axis=-1) - cfg.push_speed)
            slide = fast * low * (1.0 - held)  # (..., n)
            total = total + cfg.push_weight * np.sum(slide, axis=-1)
        if cfg.drop_weight > 0.0:
            falling = np.maximum(0.0, -v[..., 2] - cfg.drop_speed)
            grip = _gripped(reach, finger_width, cfg)
            total = total + cfg.drop_weight * np.sum(falling * (1.0 - grip), axis=-1)
    if objects_angvel is not None and cfg.tumble_weight > 0.0:
        spin = np.linalg.norm(np.asarray(objects_angvel, dtype=np.float64), axis=-1)
        free = 1.0 - _sigmoid((cfg.held_radius - reach) / cfg.gate_width)
        total = total + cfg.tumble_weight * np.sum(np.maximum(0.0, spin - cfg.tumble_speed) * free, axis=-1)
    return total
