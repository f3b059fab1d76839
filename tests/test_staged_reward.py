"""The staged placement reward: no cliff at placing, carry height, release, hand clearance."""

from __future__ import annotations

import numpy as np
import pytest

from franka_icem.errors import ConfigError
from franka_icem.tasks.staged_reward import StagedRewardConfig, staged_reward

GOALS = np.array([[0.5, 0.0, 0.025], [0.5, 0.0, 0.075]])


def reward(objects: list[list[float]], tcp: list[float], width: float = 0.0,
           cfg: StagedRewardConfig | None = None) -> float:
    return float(staged_reward(np.array(objects), np.array(tcp), np.array(width), GOALS, cfg))


def test_placing_block_0_always_raises_the_reward() -> None:
    # block 0 held 3 cm above its goal vs set down on it; block 1 far away on the table
    block1 = [0.4, 0.15, 0.025]
    before = reward([[0.5, 0.0, 0.055], block1], [0.5, 0.0, 0.055])
    after = reward([[0.5, 0.0, 0.025], block1], [0.5, 0.0, 0.025])
    assert after > before  # the exact paper form drops here (its cliff)


def test_carrying_over_the_tower_beats_pushing_into_it() -> None:
    placed = [0.5, 0.0, 0.025]
    pushed = reward([placed, [0.44, 0.0, 0.025]], [0.44, 0.0, 0.025])
    carried = reward([placed, [0.44, 0.0, 0.11]], [0.44, 0.0, 0.11])
    assert carried > pushed


def test_opening_is_rewarded_only_when_everything_is_placed() -> None:
    done = [[0.5, 0.0, 0.025], [0.5, 0.0, 0.075]]
    assert reward(done, [0.5, 0.0, 0.075], width=0.08) > reward(done, [0.5, 0.0, 0.075], width=0.0)
    half = [[0.5, 0.0, 0.025], [0.3, 0.1, 0.025]]
    no_fingers = StagedRewardConfig(finger_weight=0.0)  # closed fingers inside a block: that term
    assert reward(half, [0.3, 0.1, 0.025], 0.08, no_fingers) == pytest.approx(
        reward(half, [0.3, 0.1, 0.025], 0.0, no_fingers))


def test_hand_body_touching_an_object_is_penalised() -> None:
    objects = [[0.5, 0.0, 0.025], [0.3, 0.1, 0.025]]
    # TCP 2 cm above block 0's top: hand bottom (TCP + 36.4 mm) clear of it
    clear = reward(objects, [0.5, 0.0, 0.07])
    off = StagedRewardConfig(hand_weight=0.0)
    assert clear == pytest.approx(reward(objects, [0.5, 0.0, 0.07], cfg=off))
    # the hand's box starts 36.4 mm above the TCP: beside a two-block tower (top at 0.1 m) with
    # the TCP low, 3 cm off in x (box half width 33 mm), the hand body covers the upper block
    tower = [[0.5, 0.0, 0.025], [0.5, 0.0, 0.075]]
    beside = [0.53, 0.0, 0.03]
    assert reward(tower, beside) < reward(tower, beside, cfg=off) - 0.2
    # the same height 12 cm away in x: no contact, no penalty
    far = [0.62, 0.0, 0.03]
    assert reward(tower, far) == pytest.approx(reward(tower, far, cfg=off))


def test_sliding_an_object_over_the_table_is_penalised() -> None:
    """Block 1 moving at 0.4 m/s, the TCP 5 cm behind it: on the table (pushed) that costs
    ``push_weight * (0.4 - push_speed)``; carried 8 cm up, slower than ``push_speed``, or between
    the fingers it costs nothing."""
    cfg = StagedRewardConfig()
    low = 1.0 / (1.0 + np.exp(-cfg.push_height / cfg.gate_width))  # resting: sigmoid(2) = 0.88
    moving = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0]])

    def cost(z1: float, tcp: list[float], v: np.ndarray | None = moving,
             c: StagedRewardConfig = cfg) -> float:
        objects = np.array([[0.5, 0.0, 0.025], [0.4, 0.15, z1]])
        still = staged_reward(objects, np.array(tcp), np.array(0.05), GOALS, c,
                              objects_linvel=np.zeros((2, 3)))
        pushed = staged_reward(objects, np.array(tcp), np.array(0.05), GOALS, c, objects_linvel=v)
        return float(still - pushed)

    behind = [0.35, 0.15, 0.03]
    # 5 cm from the TCP the "between the fingers" gate is sigmoid(-6) = 0.25 %: rel 5e-3
    assert cost(0.025, behind) == pytest.approx(cfg.push_weight * (0.4 - cfg.push_speed) * low, rel=5e-3)
    assert cost(0.105, [0.35, 0.15, 0.11]) == pytest.approx(0.0, abs=1e-5)  # carried high
    # between the fingers: the gate is sigmoid(4) = 98 %, so under 2 % of the pushed cost remains
    assert cost(0.025, [0.4, 0.15, 0.025]) < 0.02 * cost(0.025, behind)
    assert cost(0.025, behind, v=None) == 0.0  # no velocities: no push term
    assert cost(0.025, behind, v=0.2 * moving) == 0.0  # 0.08 m/s: inside the dead band
    assert cost(0.025, behind, c=StagedRewardConfig(push_weight=0.0)) == 0.0


def test_a_gripped_block_is_set_down_slowly() -> None:
    """Within ``setdown_height`` above its goal height a gripped block must not descend faster than
    ``setdown_speed`` (shelf2 seed 3: a block landing on its board at 0.4 m/s slipped between the
    fingers until the housing was 4.9 mm above it); higher up, or released, it may."""
    # the term alone (the drop term leaks 6 % here), at the weight session 9 measured (off by default)
    cfg = StagedRewardConfig(drop_weight=0.0, setdown_weight=20.0)
    goal_z = GOALS[1, 2]

    def cost(height: float, speed: float, width: float = 0.047, c: StagedRewardConfig = cfg) -> float:
        objects = np.array([GOALS[0], [GOALS[1, 0], GOALS[1, 1], goal_z + height]])
        tcp = objects[1]
        v = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -speed]])
        still = staged_reward(objects, tcp, np.array(width), GOALS, c, objects_linvel=np.zeros((2, 3)))
        moving = staged_reward(objects, tcp, np.array(width), GOALS, c, objects_linvel=v)
        return float(still - moving)

    # 1 cm above its goal height at 0.4 m/s: e * (0.4 - 0.1) times the three gates (near the
    # goal height, between the fingers, closed on the block: 94 % together)
    assert 0.9 * cfg.setdown_weight * 0.3 < cost(0.01, 0.4) < cfg.setdown_weight * 0.3
    assert cost(0.01, 0.08) == 0.0  # inside the dead band
    assert cost(0.08, 0.4) < 1e-3 * cost(0.01, 0.4)  # lowered fast from high up: free
    off = StagedRewardConfig(drop_weight=0.0)  # the default: no set-down term
    assert cost(0.01, 0.4, c=off) == pytest.approx(0.0, abs=1e-9)
    # released (the fingers wide open: the closed gate's leak is sigmoid(-3) = 4.7 %), the drop
    # term charges the fall instead
    assert cost(0.01, 0.4, width=0.08) < 0.1 * cost(0.01, 0.4)


def test_the_open_hand_rises_once_everything_is_placed() -> None:
    """Once both blocks are placed and the hand is open, rising above the last block pays, up to
    ``retreat_height`` (shelf2 seed 8: a pad left resting on the released block is unplanned
    contact on the FR3); before that, or with the term off (the default), it does not."""

    cfg = StagedRewardConfig(retreat_weight=4.0)

    def reward(rise: float, objects: np.ndarray = GOALS, c: StagedRewardConfig = cfg) -> float:
        tcp = objects[1] + np.array([0.0, 0.0, rise])
        return float(staged_reward(objects, tcp, np.array(0.08), GOALS, c))

    placed = (0.5 * (1.0 + np.tanh(0.5 * cfg.place_radius / cfg.gate_width))) ** 2  # both gates: 96 %
    assert reward(0.03) - reward(0.0) == pytest.approx(cfg.retreat_weight * 0.03 * placed, rel=0.01)
    # capped (the rest is the reach cost's 2 % weight left on the placed last block)
    assert reward(0.08) == pytest.approx(reward(cfg.retreat_height), abs=2e-3)
    # block 1 still 6 cm from its goal: the stage is open, rising pays nothing (only the reach cost)
    away = GOALS + np.array([[0.0, 0.0, 0.0], [0.06, 0.0, 0.0]])
    assert reward(0.03, objects=away) < reward(0.0, objects=away)
    off = StagedRewardConfig()
    assert reward(0.03, c=off) <= reward(0.0, c=off)


def test_dropping_an_object_is_penalised_setting_it_down_is_not() -> None:
    cfg = StagedRewardConfig()
    objects = np.array([[0.5, 0.0, 0.025], [0.5, 0.0, 0.09]])
    tcp = np.array([0.5, 0.0, 0.09])
    fall = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -0.6]])  # block 1 falls at 0.6 m/s

    def cost(width: float, v: np.ndarray | None = fall, c: StagedRewardConfig = cfg) -> float:
        still = staged_reward(objects, tcp, np.array(width), GOALS, c, objects_linvel=np.zeros((2, 3)))
        moving = staged_reward(objects, tcp, np.array(width), GOALS, c, objects_linvel=v)
        return float(still - moving)

    # released (fingers wide open) while falling: q * (0.6 - 0.2), less the gate's 5 % leak
    assert cost(0.08) == pytest.approx(cfg.drop_weight * (0.6 - cfg.drop_speed), rel=0.05)
    # gripped (the twin's fingers hold a 5 cm block at 47 mm) and lowered fast: under 5 % of it
    # (the set-down term, which charges exactly this near the goal height, switched off)
    assert cost(0.047, c=StagedRewardConfig(setdown_weight=0.0)) < 0.05 * cost(0.08)
    # settling at 0.1 m/s after a release from rest on the support: inside the dead band
    assert cost(0.08, v=fall / 6.0) == 0.0
    assert cost(0.08, v=None) == 0.0
    assert cost(0.08, c=StagedRewardConfig(drop_weight=0.0, setdown_weight=0.0)) == 0.0


def test_objects_keep_clear_of_the_shelf_boards() -> None:
    """A board 9 x 20 cm, top at z = 0.2 m: a block resting on it costs nothing; one scraping
    its front edge (1 cm below the top, 1 cm in) costs ``obstacle_weight`` times the overlap."""
    cfg = StagedRewardConfig()
    board = np.array([[0.635, 0.2, 0.2 - 0.0075, 0.045, 0.1, 0.0075]])
    goals = np.array([[0.635, 0.2, 0.225]])
    tcp = np.array([0.5, 0.0, 0.3])

    def cost(obj: list[float]) -> float:
        o = np.array([obj])
        return float(staged_reward(o, tcp, np.array(0.0), goals, cfg)
                     - staged_reward(o, tcp, np.array(0.0), goals, cfg, obstacles=board))

    assert cost([0.635, 0.2, 0.225]) == pytest.approx(0.0, abs=1e-9)  # resting on the board
    assert cost([0.40, 0.0, 0.025]) == 0.0  # on the table, far away
    # front edge at x = 0.59: block centre 1.5 cm in front of it (x overlap 0.025 + 0.045 + 0.01
    # - 0.06 = 0.02 m), its top at 0.19 m, 5 mm above the board's underside (z overlap 0.005 m)
    scrape = cost([0.575, 0.2, 0.165])
    assert scrape == pytest.approx(cfg.obstacle_weight * 0.005, rel=1e-9)
    assert cost([0.575, 0.2, 0.21]) > scrape  # further up into the board: a larger overlap


def test_bad_config() -> None:
    with pytest.raises(ConfigError, match="hand_weight"):
        StagedRewardConfig(hand_weight=-1.0)
    with pytest.raises(ConfigError, match="goals must have shape"):
        staged_reward(np.zeros((2, 3)), np.zeros(3), np.array(0.0), np.zeros((3, 3)))


def test_transfer_penalty_charges_a_tipped_block_not_a_held_one() -> None:
    """A free block turning at 5 rad/s costs tumble_weight * (5 - 1) = 1.2; the same spin
    between the fingers (a grasp settling it) costs under 5 % of that; below 1 rad/s nothing."""
    from franka_icem.tasks.staged_reward import StagedRewardConfig, transfer_penalty

    cfg = StagedRewardConfig(hand_weight=0.0, push_weight=0.0, drop_weight=0.0)
    block = np.array([[[0.5, 0.0, 0.025]]])
    far_tcp, at_tcp = np.array([[0.5, 0.2, 0.2]]), np.array([[0.5, 0.0, 0.025]])
    spin = np.array([[[5.0, 0.0, 0.0]]])
    width = np.array([0.08])
    free = transfer_penalty(block, far_tcp, width, cfg, objects_angvel=spin)
    np.testing.assert_allclose(free, 0.3 * 4.0, rtol=1e-6)
    held = transfer_penalty(block, at_tcp, width, cfg, objects_angvel=spin)
    assert float(held[0]) < 0.05 * float(free[0])
    slow = transfer_penalty(block, far_tcp, width, cfg, objects_angvel=0.1 * spin)
    assert float(slow[0]) == 0.0


def test_a_finger_on_an_object_it_does_not_grasp_is_penalised() -> None:
    """Stack seed 6's trap: the open hand beside block 0 with one finger on its top edge (TCP
    26 mm off in y, 30 mm above the block's centre) costs ``finger_weight`` per metre of
    overlap; the same hand centred over the block, fingers either side, and the hand closed on
    it (the block between the fingers) cost nothing."""
    from franka_icem.tasks.staged_reward import finger_overlap

    objects = np.array([[0.58, 0.086, 0.025], [0.4, -0.1, 0.025]])
    on_edge = finger_overlap(objects, np.array([0.562, 0.06, 0.054]), np.array(0.08))
    assert on_edge > 0.002
    off = StagedRewardConfig(finger_weight=0.0)
    assert (reward(objects.tolist(), [0.562, 0.06, 0.054], 0.08, off)
            - reward(objects.tolist(), [0.562, 0.06, 0.054], 0.08)) == pytest.approx(50.0 * on_edge)
    assert finger_overlap(objects, np.array([0.58, 0.086, 0.03]), np.array(0.08)) == 0.0  # around it
    assert finger_overlap(objects, np.array([0.58, 0.086, 0.027]), np.array(0.05)) < 1e-4  # grasped


@pytest.mark.parametrize("far", [[0.33, -0.3, 0.025], [0.68, -0.3, 0.025], [0.33, 0.3, 0.025]])
def test_placing_block_0_pays_even_with_block_1_at_the_far_end_of_the_workspace(far: list[float]) -> None:
    """shelf2's cliff: block 1 on the table at a corner of the twins' workspace, its goal on the
    top board (0.225 m), the hand at the placed block 0: opening block 1's stage (its distance,
    its carry-height shortfall at weight 5 and the reach to it) must cost less than the far
    penalty it replaces, so that setting block 0 on its goal beats hovering 5 cm above it."""
    goals = np.array([[0.455, 0.25, 0.085], [0.635, 0.25, 0.225]])
    hover = staged_reward(np.array([[0.455, 0.25, 0.135], far]), np.array([0.455, 0.25, 0.135]),
                          np.array(0.05), goals)
    placed = staged_reward(np.array([[0.455, 0.25, 0.085], far]), np.array([0.455, 0.25, 0.085]),
                           np.array(0.05), goals)
    assert placed > hover
    cliff = StagedRewardConfig(far_penalty=1.0)  # the old default: placing lowered the reward
    assert staged_reward(np.array([[0.455, 0.25, 0.085], far]), np.array([0.455, 0.25, 0.085]),
                         np.array(0.05), goals, cliff) < staged_reward(
        np.array([[0.455, 0.25, 0.135], far]), np.array([0.455, 0.25, 0.135]), np.array(0.05), goals, cliff)
