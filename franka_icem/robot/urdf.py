"""URDF and SRDF of the FR3 + Franka Hand (for pinocchio and placo), from :mod:`fr3_description`.

The URDF has the same links, joints, limits and inertials as ``fr3.xml``. URDF has no capsule, so
each capsule is written as a cylinder plus two end spheres, which together bound exactly the same
volume; cylinders and boxes carry over as they are. Visual elements repeat the collision
primitives with the MJCF's colours.

Links: ``fr3_link0`` .. ``fr3_link7``, ``fr3_link8`` (the flange, massless), ``fr3_hand``,
``fr3_leftfinger``, ``fr3_rightfinger`` and ``fr3_tcp`` (massless). Joints: ``fr3_joint1`` ..
``fr3_joint7`` (revolute), ``fr3_joint8``, ``fr3_hand_joint`` and ``fr3_hand_tcp_joint`` (fixed),
``fr3_finger_joint1`` and ``fr3_finger_joint2`` (prismatic; joint 2 mimics joint 1).

The SRDF lists the link pairs that self-collision checks skip (``disable_collisions``), for
``pinocchio.removeCollisionPairs``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from franka_icem.robot._xml import fmt, fmt_vec, quat_from_z, rpy_from_matrix, to_text
from franka_icem.robot.fr3_description import (
    FR3,
    Box,
    Capsule,
    Cylinder,
    FR3Description,
    Inertial,
    Link,
    Primitive,
    Sphere,
)

__all__ = ["fr3_srdf_text", "fr3_urdf_text", "urdf_primitives"]

_WHITE = "0.95 0.95 0.95 1"
_DARK = "0.22 0.22 0.24 1"


def urdf_primitives(geometry: tuple[Primitive, ...]) -> tuple[Cylinder | Box | Sphere, ...]:
    """The URDF form of a link's primitives: each capsule becomes cylinder + 2 spheres."""
    out: list[Cylinder | Box | Sphere] = []
    for prim in geometry:
        if isinstance(prim, Capsule):
            if not np.allclose(prim.start, prim.end):
                out.append(Cylinder(prim.start, prim.end, prim.radius, prim.dark))
                out.append(Sphere(prim.start, prim.radius, prim.dark))
                out.append(Sphere(prim.end, prim.radius, prim.dark))
            else:
                out.append(Sphere(prim.start, prim.radius, prim.dark))
        else:
            out.append(prim)
    return tuple(out)


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _origin(parent: ET.Element, xyz: tuple[float, ...] | np.ndarray,
            rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", xyz=fmt_vec(xyz), rpy=fmt_vec(rpy))


def _geometry(parent: ET.Element, prim: Cylinder | Box | Sphere) -> None:
    if isinstance(prim, Cylinder):
        a, b = np.asarray(prim.start, float), np.asarray(prim.end, float)
        rot = _quat_to_matrix(quat_from_z(b - a))
        _origin(parent, 0.5 * (a + b), rpy_from_matrix(rot))
        geom = ET.SubElement(parent, "geometry")
        ET.SubElement(geom, "cylinder", radius=fmt(prim.radius), length=fmt(float(np.linalg.norm(b - a))))
    elif isinstance(prim, Box):
        _origin(parent, prim.center)
        geom = ET.SubElement(parent, "geometry")
        ET.SubElement(geom, "box", size=fmt_vec(2.0 * h for h in prim.half_size))
    else:
        _origin(parent, prim.center)
        geom = ET.SubElement(parent, "geometry")
        ET.SubElement(geom, "sphere", radius=fmt(prim.radius))


def _inertial(parent: ET.Element, inertial: Inertial) -> None:
    el = ET.SubElement(parent, "inertial")
    _origin(el, inertial.com)
    ET.SubElement(el, "mass", value=fmt(inertial.mass))
    ixx, iyy, izz, ixy, ixz, iyz = inertial.inertia
    ET.SubElement(el, "inertia", ixx=fmt(ixx), ixy=fmt(ixy), ixz=fmt(ixz), iyy=fmt(iyy),
                  iyz=fmt(iyz), izz=fmt(izz))


def _link(robot: ET.Element, link: Link, name: str) -> None:
    el = ET.SubElement(robot, "link", name=name)
    _inertial(el, link.inertial)
    prims = urdf_primitives(link.geometry)
    for prim in prims:
        visual = ET.SubElement(el, "visual")
        _geometry(visual, prim)
        ET.SubElement(visual, "material", name="fr3_dark" if prim.dark else "fr3_white")
    for k, prim in enumerate(prims):
        collision = ET.SubElement(el, "collision", name=f"{name}_collision{k}")
        _geometry(collision, prim)


def _fixed(robot: ET.Element, name: str, parent: str, child: str,
           xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    joint = ET.SubElement(robot, "joint", name=name, type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    _origin(joint, xyz, rpy)


def fr3_urdf_text(desc: FR3Description = FR3) -> str:
    """``fr3.urdf``: the same robot as ``fr3.xml`` for pinocchio / placo."""
    robot = ET.Element("robot", name=desc.name)
    for material, rgba in (("fr3_white", _WHITE), ("fr3_dark", _DARK)):
        ET.SubElement(ET.SubElement(robot, "material", name=material), "color", rgba=rgba)

    for i, link in enumerate(desc.links):
        _link(robot, link, link.name)
        if i == 0:
            continue
        j = desc.joints[i - 1]
        pos, alpha = j.dh.origin()
        joint = ET.SubElement(robot, "joint", name=j.name, type="revolute")
        ET.SubElement(joint, "parent", link=desc.links[i - 1].name)
        ET.SubElement(joint, "child", link=link.name)
        _origin(joint, pos, (alpha, 0.0, 0.0))
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=fmt(j.q_min), upper=fmt(j.q_max), effort=fmt(j.tau_max),
                      velocity=fmt(j.dq_max))
        ET.SubElement(joint, "dynamics", damping=fmt(j.damping), friction="0")

    last = desc.links[-1].name
    ET.SubElement(robot, "link", name="fr3_link8")
    _fixed(robot, "fr3_joint8", last, "fr3_link8", (0.0, 0.0, desc.flange_offset))

    hand = desc.hand
    _link(robot, hand.hand, hand.hand.name)
    _fixed(robot, "fr3_hand_joint", "fr3_link8", hand.hand.name, (0.0, 0.0, 0.0), (0.0, 0.0, hand.yaw))
    ET.SubElement(robot, "link", name="fr3_tcp")
    _fixed(robot, "fr3_hand_tcp_joint", hand.hand.name, "fr3_tcp", (0.0, 0.0, hand.tcp_offset))

    for side, (finger_name, joint_name) in enumerate(
        zip(hand.finger_names, hand.finger_joint_names, strict=True)
    ):
        _link(robot, hand.finger, finger_name)
        joint = ET.SubElement(robot, "joint", name=joint_name, type="prismatic")
        ET.SubElement(joint, "parent", link=hand.hand.name)
        ET.SubElement(joint, "child", link=finger_name)
        _origin(joint, (0.0, 0.0, hand.finger_offset), (0.0, 0.0, math.pi if side else 0.0))
        ET.SubElement(joint, "axis", xyz="0 1 0")
        ET.SubElement(joint, "limit", lower="0", upper=fmt(hand.finger_stroke),
                      effort=fmt(hand.grasp_force), velocity=fmt(0.5 * hand.width_speed))
        ET.SubElement(joint, "dynamics", damping=fmt(hand.finger_damping), friction="0")
        if side:
            ET.SubElement(joint, "mimic", joint=hand.finger_joint_names[0], multiplier="1", offset="0")
    return to_text(robot, declaration=True)


def fr3_srdf_text(desc: FR3Description = FR3) -> str:
    """``fr3.srdf``: the ``arm`` group, the ``home`` state and the disabled collision pairs."""
    robot = ET.Element("robot", name=desc.name)
    group = ET.SubElement(robot, "group", name="fr3_arm")
    ET.SubElement(group, "chain", base_link=desc.links[0].name, tip_link="fr3_tcp")
    state = ET.SubElement(robot, "group_state", name="home", group="fr3_arm")
    for j, q in zip(desc.joints, desc.home_q, strict=True):
        ET.SubElement(state, "joint", name=j.name, value=fmt(q))
    for pair in desc.disabled_pairs:
        ET.SubElement(robot, "disable_collisions", link1=pair.link1, link2=pair.link2,
                      reason=pair.reason)
    return to_text(robot, declaration=True)
