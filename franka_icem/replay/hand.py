"""The Franka Hand's ``move`` and ``grasp`` calls on the simulated width servo.

The FR3 model's hand is one position servo on the finger-width tendon (kp 7000 N/m, force limited,
finger damping such that 70 N moves the fingers at 0.1 m/s). The real hand executes

- ``move(width, speed)``: drive the fingers to ``width`` at ``speed``;
- ``grasp(width, speed, force, epsilon_inner, epsilon_outer)``: close at ``speed`` until the
  fingers are blocked, then squeeze with ``force``; the grasp succeeded when the final opening
  lies in ``(width - epsilon_inner, width + epsilon_outer)``.

:class:`HandModel` reproduces this: the width command starts at the fingers' current opening and
ramps towards the target at ``speed`` under the hand's full force limit (so the fingers keep up);
in a grasp the target is fully closed and, from the first step a finger touches something other
than the robot, the servo's force limit drops to the grasp ``force``. The command keeps closing,
so the servo saturates and squeezes with exactly that force, and goes on doing so after the action
(as the real hand holds its grasp) until the next action.
"""

from __future__ import annotations

import mujoco
import numpy as np

from franka_icem.gripper import HAND_MAX_WIDTH, GripperAction
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.replay.fr3_scene import FR3Scene

__all__ = ["HandModel"]


class HandModel:
    """Drives the ``fr3_gripper`` actuator of one replay.

    Args:
        scene: the FR3 scene.
        model: its compiled model (the actuator's force range is changed in place).
        data: the replay's data.
        free_force: [N] force limit while the fingers move freely.
        ramp: ramp the command at the action's speed (True) or jump to the target (False).
    """

    def __init__(self, scene: FR3Scene, model: mujoco.MjModel, data: mujoco.MjData,
                 free_force: float, ramp: bool = True) -> None:
        self.scene = scene
        self.model = model
        self.data = data
        self.free_force = float(free_force)
        self.ramp = ramp
        self.index = scene.gripper_ctrl_idx
        self.command = float(data.ctrl[self.index])
        self.goal = self.command
        self.speed = np.inf
        self.action: GripperAction | None = None
        self.blocked = False
        self._original_range = np.array(model.actuator_forcerange[self.index])
        self._set_force(self.free_force)

    def _set_force(self, force: float) -> None:
        self.model.actuator_forcerange[self.index] = (-force, force)

    def start(self, action: GripperAction) -> None:
        """Begin a Franka Hand call (the previous one ends)."""
        self.action = action
        self.blocked = False
        self.command = self.scene.finger_width(self.data)
        self.speed = action.speed if self.ramp else np.inf
        self.goal = 0.0 if action.kind == "grasp" else float(np.clip(action.width, 0.0, HAND_MAX_WIDTH))
        self._set_force(self.free_force)

    def step(self, finger_blocked: bool) -> None:
        """Advance the command by one 1 ms step.

        Args:
            finger_blocked: whether a finger touched something other than the robot in the last
                step (switches a grasp to its force limit).
        """
        a = self.action
        if a is not None and a.kind == "grasp" and finger_blocked and not self.blocked:
            self.blocked = True
            self._set_force(a.force)
        max_step = self.speed * SAMPLE_PERIOD
        self.command += float(np.clip(self.goal - self.command, -max_step, max_step))
        self.data.ctrl[self.index] = self.command

    def restore(self) -> None:
        """Put the actuator's force range back to the model's (after a replay)."""
        self.model.actuator_forcerange[self.index] = self._original_range
