"""Scripted (oracle) policies that solve each task in the twin from the true state.

They exist to prove that the geometry, the physics and the success tests of every task fit
together (tests/test_scripted_policies.py), and as a reference for what a planner should achieve.
Each policy is a small state machine over the :class:`~franka_icem.tasks.base.StateBatch` of the
current state (leading shape ``()``) and returns a Fetch action in [-1, 1]^4.

- reach: move the TCP to the goal.
- push: get behind the block on the line to the goal (lift over it if needed), then push it
  along the line, correcting sideways.
- slide: push the puck towards the goal and let go once its speed carries it to the goal on the
  table's friction (``v^2 = 2 mu g d``).
- pick_and_place, stack, stack3, shelf1, shelf2: for each object in turn: over it, down, close,
  lift to a travel height above every obstacle, over the goal, down, open, up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode, StateBatch

if TYPE_CHECKING:
    from franka_icem.scene.config import TwinConfig

__all__ = ["PickPlacePolicy", "PushPolicy", "ReachPolicy", "ScriptedPolicy", "SlidePolicy",
           "scripted_policy"]

Array = NDArray[np.float64]

GRAVITY = 9.81
CLOSED_FINGERS_HALF = (0.011, 0.0265)
"""Half extents [m] in base x and y of the Franka Hand's closed fingers (our FR3 model's hand,
pointing down): the pushing surface."""
OPEN = 1.0
CLOSE = -1.0
BRAKE_FRACTION = 0.7
"""Fraction of the twin's TCP acceleration bound the scripted policies brake with."""


class ScriptedPolicy:
    """Base: turns a TCP target into a Fetch action.

    Args:
        cfg: the twin description (workspace, action scale, geometry).
        episode: the episode to solve.
    """

    def __init__(self, cfg: TwinConfig, episode: Episode) -> None:
        self.cfg = cfg
        self.episode = episode
        self.scale = cfg.physics.action_scale
        self.dt = cfg.physics.control_dt
        self.low = np.array(cfg.gripper.bounds_low)
        self.high = np.array(cfg.gripper.bounds_high)
        # with the twin's TCP limits, ask for no more speed than lets the TCP stop at the target
        self.brake_accel = (BRAKE_FRACTION * np.array(cfg.physics.tcp_max_accel)
                            if cfg.physics.tcp_limits else None)

    def move(self, tcp: Array, target: Array, grip: float, max_step: float = 1.0) -> Array:
        """Action that moves the TCP towards ``target`` (clipped to the workspace)."""
        target = np.clip(target, self.low, self.high)
        delta = target - tcp
        if self.brake_accel is not None:
            # half the gap per step: the servo lags its commanded velocity by about a third of
            # a step, so asking for the whole gap overshoots
            speed = np.minimum(0.5 * np.abs(delta) / self.dt, np.sqrt(2.0 * self.brake_accel * np.abs(delta)))
            delta = np.sign(delta) * speed * self.dt
        a = np.clip(delta / self.scale, -max_step, max_step)
        return np.array([a[0], a[1], a[2], grip])

    def __call__(self, state: StateBatch) -> Array:
        """The action for the current state."""
        raise NotImplementedError


class ReachPolicy(ScriptedPolicy):
    """Move the TCP straight to the goal."""

    def __call__(self, state: StateBatch) -> Array:
        return self.move(state.tcp, self.episode.goals[0], CLOSE)


class PushPolicy(ScriptedPolicy):
    """Push object 0 along the table to its goal with closed fingers."""

    push_height = 0.02
    """TCP height [m] above the object's bottom while pushing."""
    clearance = 0.05
    """Extra height [m] above the object when moving over it to get behind it."""

    def __init__(self, cfg: TwinConfig, episode: Episode) -> None:
        super().__init__(cfg, episode)
        self.size = episode.object_size[0]
        self.is_puck = cfg.objects[0].shape == "cylinder"
        self.bottom = cfg.table.top_z

    def offset(self, u: Array, gap: float = 0.008) -> float:
        """Distance [m] of the TCP behind the object centre along ``u`` so that the closed
        fingers stand ``gap`` off the object (support functions of object and fingers)."""
        obj = (0.5 * self.size[0] if self.is_puck
               else 0.5 * (abs(u[0]) * self.size[0] + abs(u[1]) * self.size[1]))
        fingers = abs(u[0]) * CLOSED_FINGERS_HALF[0] + abs(u[1]) * CLOSED_FINGERS_HALF[1]
        return float(obj + fingers + gap)

    def direction(self, obj_xy: Array, goal_xy: Array) -> tuple[Array, float]:
        delta = goal_xy - obj_xy
        dist = float(np.linalg.norm(delta))
        return (delta / dist if dist > 1e-9 else np.array([1.0, 0.0])), dist

    def __call__(self, state: StateBatch) -> Array:
        obj = state.objects_pos[0]
        goal = self.episode.goals[0]
        tcp = state.tcp
        u, dist = self.direction(obj[:2], goal[:2])
        z_push = self.bottom + self.push_height
        rel = tcp[:2] - obj[:2]
        along = float(rel @ u)
        lateral = float(rel @ np.array([-u[1], u[0]]))
        off = self.offset(u)
        if along < -0.5 * off and abs(lateral) < 0.012 and tcp[2] < z_push + 0.01:
            step = min(dist, 0.5 * self.scale)
            target_xy = tcp[:2] + u * step - np.array([-u[1], u[0]]) * lateral * 0.5
            return self.move(tcp, np.array([target_xy[0], target_xy[1], z_push]), CLOSE)
        return self.approach(state, obj[:2] - u * off)

    def approach(self, state: StateBatch, behind: Array) -> Array:
        """Action that brings the TCP down to pushing height at ``behind`` (2,) without touching
        the object on the way (over it if it is in between)."""
        tcp = state.tcp
        obj = state.objects_pos[0]
        z_push = self.bottom + self.push_height
        z_over = self.bottom + self.episode.object_size[0, 2] + self.clearance
        if np.linalg.norm(tcp[:2] - behind) > 0.01:
            rel = tcp[:2] - obj[:2]
            if tcp[2] < z_over - 0.01 and np.linalg.norm(rel) < 0.5 * float(np.max(self.size[:2])) + 0.06:
                return self.move(tcp, np.array([tcp[0], tcp[1], z_over]), CLOSE)
            return self.move(tcp, np.array([behind[0], behind[1], max(tcp[2], z_push)]), CLOSE)
        return self.move(tcp, np.array([behind[0], behind[1], z_push]), CLOSE)


class SlidePolicy(PushPolicy):
    """Push the puck towards the goal and let go when it will coast to the goal.

    Once behind the puck, the gripper accelerates softly along the puck-to-goal line (the pads'
    friction makes the puck follow the pusher's direction of motion), steering against the
    puck's heading error, and stops when the puck's speed ``v`` brings it closest to the goal on
    the table's friction (coasting distance ``v^2 / (2 mu g)``, ``mu`` the larger of the table's
    and the puck's friction, MuJoCo's rule), comparing a release now with one a step later; or
    when it reaches the workspace edge. Speed and heading come from the puck's displacement over
    the last control step, which is smoother than its contact-jittered velocity.
    """

    ramp = 0.1
    """Increase of the along-line action per control step (a soft start, no impact)."""
    steer_gain = 0.5
    """Heading correction: pusher direction = line + gain * (line - puck heading)."""

    def __init__(self, cfg: TwinConfig, episode: Episode) -> None:
        super().__init__(cfg, episode)
        mu = max(cfg.table.friction, cfg.objects[0].friction)
        self.decel = mu * GRAVITY
        self.released = False
        self.a_along = 0.0
        self.trace: list[Array] = []

    def __call__(self, state: StateBatch) -> Array:
        obj = state.objects_pos[0]
        goal = self.episode.goals[0]
        tcp = state.tcp
        if self.released:  # stop, then back off slowly
            return self.move(tcp, np.array([tcp[0] - 0.01, tcp[1], tcp[2] + 0.01]), CLOSE, max_step=0.2)
        u, dist = self.direction(obj[:2], goal[:2])
        rel = tcp[:2] - obj[:2]
        along = float(rel @ u)
        lateral = float(rel @ np.array([-u[1], u[0]]))
        off = self.offset(u, gap=0.01)  # the soft start closes the gap
        in_position = (along < -0.5 * off and abs(lateral) < 0.008
                       and abs(tcp[2] - (self.bottom + self.push_height)) < 0.004
                       and np.linalg.norm(state.tcp_vel) < 0.05)
        if not self.trace and not in_position:
            return self.approach(state, obj[:2] - u * off)
        self.trace.append(obj[:2].copy())
        dt = self.cfg.physics.control_dt
        if len(self.trace) >= 3:
            step = self.trace[-1] - self.trace[-2]
            v = float(np.linalg.norm(step)) / dt
            v_prev = float(np.linalg.norm(self.trace[-2] - self.trace[-3])) / dt
            v_next = v + max(v - v_prev, 0.0)
            over_now = v * v / (2.0 * self.decel) - dist
            over_next = v_next * v_next / (2.0 * self.decel) - (dist - v * dt)
            if over_now >= -0.005 or abs(over_now) <= abs(over_next):
                self.released = True
                return self.move(tcp, tcp, CLOSE)
            if v > 0.05:
                heading = step / np.linalg.norm(step)
                steer = u + self.steer_gain * (u - heading)
                u = steer / np.linalg.norm(steer)
        else:
            v = 0.0
        if np.any(tcp[:2] + u * 0.01 > self.high[:2]) or np.any(tcp[:2] + u * 0.01 < self.low[:2]):
            self.released = True
            return self.move(tcp, tcp, CLOSE)
        self.a_along = min(1.0, self.a_along + self.ramp)
        a_xy = u * self.a_along
        z_err = (self.bottom + self.push_height - tcp[2]) / self.scale
        return np.array([a_xy[0], a_xy[1], np.clip(z_err, -1, 1), CLOSE])


@dataclass
class _Phase:
    name: str
    steps: int = 0


class PickPlacePolicy(ScriptedPolicy):
    """Pick every object in turn (object 0 first) and put it at its goal."""

    hold_steps = 3
    """Control steps the fingers are given to close or open (they take about two)."""
    tolerance = 0.006
    """TCP position error [m] at which a motion phase ends."""

    def __init__(self, cfg: TwinConfig, episode: Episode, release_at_goal: bool = True,
                 grasp_depth: float | None = None) -> None:
        super().__init__(cfg, episode)
        self.release_at_goal = release_at_goal
        self.grasp_depth = grasp_depth
        """[m] grasp this far below the object's centre (None: the default, at about its centre);
        tests use it to make a careless grasp."""
        self.index = 0
        self.phase = _Phase("over_object")
        obstacles = [cfg.table.top_z]
        if cfg.shelf is not None:
            obstacles += [layer.top_z for layer in cfg.shelf.layers]
        obstacles += list(episode.goals[:, 2] + 0.5 * episode.object_size[:, 2])
        tallest = float(np.max(episode.object_size[:, 2])) if episode.n_objects else 0.0
        self.travel_z = min(max(obstacles) + tallest + 0.04, float(self.high[2]))

    def _next(self, name: str) -> None:
        self.phase = _Phase(name)

    def __call__(self, state: StateBatch) -> Array:
        tcp = state.tcp
        if self.index >= self.episode.n_objects:
            return self.move(tcp, np.array([tcp[0], tcp[1], self.travel_z]), OPEN)
        obj = state.objects_pos[self.index]
        goal = self.episode.goals[self.index]
        half_h = 0.5 * self.episode.object_size[self.index, 2]
        grasp_z = obj[2] + min(0.0, 0.5 * half_h - 0.01)  # a little below the centre
        if self.grasp_depth is not None:
            grasp_z = obj[2] - self.grasp_depth
        p = self.phase
        p.steps += 1
        if p.name == "over_object":  # keep the height (never lower than just over the object)
            z = max(float(tcp[2]), obj[2] + half_h + 0.03)
            if np.linalg.norm(tcp[:2] - obj[:2]) < self.tolerance:
                self._next("down")
            return self.move(tcp, np.array([obj[0], obj[1], z]), OPEN)
        if p.name == "down":
            target = np.array([obj[0], obj[1], grasp_z])
            if np.linalg.norm(tcp - target) < self.tolerance:
                self._next("close")
            return self.move(tcp, target, OPEN)
        if p.name == "close":
            if p.steps >= self.hold_steps:
                self._next("lift")
            return self.move(tcp, np.array([obj[0], obj[1], grasp_z]), CLOSE)
        if p.name == "lift":
            target = np.array([tcp[0], tcp[1], self.travel_z])
            if abs(tcp[2] - self.travel_z) < self.tolerance:
                self._next("over_goal")
            return self.move(tcp, target, CLOSE)
        # the TCP holds the object at its grasp offset
        offset = obj[2] - tcp[2]
        place = np.array([goal[0], goal[1], goal[2] - offset + 0.002])
        if p.name == "over_goal":
            target = np.array([goal[0], goal[1], self.travel_z])
            if np.linalg.norm(tcp[:2] - goal[:2]) < 0.5 * self.tolerance:
                self._next("place")
            return self.move(tcp, target, CLOSE)
        if p.name == "place":
            if np.linalg.norm(tcp - place) < 0.5 * self.tolerance and p.steps > 3:
                if not self.release_at_goal:
                    return self.move(tcp, place, CLOSE)
                self._next("open")
            return self.move(tcp, place, CLOSE, max_step=0.5)
        if p.name == "open":
            if p.steps >= self.hold_steps:
                self._next("retreat")
            return self.move(tcp, tcp, OPEN)
        if p.name == "retreat":
            target = np.array([tcp[0], tcp[1], self.travel_z])
            if abs(tcp[2] - self.travel_z) < self.tolerance:
                self.index += 1
                self._next("over_object")
            return self.move(tcp, target, OPEN)
        raise ConfigError(f"unknown phase {p.name!r}")  # pragma: no cover


def scripted_policy(task_name: str, cfg: TwinConfig, episode: Episode) -> ScriptedPolicy:
    """The scripted policy of a task.

    Raises:
        ConfigError: for an unknown task name.
    """
    if task_name == "reach":
        return ReachPolicy(cfg, episode)
    if task_name == "push":
        return PushPolicy(cfg, episode)
    if task_name == "slide":
        return SlidePolicy(cfg, episode)
    if task_name == "pick_and_place":
        in_air = bool(episode.goals[0, 2] > cfg.table.top_z + 0.5 * episode.object_size[0, 2] + 1e-3)
        return PickPlacePolicy(cfg, episode, release_at_goal=not in_air)
    if task_name in ("stack", "stack3", "shelf1", "shelf2"):
        return PickPlacePolicy(cfg, episode)
    from franka_icem.tasks import check_task_name

    check_task_name(task_name)
    raise ConfigError(f"no scripted policy for task {task_name!r}")
