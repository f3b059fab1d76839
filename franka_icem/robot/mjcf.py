"""MJCF (MuJoCo) files of the FR3 + Franka Hand, generated from :mod:`fr3_description`.

The writer builds the XML tree itself instead of calling ``MjSpec.to_xml()``: MuJoCo's writer
prints 6 significant digits, which turns the hand's -pi/4 yaw into a 1.2e-6 rad error and rounds
the inertias. The text written here is parsed and compiled by MuJoCo in :func:`hand_spec`, in
:func:`franka_icem.robot.load_fr3_model` and in the tests, so it is always valid MJCF.

Model layout (names other stages rely on):

* bodies ``fr3_link0`` .. ``fr3_link7``, ``fr3_hand``, ``fr3_leftfinger``, ``fr3_rightfinger``;
* joints ``fr3_joint1`` .. ``fr3_joint7`` (hinge), ``fr3_finger_joint1/2`` (slide, 0..0.04 m);
* sites ``flange`` (link7, 0.107 m along z) and ``tcp`` (hand, 0.1034 m along z);
* actuators ``fr3_joint1`` .. ``fr3_joint7`` (joint position servos, ctrl [rad]) and
  ``fr3_gripper`` (opening width servo, ctrl [m] in [0, 0.08]);
* tendon ``fr3_gripper_width`` (= finger_joint1 + finger_joint2), equality ``fr3_finger_coupling``;
* default classes ``visual`` (group 2, no contacts) and ``collision`` (group 3); collision geoms
  are named ``<body>_collision<k>``, the finger pads ``fr3_leftfinger_pad`` / ``..._right...``;
* keyframe ``home`` (arm at HOME_Q, gripper open).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING

from franka_icem.robot._xml import fmt, fmt_vec, to_text
from franka_icem.robot.fr3_description import (
    FR3,
    Box,
    Capsule,
    Cylinder,
    FR3Description,
    HandDescription,
    Inertial,
    Link,
    Primitive,
    Sphere,
)

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "COLLISION_GROUP",
    "TIMESTEP",
    "VISUAL_GROUP",
    "fr3_mjcf_text",
    "hand_mjcf_text",
    "hand_spec",
    "scene_mjcf_text",
]

TIMESTEP = 0.001
"""Simulation step [s]: one step per 1 kHz trajectory sample."""
VISUAL_GROUP = 2
"""Geom group of the visual geoms."""
COLLISION_GROUP = 3
"""Geom group of the collision geoms."""

_WHITE = (0.95, 0.95, 0.95, 1.0)
_DARK = (0.22, 0.22, 0.24, 1.0)
_COLLISION_RGBA = (0.55, 0.35, 0.9, 0.4)


def _sub(parent: ET.Element, tag: str, **attrib: str) -> ET.Element:
    return ET.SubElement(parent, tag, attrib)


def _header(root: ET.Element, *, with_option: bool) -> None:
    _sub(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    if with_option:
        _sub(root, "option", timestep=fmt(TIMESTEP), integrator="implicitfast")
    asset = _sub(root, "asset")
    _sub(asset, "material", name="fr3_white", rgba=fmt_vec(_WHITE), specular="0.3", shininess="0.5")
    _sub(asset, "material", name="fr3_dark", rgba=fmt_vec(_DARK), specular="0.3", shininess="0.5")
    _sub(asset, "material", name="fr3_collision", rgba=fmt_vec(_COLLISION_RGBA))
    default = _sub(root, "default")
    visual = _sub(default, "default", **{"class": "visual"})
    _sub(visual, "geom", group=str(VISUAL_GROUP), contype="0", conaffinity="0", material="fr3_white")
    collision = _sub(default, "default", **{"class": "collision"})
    _sub(collision, "geom", group=str(COLLISION_GROUP), material="fr3_collision")


def _inertial(body: ET.Element, inertial: Inertial) -> None:
    _sub(
        body,
        "inertial",
        pos=fmt_vec(inertial.com),
        mass=fmt(inertial.mass),
        fullinertia=fmt_vec(inertial.inertia),
    )


def _geom_attrs(prim: Primitive) -> dict[str, str]:
    if isinstance(prim, Capsule | Cylinder):
        kind = "capsule" if isinstance(prim, Capsule) else "cylinder"
        return {
            "type": kind,
            "fromto": fmt_vec((*prim.start, *prim.end)),
            "size": fmt(prim.radius),
        }
    if isinstance(prim, Box):
        return {"type": "box", "pos": fmt_vec(prim.center), "size": fmt_vec(prim.half_size)}
    if isinstance(prim, Sphere):
        return {"type": "sphere", "pos": fmt_vec(prim.center), "size": fmt(prim.radius)}
    raise TypeError(f"unknown primitive {prim!r}")


def _geoms(body: ET.Element, link: Link, name: str, pad_index: int | None = None,
           pad_friction: float = 1.0) -> None:
    """Visual and collision geoms of ``link`` (named after the body ``name``)."""
    for prim in link.geometry:
        attrs = _geom_attrs(prim)
        if prim.dark:
            attrs["material"] = "fr3_dark"
        _sub(body, "geom", **{"class": "visual"}, **attrs)
    for k, prim in enumerate(link.geometry):
        extra: dict[str, str] = {}
        if k == pad_index:
            geom_name = f"{name}_pad"
            extra = {"friction": fmt_vec((pad_friction, 0.005, 0.0001)), "condim": "4"}
        else:
            geom_name = f"{name}_collision{k}"
        _sub(body, "geom", name=geom_name, **{"class": "collision"}, **_geom_attrs(prim), **extra)


def _quat_about(axis: int, angle: float) -> tuple[float, float, float, float]:
    q = [math.cos(angle / 2), 0.0, 0.0, 0.0]
    q[1 + axis] = math.sin(angle / 2)
    return q[0], q[1], q[2], q[3]


def _hand_body(parent: ET.Element, hand: HandDescription, *, pos: tuple[float, float, float],
               yaw: float, gravcomp: bool) -> ET.Element:
    """The ``fr3_hand`` body with its ``tcp`` site and both fingers."""
    attrs = {"name": hand.hand.name}
    if any(pos):
        attrs["pos"] = fmt_vec(pos)
    if yaw:
        attrs["quat"] = fmt_vec(_quat_about(2, yaw))
    if gravcomp:
        attrs["gravcomp"] = "1"
    body = _sub(parent, "body", **attrs)
    _inertial(body, hand.hand.inertial)
    _geoms(body, hand.hand, hand.hand.name)
    _sub(body, "site", name="tcp", pos=fmt_vec((0.0, 0.0, hand.tcp_offset)), size="0.005",
         rgba="0.9 0.2 0.2 1", group=str(VISUAL_GROUP))
    pad_index = len(hand.finger.geometry) - 1
    for side, (finger_name, joint_name) in enumerate(
        zip(hand.finger_names, hand.finger_joint_names, strict=True)
    ):
        fattrs = {"name": finger_name, "pos": fmt_vec((0.0, 0.0, hand.finger_offset))}
        if side == 1:
            fattrs["quat"] = fmt_vec(_quat_about(2, math.pi))
        if gravcomp:
            fattrs["gravcomp"] = "1"
        finger = _sub(body, "body", **fattrs)
        _inertial(finger, hand.finger.inertial)
        _sub(
            finger,
            "joint",
            name=joint_name,
            type="slide",
            axis="0 1 0",
            range=fmt_vec((0.0, hand.finger_stroke)),
            damping=fmt(hand.finger_damping),
        )
        _geoms(finger, hand.finger, finger_name, pad_index=pad_index, pad_friction=hand.pad_friction)
    return body


def _gripper(root: ET.Element, hand: HandDescription) -> None:
    """Width tendon, finger coupling and the ``fr3_gripper`` actuator."""
    j1, j2 = hand.finger_joint_names
    tendon = _sub(root, "tendon")
    fixed = _sub(tendon, "fixed", name="fr3_gripper_width")
    _sub(fixed, "joint", joint=j1, coef="1")
    _sub(fixed, "joint", joint=j2, coef="1")
    equality = _sub(root, "equality")
    _sub(equality, "joint", name="fr3_finger_coupling", joint1=j1, joint2=j2,
         polycoef="0 1 0 0 0", solref="0.005 1")
    actuator = root.find("actuator")
    if actuator is None:
        actuator = _sub(root, "actuator")
    _sub(
        actuator,
        "position",
        name="fr3_gripper",
        tendon="fr3_gripper_width",
        kp=fmt(hand.gripper_kp),
        kv=fmt(hand.gripper_kv),
        ctrlrange=fmt_vec((0.0, hand.max_width)),
        forcerange=fmt_vec((-hand.grasp_force, hand.grasp_force)),
    )


def _excludes(root: ET.Element, desc: FR3Description, names: set[str]) -> None:
    contact = _sub(root, "contact")
    for pair in desc.disabled_pairs:
        if pair.link1 in names and pair.link2 in names:
            _sub(contact, "exclude", body1=pair.link1, body2=pair.link2)


def fr3_mjcf_text(desc: FR3Description = FR3) -> str:
    """``fr3.xml``: the arm on a fixed base with the Franka Hand.

    The arm joints carry ``actuatorgravcomp`` and every moving body ``gravcomp="1"``: the joint
    servos see gravity already compensated, as the FR3's controller does, and the total joint
    torque (servo + compensation) is clamped to ``tau_max`` through ``actuatorfrcrange``.
    """
    root = ET.Element("mujoco", model=desc.name)
    _header(root, with_option=True)
    world = _sub(root, "worldbody")
    parent = world
    for i, link in enumerate(desc.links):
        attrs = {"name": link.name}
        if i > 0:
            pos, alpha = desc.joints[i - 1].dh.origin()
            if any(pos):
                attrs["pos"] = fmt_vec(pos)
            if alpha:
                attrs["quat"] = fmt_vec(_quat_about(0, alpha))
            attrs["gravcomp"] = "1"
        body = _sub(parent, "body", **attrs)
        _inertial(body, link.inertial)
        if i > 0:
            j = desc.joints[i - 1]
            _sub(
                body,
                "joint",
                name=j.name,
                axis="0 0 1",
                range=fmt_vec((j.q_min, j.q_max)),
                armature=fmt(j.armature),
                damping=fmt(j.damping),
                actuatorfrcrange=fmt_vec((-j.tau_max, j.tau_max)),
                actuatorgravcomp="true",
            )
        _geoms(body, link, link.name)
        parent = body
    _sub(parent, "site", name="flange", pos=fmt_vec((0.0, 0.0, desc.flange_offset)), size="0.005",
         rgba="0.2 0.2 0.9 1", group=str(VISUAL_GROUP))
    _hand_body(parent, desc.hand, pos=(0.0, 0.0, desc.flange_offset), yaw=desc.hand.yaw,
               gravcomp=True)

    actuator = _sub(root, "actuator")
    for j in desc.joints:
        _sub(
            actuator,
            "position",
            name=j.name,
            joint=j.name,
            kp=fmt(j.kp),
            kv=fmt(j.kv),
            ctrlrange=fmt_vec((j.q_min, j.q_max)),
            forcerange=fmt_vec((-j.tau_max, j.tau_max)),
        )
    _gripper(root, desc.hand)
    _excludes(root, desc, set(desc.link_names))
    keyframe = _sub(root, "keyframe")
    hand = desc.hand
    _sub(
        keyframe,
        "key",
        name="home",
        qpos=fmt_vec((*desc.home_q, hand.finger_stroke, hand.finger_stroke)),
        ctrl=fmt_vec((*desc.home_q, hand.max_width)),
    )
    return to_text(root)


def hand_mjcf_text(desc: FR3Description = FR3) -> str:
    """``hand.xml``: the Franka Hand alone, its frame at the world origin.

    The same hand body, fingers, ``tcp`` site, tendon, coupling and ``fr3_gripper`` actuator as
    in ``fr3.xml``. The hand and fingers carry ``gravcomp="1"`` there and here alike.
    """
    root = ET.Element("mujoco", model="franka_hand")
    _header(root, with_option=False)
    world = _sub(root, "worldbody")
    _hand_body(world, desc.hand, pos=(0.0, 0.0, 0.0), yaw=0.0, gravcomp=True)
    _sub(root, "actuator")
    _gripper(root, desc.hand)
    hand_names = {desc.hand.hand.name, *desc.hand.finger_names}
    _excludes(root, desc, hand_names)
    return to_text(root)


def scene_mjcf_text(robot_file: str = "fr3.xml") -> str:
    """``scene.xml``: floor, light and sky around ``<include file=robot_file/>``."""
    root = ET.Element("mujoco", model="fr3 scene")
    _sub(root, "include", file=robot_file)
    _sub(root, "statistic", center="0.3 0 0.4", extent="1.2")
    visual = _sub(root, "visual")
    _sub(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    _sub(visual, "global", azimuth="120", elevation="-20")
    asset = _sub(root, "asset")
    _sub(asset, "texture", type="skybox", builtin="gradient", rgb1="0.3 0.5 0.7", rgb2="0 0 0",
         width="512", height="3072")
    _sub(asset, "texture", type="2d", name="groundplane", builtin="checker", mark="edge",
         rgb1="0.2 0.3 0.4", rgb2="0.1 0.2 0.3", markrgb="0.8 0.8 0.8", width="300", height="300")
    _sub(asset, "material", name="groundplane", texture="groundplane", texuniform="true",
         texrepeat="5 5", reflectance="0.2")
    world = _sub(root, "worldbody")
    _sub(world, "light", pos="0 0 1.5", dir="0 0 -1", directional="true")
    _sub(world, "geom", name="floor", size="0 0 0.05", type="plane", material="groundplane")
    return to_text(root)


def hand_spec(desc: FR3Description = FR3) -> mujoco.MjSpec:
    """The standalone Franka Hand as an ``MjSpec``, ready to attach to another model.

    Attach it with a name prefix so that its default classes and materials cannot clash with the
    host's (MuJoCo 4.0.1)::

        hand = hand_spec()
        frame = carriage_body.add_frame(quat=[0, 1, 0, 0])  # hand z axis pointing down
        frame.attach_body(hand.worldbody.first_body(), "hand/", "")

    or ``host.attach(hand, prefix="hand/", frame=frame)``. The tendon, equality and actuator come
    along; every name gets the prefix (``hand/fr3_hand``, ``hand/tcp``, ``hand/fr3_gripper``).

    Returns:
        A fresh spec each call (a spec can be attached only once).
    """
    import mujoco

    return mujoco.MjSpec.from_string(hand_mjcf_text(desc))

