"""The Franka Hand used by the twin gripper.

:func:`twin_hand_spec` is the one place the twin gets its hand from: our FR3 model's standalone
hand (``robots/fr3/hand.xml`` via :func:`franka_icem.robot.hand_spec`). In its world body it has
the body ``fr3_hand`` (origin at the flange mount, z along the approach direction), the fingers
on slide joints ``fr3_finger_joint1/2`` (0 to 0.04 m each, opening along the hand's y axis), the
site ``tcp`` 0.1034 m along z and the position actuator ``fr3_gripper`` whose control is the
opening width [m]. :func:`franka_icem.twin.builder.build_twin_spec` mounts it on the slides and
replaces the finger servo's gains and damping by the twin's (see ``PhysicsConfig``).
"""

from __future__ import annotations

import mujoco

__all__ = ["FINGER_MAX", "HAND_BODY", "HAND_TCP_OFFSET", "twin_hand_spec"]

HAND_BODY = "fr3_hand"
HAND_TCP_OFFSET = 0.1034
"""Distance [m] of the TCP from the hand frame along its z axis (Franka Hand)."""
FINGER_MAX = 0.04
"""Stroke of each finger [m]."""


def twin_hand_spec() -> mujoco.MjSpec:
    """A fresh spec of the Franka Hand for the twin (our FR3 model's standalone hand)."""
    from franka_icem.robot import hand_spec

    spec: mujoco.MjSpec = hand_spec()
    return spec
