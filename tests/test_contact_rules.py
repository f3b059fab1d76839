"""The shared contact and clearance rules, seen from the twin (ContactMonitor) and the plan."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from franka_icem.contact_rules import CLEARANCE, MIN_CONTACT_FORCE, PUSHING_TASKS, SETTLE_TIME
from franka_icem.errors import ConfigError
from franka_icem.ik.config import IKConfig
from franka_icem.replay.config import ReplayConfig
from franka_icem.twin.config import default_twin
from franka_icem.twin.contact_monitor import ContactMonitor
from franka_icem.twin.env import TwinEnv
from franka_icem.validation.config import ValidationConfig


def test_one_definition_everywhere() -> None:
    """The validator, the IK and the FR3 replay read their defaults from the one module."""
    assert ValidationConfig().obstacle_clearance == CLEARANCE == IKConfig().collision_margin
    rc = ReplayConfig()
    assert rc.pushing_tasks == PUSHING_TASKS and rc.min_contact_force == MIN_CONTACT_FORCE
    assert rc.settle_time == SETTLE_TIME


def _place_hand(env: TwinEnv, tcp: np.ndarray) -> None:
    d = env.data
    d.qpos[env.slide_qpos_idx] = tcp
    d.act[env.slide_act_idx] = tcp
    d.qvel[:] = 0.0
    mujoco.mj_forward(env.model, d)


def test_housing_inside_the_clearance_of_a_block_fails_the_rule() -> None:
    env = TwinEnv(default_twin("stack"))
    ep = env.reset(0)
    mon = ContactMonitor(env.model, "stack", 2)
    assert mon.update(env.data, 0) == np.inf  # nothing near at the start
    block = ep.object_start[0, :3]
    _place_hand(env, block + np.array([0.0, 0.0, 0.03]))  # fingers around it, housing 41 mm above
    assert 0.03 < mon.update(env.data, 1) < 0.05 and mon.record().passed
    _place_hand(env, block + np.array([0.0, 0.0, -0.008]))  # housing 3.4 mm above the block's top
    d = mon.update(env.data, 2)
    assert 0.0 < d < CLEARANCE
    rec = mon.record()
    assert not rec.passed and rec.step == 2 and rec.object_index == 0
    assert "below the 5 mm clearance" in rec.describe()
    # a held object is not an obstacle of the hand that holds it
    held = ContactMonitor(env.model, "stack", 2)
    held.update(env.data, 2, held=np.array([True, False]))
    assert held.record().passed


def test_a_finger_pushing_a_block_outside_a_grasp_fails_the_rule() -> None:
    """A finger driven into a block's side (the block not between the fingers) is unplanned
    contact, as on the FR3; in a pushing task it is the task."""
    cfg = default_twin("stack")
    env = TwinEnv(cfg)
    ep = env.reset(0)
    block = ep.object_start[0, :3]
    # beside the block along y, a finger facing it, then drive into it
    _place_hand(env, block + np.array([0.0, -0.075, 0.0]))
    mon = ContactMonitor(env.model, "stack", 2)
    for k in range(15):
        env.step(np.array([0.0, 0.5, 0.0, 1.0]), after_substep=lambda data, k=k: mon.update(data, k))
    rec = mon.record()  # no hand call, so no grasp window
    assert rec.finger_contacts > 0 and rec.finger_object == 0 and not rec.passed
    assert "a finger touched object0 outside a grasp" in rec.describe()
    first = rec.finger_step
    # inside a window of that object (it is grasped later) the same touches are allowed
    assert mon.record([(0, 0, 20)]).passed
    assert not mon.record([(1, 0, 20)]).passed  # a window of another object does not help
    assert mon.record([(0, 0, first - 1)]).finger_step == first


def test_grasp_windows_follow_the_replay_rule() -> None:
    """From the approach (the previous hand call) to the next hand call after the opening."""
    from franka_icem.contact_rules import HandEvent, grasp_windows

    events = [HandEvent(10, closes=True, opens=False, target=0), HandEvent(30, closes=False, opens=True),
              HandEvent(50, closes=True, opens=False, target=1), HandEvent(70, closes=False, opens=True)]
    # the second window starts with the approach after the first opening (the replay's rule)
    assert grasp_windows(events, 90) == [(0, 0, 50), (1, 30, 90)]
    # a close on nothing opens no window; a close before any opening ends the window there
    assert grasp_windows([HandEvent(5, True, False, None)], 20) == []
    two = [HandEvent(5, True, False, 0), HandEvent(9, True, False, 1)]
    assert grasp_windows(two, 20) == [(0, 0, 9), (1, 5, 20)]


@pytest.mark.parametrize("task", PUSHING_TASKS)
def test_pushing_tasks_are_exempt(task: str) -> None:
    env = TwinEnv(default_twin(task))
    env.reset(0)
    mon = ContactMonitor(env.model, task, 1)
    assert mon.update(env.data, 0) == np.inf and mon.record().passed and mon.record().exempt


@pytest.mark.slow
@pytest.mark.parametrize("brake", [False, True])
def test_a_twin_plan_with_a_housing_contact_is_not_a_twin_success(brake: bool) -> None:
    """The scripted stack, and then a careless last move: the open hand goes down over the tower
    as if to press on the top block (13 mm below its centre). Without the twin's housing brake
    (``housing_clearance = 0``) the housing presses on the block; the task's own success test
    still holds, but the FR3 judge fails such contact, so the twin's verdict does too. With the
    brake (the default) the same move stops the housing above its 5 mm clearance."""
    import dataclasses

    from franka_icem.plan_task import TwinRun
    from franka_icem.tasks import get_task
    from franka_icem.tasks.scripted import OPEN, PickPlacePolicy

    cfg = default_twin("stack")
    if not brake:
        cfg = dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, housing_clearance=0.0))
    env = TwinEnv(cfg)
    episode = env.reset(0)
    twin = TwinRun(env, get_task("stack"), episode)
    policy = PickPlacePolicy(env.cfg, episode)
    for _ in range(400):
        twin.step(policy(env.state()))
        if twin.is_success() and policy.index >= episode.n_objects:
            break
    assert twin.is_success() and twin.verdict().passed, twin.verdict().describe()
    top = env.state().objects_pos[1]
    for _ in range(50):
        twin.step(policy.move(env.tcp, top - np.array([0.0, 0.0, 0.013]), OPEN))
    twin.come_to_rest(OPEN, 0.5)
    assert twin.is_success()  # the task's own test is fooled either way
    verdict = twin.verdict()
    if brake:
        assert verdict.passed and verdict.distance > CLEARANCE, verdict.describe()
        assert not twin.failed()
    else:
        assert not verdict.passed and verdict.distance < 0.0 and verdict.object_index == 1, verdict.describe()
        assert twin.failed()  # final: MPC stops here rather than plan on


def test_confirm_success_judges_at_rest_and_restores_the_twin() -> None:
    """``TwinRun.confirm_success`` (what MPC asks before it stops) brings the twin to rest, judges
    it like the plan's end, and then restores the twin and its records exactly: a block that
    stands on the tower is confirmed, one that overhangs it by more than half its size (and so
    tips off) is not."""
    from franka_icem.plan_task import TwinRun
    from franka_icem.tasks import get_task
    from franka_icem.tasks.scripted import PickPlacePolicy

    env = TwinEnv(default_twin("stack"))
    episode = env.reset(0)
    twin = TwinRun(env, get_task("stack"), episode, rest_time=0.5)
    policy = PickPlacePolicy(env.cfg, episode)
    for _ in range(400):
        twin.step(policy(env.state()))
        if twin.is_success() and policy.index >= episode.n_objects:
            break
    assert twin.is_success()
    before = (env.get_state(), len(twin.tcp), len(twin.applied), len(twin.hand_events),
              twin.contacts.snapshot(), list(twin.contacts.finger_touches))
    assert twin.confirm_success()
    after = (env.get_state(), len(twin.tcp), len(twin.applied), len(twin.hand_events),
             twin.contacts.snapshot(), list(twin.contacts.finger_touches))
    np.testing.assert_array_equal(before[0], after[0])
    assert before[1:] == after[1:]

    # the top block moved 32 mm sideways, at rest: within the 50 mm of success, but its centre
    # of mass is beyond the lower block's edge
    d = env.data
    d.qpos[env.object_qpos_idx[1, 0]] += 0.032
    mujoco.mj_forward(env.model, d)
    assert twin.is_success()
    state = env.get_state()
    assert not twin.confirm_success()
    np.testing.assert_array_equal(env.get_state(), state)
    assert twin.is_success()


def test_confirm_success_can_keep_a_margin_inside_the_threshold() -> None:
    """With ``success_margin`` MPC stops only when every object lies within the threshold less
    the margin once at rest (pick_and_place seed 1 stopped 49.9 mm from its goal in the twin and
    ended 55.3 mm off on the FR3); the plan's own success test is unchanged, and the default is
    no margin."""
    import dataclasses

    from franka_icem.plan_task import TaskPlanConfig, TwinRun
    from franka_icem.tasks import get_task

    env = TwinEnv(default_twin("pick_and_place"))
    episode = env.reset(0)
    task = get_task("pick_and_place")
    d = env.data
    goals = episode.goals.copy()
    goals[0, 2] = 0.025  # a goal on the table, so the block at rest can sit beside it
    episode = dataclasses.replace(episode, goals=goals)

    def place(offset: float) -> None:  # the block on the table, `offset` from its goal in x
        d.qpos[env.object_qpos_idx[0, :3]] = [goals[0, 0] + offset, goals[0, 1], 0.025]
        d.qvel[:] = 0.0
        mujoco.mj_forward(env.model, d)

    for offset, confirmed in ((0.045, False), (0.035, True)):
        place(offset)
        twin = TwinRun(env, task, episode, rest_time=0.5, success_margin=0.01)
        assert twin.is_success()  # inside the 50 mm threshold either way
        assert twin.confirm_success() is confirmed
    place(0.045)
    assert TwinRun(env, task, episode, rest_time=0.5).confirm_success()  # no margin: 45 mm passes
    assert TaskPlanConfig(task="shelf2").resolved().success_margin == 0.0
    with pytest.raises(ConfigError, match="success_margin"):
        TaskPlanConfig(task="stack", success_margin=0.06).resolved()
