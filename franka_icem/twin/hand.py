"""The Franka Hand used by the twin gripper.

:func:`twin_hand_spec` is the one place the twin gets its hand from. It returns our FR3 model's
standalone hand (``franka_icem.robot.hand_spec()``, ``robots/fr3/hand.xml``) when that exists, and
otherwise :func:`placeholder_hand_spec`, a primitive hand with the same dimensions and the same
names. Either has, in its world body, a body ``fr3_hand`` (origin at the flange mount, z along the
approach direction), fingers on slide joints ``fr3_finger_joint1/2`` (0 to 0.04 m each, opening
along the hand's y axis), a site ``tcp`` 0.1034 m along z and a position actuator
``fr3_gripper`` whose control is the opening width [m].
"""

from __future__ import annotations

import logging

import mujoco

__all__ = [
    "FINGER_MAX",
    "HAND_BODY",
    "HAND_TCP_OFFSET",
    "placeholder_hand_spec",
    "twin_hand_spec",
]

logger = logging.getLogger(__name__)

HAND_BODY = "fr3_hand"
HAND_TCP_OFFSET = 0.1034
"""Distance [m] of the TCP from the hand frame along its z axis (Franka Hand)."""
FINGER_MAX = 0.04
"""Stroke of each finger [m]."""

# placeholder dimensions [m], close to the Franka Hand's: housing 0.2 x 0.06 x 0.066, fingers
# 0.054 long mounted 0.0584 below the flange, fingertips just past the TCP.
_PALM_HALF = (0.03, 0.1, 0.033)
_FINGER_MOUNT_Z = 0.0584
_FINGER_HALF = (0.01, 0.006, 0.025)
_FINGER_CENTER_Z = 0.027
_HAND_MASS = 0.73
_FINGER_MASS = 0.015


def placeholder_hand_spec() -> mujoco.MjSpec:
    """A primitive Franka Hand with the standalone hand's names and dimensions.

    The finger pads are boxes whose inner faces lie at ``y = +q1`` and ``y = -q2``, so the opening
    width equals ``q1 + q2``; a fixed tendon ``fr3_finger_width`` (length ``q1 + q2``) carries the
    position actuator ``fr3_gripper`` and a joint equality keeps the fingers symmetric, as the
    real hand's mechanism does.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "fr3_hand_placeholder"
    hand = spec.worldbody.add_body(name=HAND_BODY)
    hand.add_geom(
        name="fr3_hand_palm",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(_PALM_HALF),
        pos=[0.0, 0.0, _PALM_HALF[2]],
        mass=_HAND_MASS,
        rgba=[0.92, 0.92, 0.92, 1.0],
    )
    hand.add_site(name="tcp", pos=[0.0, 0.0, HAND_TCP_OFFSET], size=[0.004, 0.0, 0.0],
                  rgba=[1.0, 0.3, 0.0, 1.0])
    for k, sign in ((1, 1.0), (2, -1.0)):
        finger = hand.add_body(name=f"fr3_finger{k}", pos=[0.0, 0.0, _FINGER_MOUNT_Z])
        finger.add_joint(
            name=f"fr3_finger_joint{k}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, sign, 0.0],
            range=[0.0, FINGER_MAX],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=2.0,
            armature=0.1,
        )
        finger.add_geom(
            name=f"fr3_finger{k}_pad",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(_FINGER_HALF),
            pos=[0.0, sign * _FINGER_HALF[1], _FINGER_CENTER_Z],
            mass=_FINGER_MASS,
            friction=[1.0, 0.005, 0.0001],
            rgba=[0.25, 0.25, 0.25, 1.0],
        )
    width = spec.add_tendon(name="fr3_finger_width")
    width.wrap_joint("fr3_finger_joint1", 1.0)
    width.wrap_joint("fr3_finger_joint2", 1.0)
    spec.add_equality(
        name="fr3_finger_coupling",
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1="fr3_finger_joint1",
        name2="fr3_finger_joint2",
        data=[0.0, 1.0, 0.0, 0.0, 0.0] + [0.0] * 7,
    )
    act = spec.add_actuator(name="fr3_gripper", target="fr3_finger_width",
                            trntype=mujoco.mjtTrn.mjTRN_TENDON)
    act.set_to_position(kp=1000.0, kv=20.0)
    act.ctrlrange = [0.0, 2 * FINGER_MAX]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-30.0, 30.0]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec


def twin_hand_spec() -> mujoco.MjSpec:
    """The hand the twin uses: our model's standalone hand if available, else the placeholder."""
    try:
        from franka_icem.robot import hand_spec  # type: ignore[attr-defined,unused-ignore]
    except ImportError:
        logger.debug("franka_icem.robot.hand_spec not available; using the placeholder hand")
        return placeholder_hand_spec()
    spec: mujoco.MjSpec = hand_spec()
    return spec
