"""The FR3 + Franka Hand as data: the one source of truth for every model file in ``robots/fr3``.

The MJCF (:mod:`franka_icem.robot.mjcf`), the URDF and SRDF (:mod:`franka_icem.robot.urdf`) are
generated from :data:`FR3`; nothing in those files is typed by hand. Where each number comes
from (see also ``robots/fr3/README.md``):

* kinematics: Franka's modified Denavit-Hartenberg table (Craig convention), identical to
  franka_description v1.0.1 ``robots/fr3/kinematics.yaml``;
* masses, centres of mass and inertias: franka_description v1.0.1
  ``robots/fr3/inertials.yaml`` and ``end_effectors/franka_hand/inertials.yaml``;
* joint limits: :data:`franka_icem.limits.FR3_LIMITS` (intersection of Franka's 2025 and 2022
  tables);
* Franka Hand: mounted on the flange with yaw -pi/4, TCP 0.1034 m along the hand z axis, finger
  joints 0.0584 m above the hand frame, stroke 0..0.04 m per finger, 70 N continuous grasp force;
* collision primitives: our own, fitted around franka_description v1.0.1's FR3 collision meshes
  (``tools/fr3_collision_coverage.py`` checks the coverage; numbers in ``robots/fr3/README.md``).

Frames: every link frame is the modified-DH frame of the joint that moves it (joint axis = link
z axis). All lengths are in metres, angles in radians, masses in kg, inertias in kg m^2.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.limits import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, FR3_LIMITS, HOME_Q, FR3Limits

__all__ = [
    "FR3",
    "MAX_WRIST_REACH",
    "SHOULDER",
    "TCP_TO_FLANGE_FRAME",
    "ArmJoint",
    "Box",
    "Capsule",
    "CollisionPair",
    "Cylinder",
    "FR3Description",
    "HandDescription",
    "Inertial",
    "Link",
    "ModifiedDH",
    "Primitive",
    "Sphere",
    "build_fr3_description",
]

Vec3 = tuple[float, float, float]
Array = NDArray[np.float64]


def _vec3(name: str, value: Vec3) -> None:
    if len(value) != 3 or not all(math.isfinite(v) for v in value):
        raise ConfigError(f"{name} must be 3 finite numbers, got {value!r}")


# --- kinematics ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ModifiedDH:
    """One row of a modified (Craig) DH table: ``T = RotX(alpha) TransX(a) RotZ(q) TransZ(d)``.

    Attributes:
        a: offset along the parent x axis [m].
        d: offset along the new z axis [m].
        alpha: rotation about the parent x axis [rad].
    """

    a: float
    d: float
    alpha: float

    def origin(self) -> tuple[Vec3, float]:
        """The fixed part of the transform at ``q = 0``.

        Returns:
            (position of the child frame in the parent frame [m], roll about the parent x axis
            [rad]). The child frame is ``RotX(alpha)`` rotated; tiny round-off is snapped to 0.
        """
        s, c = math.sin(self.alpha), math.cos(self.alpha)
        pos = (self.a, _snap(-s * self.d), _snap(c * self.d))
        return pos, self.alpha


def _snap(x: float) -> float:
    """Round-off below 1e-15 becomes exactly 0 (so files read ``0``, not ``1.9e-17``)."""
    return 0.0 if abs(x) < 1e-15 else x + 0.0


# --- dynamics ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Inertial:
    """Rigid-body inertia of a link, in the link frame.

    Attributes:
        mass: [kg].
        com: centre of mass [m], (3,).
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) about the centre of mass, link-frame axes
            [kg m^2] (MuJoCo's ``fullinertia`` order).
    """

    mass: float
    com: Vec3
    inertia: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ConfigError(f"mass must be > 0 [kg], got {self.mass!r}")
        _vec3("com", self.com)
        eig = np.linalg.eigvalsh(self.matrix())
        if eig[0] <= 0 or eig[2] > eig[0] + eig[1] + 1e-12:
            raise ConfigError(
                f"inertia {self.inertia!r} is not positive definite or breaks the triangle "
                f"inequality (principal moments {eig.tolist()})"
            )

    def matrix(self) -> Array:
        """The 3x3 inertia matrix about the centre of mass [kg m^2]."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


# --- geometry ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Capsule:
    """Capsule between two points of the link frame (URDF: a cylinder plus two spheres).

    Attributes:
        start, end: segment end points [m].
        radius: [m].
        dark: drawn in the dark joint colour instead of the white link colour.
    """

    start: Vec3
    end: Vec3
    radius: float
    dark: bool = False


@dataclass(frozen=True)
class Cylinder:
    """Flat-ended cylinder between two points of the link frame.

    Attributes:
        start, end: centres of the end faces [m].
        radius: [m].
        dark: drawn in the dark joint colour.
    """

    start: Vec3
    end: Vec3
    radius: float
    dark: bool = False


@dataclass(frozen=True)
class Box:
    """Box aligned with the link frame axes.

    Attributes:
        lower, upper: opposite corners [m].
        dark: drawn in the dark joint colour.
    """

    lower: Vec3
    upper: Vec3
    dark: bool = False

    @property
    def center(self) -> Vec3:
        """Box centre [m]."""
        return tuple(0.5 * (lo + hi) for lo, hi in zip(self.lower, self.upper, strict=True))  # type: ignore[return-value]

    @property
    def half_size(self) -> Vec3:
        """Half extents [m]."""
        return tuple(0.5 * (hi - lo) for lo, hi in zip(self.lower, self.upper, strict=True))  # type: ignore[return-value]


@dataclass(frozen=True)
class Sphere:
    """Sphere (used where a capsule is written as cylinder + spheres, e.g. in the URDF).

    Attributes:
        center: [m].
        radius: [m].
        dark: drawn in the dark joint colour.
    """

    center: Vec3
    radius: float
    dark: bool = False


Primitive = Capsule | Cylinder | Box | Sphere


def _check_primitive(link: str, prim: Primitive) -> None:
    where = f"link {link!r} primitive {prim!r}"
    if isinstance(prim, Capsule | Cylinder):
        _vec3("start", prim.start)
        _vec3("end", prim.end)
        if not prim.radius > 0:
            raise ConfigError(f"{where}: radius must be > 0 [m]")
        if isinstance(prim, Cylinder) and np.allclose(prim.start, prim.end):
            raise ConfigError(f"{where}: cylinder needs distinct end points")
    elif isinstance(prim, Box):
        if not all(hi > lo for lo, hi in zip(prim.lower, prim.upper, strict=True)):
            raise ConfigError(f"{where}: upper must exceed lower on every axis")
    elif not prim.radius > 0:
        raise ConfigError(f"{where}: radius must be > 0 [m]")


@dataclass(frozen=True)
class Link:
    """A rigid link: its inertia and the primitives that cover it (collision = visual).

    Attributes:
        name: link (MuJoCo body / URDF link) name.
        inertial: mass properties in the link frame.
        geometry: primitives in the link frame.
    """

    name: str
    inertial: Inertial
    geometry: tuple[Primitive, ...]

    def __post_init__(self) -> None:
        for prim in self.geometry:
            _check_primitive(self.name, prim)


@dataclass(frozen=True)
class ArmJoint:
    """A revolute arm joint, its limits and the simulated joint-position servo.

    The MuJoCo servo is ``tau = kp (ctrl - q) - kv dq``, clamped to ``tau_max`` (gravity is
    compensated separately, as on the real robot). To track a reference ``(q_ref, dq_ref)``
    without lag, command ``ctrl = q_ref + (kv + damping) / kp * dq_ref``
    (:attr:`velocity_feedforward`).

    Attributes:
        name: joint name (``fr3_jointN``).
        dh: modified-DH row placing this joint's frame in the parent link frame.
        q_min, q_max: position limits [rad].
        dq_max: velocity limit [rad/s].
        tau_max: torque limit [Nm].
        armature: reflected rotor inertia added to the joint [kg m^2] (an estimate).
        damping: viscous joint damping [Nm s/rad].
        kp: servo stiffness [Nm/rad].
        kv: servo damping [Nm s/rad].
    """

    name: str
    dh: ModifiedDH
    q_min: float
    q_max: float
    dq_max: float
    tau_max: float
    armature: float
    damping: float
    kp: float
    kv: float

    def __post_init__(self) -> None:
        if not self.q_min < self.q_max:
            raise ConfigError(f"{self.name}: q_min {self.q_min} must be below q_max {self.q_max}")
        for attr in ("dq_max", "tau_max", "kp"):
            if not getattr(self, attr) > 0:
                raise ConfigError(f"{self.name}: {attr} must be > 0, got {getattr(self, attr)!r}")
        for attr in ("armature", "damping", "kv"):
            if not getattr(self, attr) >= 0:
                raise ConfigError(f"{self.name}: {attr} must be >= 0, got {getattr(self, attr)!r}")

    @property
    def velocity_feedforward(self) -> float:
        """Factor [s] on ``dq_ref`` added to ``ctrl`` for lag-free tracking."""
        return (self.kv + self.damping) / self.kp


@dataclass(frozen=True)
class HandDescription:
    """The Franka Hand: a fixed hand body with two coupled prismatic fingers.

    Frames: the hand frame sits on the flange, yawed by :attr:`yaw` about the flange z axis; the
    TCP is :attr:`tcp_offset` along the hand z axis with the hand's orientation; each finger frame
    is :attr:`finger_offset` along the hand z axis, the right finger turned by pi about z so that
    both fingers open along their own +y.

    The gripper is one width servo: ``force = kp (width_cmd - width) - kv d(width)/dt`` on the
    tendon ``width = q_finger1 + q_finger2``, clamped to :attr:`grasp_force`; an equality keeps
    both fingers at the same opening.

    Attributes:
        hand: the hand body.
        finger: one finger body (the same inertial and geometry on both sides).
        yaw: hand yaw on the flange [rad].
        tcp_offset: TCP distance along the hand z axis [m].
        finger_offset: finger frame distance along the hand z axis [m].
        finger_stroke: travel of one finger, 0 (closed) .. stroke [m].
        grasp_force: continuous grasp force, the servo force limit [N].
        width_speed: the largest opening speed of the real hand [m/s] (URDF velocity limit is
            half of it per finger).
        gripper_kp: width servo stiffness [N/m].
        gripper_kv: width servo damping [N s/m].
        finger_damping: viscous damping of each finger joint [N s/m].
        pad_friction: sliding friction coefficient of the finger pads.
    """

    hand: Link
    finger: Link
    yaw: float = -math.pi / 4
    tcp_offset: float = 0.1034
    finger_offset: float = 0.0584
    finger_stroke: float = 0.04
    grasp_force: float = 70.0
    width_speed: float = 0.1
    gripper_kp: float = 7000.0
    gripper_kv: float = 0.0
    finger_damping: float = 1400.0
    pad_friction: float = 1.0

    @property
    def max_width(self) -> float:
        """Largest opening between the finger pads [m]."""
        return 2.0 * self.finger_stroke

    @property
    def finger_joint_names(self) -> tuple[str, str]:
        """(left, right) finger joint names."""
        return FINGER_JOINT_NAMES[0], FINGER_JOINT_NAMES[1]

    @property
    def finger_names(self) -> tuple[str, str]:
        """(left, right) finger body names."""
        return "fr3_leftfinger", "fr3_rightfinger"


@dataclass(frozen=True)
class CollisionPair:
    """A pair of links whose contacts are never checked.

    Attributes:
        link1, link2: link names.
        reason: ``"Adjacent"`` (connected by a joint, their primitives always overlap) or
            ``"Never"`` (they cannot touch inside the joint limits).
    """

    link1: str
    link2: str
    reason: str

    def __post_init__(self) -> None:
        if self.reason not in ("Adjacent", "Never"):
            raise ConfigError(f"reason must be 'Adjacent' or 'Never', got {self.reason!r}")


@dataclass(frozen=True)
class FR3Description:
    """The FR3 arm with the Franka Hand.

    Attributes:
        name: model name.
        links: ``fr3_link0`` .. ``fr3_link7``, (8,).
        joints: ``fr3_joint1`` .. ``fr3_joint7``; joint i moves link i, (7,).
        flange_offset: flange distance along the link7 z axis [m] (the DH "flange" row).
        hand: the Franka Hand on the flange.
        home_q: home configuration of the arm [rad], (7,).
        disabled_pairs: link pairs excluded from self-collision checks.
        limits: the limits the joints were taken from.
    """

    name: str
    links: tuple[Link, ...]
    joints: tuple[ArmJoint, ...]
    flange_offset: float
    hand: HandDescription
    home_q: tuple[float, ...]
    disabled_pairs: tuple[CollisionPair, ...]
    limits: FR3Limits = field(repr=False, compare=False, default=FR3_LIMITS)

    def __post_init__(self) -> None:
        if len(self.links) != 8 or len(self.joints) != 7 or len(self.home_q) != 7:
            raise ConfigError("an FR3 has 8 links, 7 joints and a 7-vector home pose")
        for j, q in zip(self.joints, self.home_q, strict=True):
            if not j.q_min <= q <= j.q_max:
                raise ConfigError(f"home pose {q} of {j.name} is outside [{j.q_min}, {j.q_max}]")
        names = set(self.link_names)
        for pair in self.disabled_pairs:
            for n in (pair.link1, pair.link2):
                if n not in names:
                    raise ConfigError(f"collision pair names unknown link {n!r}; links: {sorted(names)}")

    @property
    def link_names(self) -> tuple[str, ...]:
        """Every link with geometry: arm links, hand, fingers."""
        return (
            *(link.name for link in self.links),
            self.hand.hand.name,
            *self.hand.finger_names,
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Arm joint names in order."""
        return tuple(j.name for j in self.joints)


# --- the FR3 -------------------------------------------------------------------------------------
_HALF_PI = math.pi / 2

#: (a, d, alpha) per joint, Franka's modified DH table (fr3.md / franka_description kinematics).
_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -_HALF_PI),
    (0.0, 0.316, _HALF_PI),
    (0.0825, 0.0, _HALF_PI),
    (-0.0825, 0.384, -_HALF_PI),
    (0.0, 0.0, _HALF_PI),
    (0.088, 0.0, _HALF_PI),
)
_FLANGE_D = 0.107

# franka_description v1.0.1 robots/fr3/inertials.yaml: mass, com, (xx, yy, zz, xy, xz, yz).
_ARM_INERTIALS: tuple[Inertial, ...] = (
    Inertial(2.3966, (-0.0172, 0.0004, 0.0745), (0.0090, 0.0115, 0.0085, 0.0, 0.0020, 0.0)),
    Inertial(
        2.9274653454,
        (0.0000004128, -0.0181251324, -0.0386035970),
        (0.023927316485107913, 0.0224821613275756, 0.006350098258530016,
         1.3317903455714081e-05, -0.00011404774918616684, -0.0019950320628240115),
    ),
    Inertial(
        2.9355370338,
        (0.0031828864, -0.0743221644, 0.0088146084),
        (0.041938946257609425, 0.02514514885014724, 0.06170214472888839,
         0.00020257331521090626, 0.004077784227179924, -0.0042252158006570156),
    ),
    Inertial(
        2.2449013699,
        (0.0407015686, -0.0048200565, -0.0289730823),
        (0.02410142547240885, 0.01974053266708178, 0.019044494482244823,
         0.002404694559042109, -0.002856269270114313, -0.002104212683891874),
    ),
    Inertial(
        2.6155955791,
        (-0.0459100965, 0.0630492960, -0.0085187868),
        (0.03452998321913202, 0.028881621933049058, 0.04125471171146641,
         0.01322552265982813, 0.01015142998484113, -0.0009762833870704552),
    ),
    Inertial(
        2.3271207594,
        (-0.0016039605, 0.0292536262, -0.0972965990),
        (0.051610278463662895, 0.04787729713371481, 0.016423625579357254,
         -0.005715173387783472, -0.0035673167625872135, 0.010673985108535986),
    ),
    Inertial(
        1.8170376524,
        (0.0597131221, -0.0410294666, -0.0101692726),
        (0.005412333594383447, 0.014058329545509979, 0.016080817924212554,
         0.006193456360285834, 0.0014219289306117652, -0.0013140753741120031),
    ),
    Inertial(
        0.6271432862,
        (0.0045225817, 0.0086261921, -0.0161633251),
        (0.00021092389150104718, 0.00017718568002411474, 5.993190599659971e-05,
         -2.433299114461931e-05, 4.564480393778983e-05, 8.744070223226438e-05),
    ),
)

# franka_description v1.0.1 end_effectors/franka_hand/inertials.yaml.
_HAND_INERTIAL = Inertial(
    0.6544, (-0.0000376, 0.0119128, 0.0207260), (0.00186, 0.00030, 0.00174, 0.0, 0.0, -0.00002)
)
_FINGER_INERTIAL = Inertial(
    0.0291, (0.0, 0.0152850, 0.0219675), (0.00000849, 0.00000853, 0.00000177, 0.0, 0.0, -0.00000106)
)

# Collision primitives per link (link frame). Joint housings are flat cylinders on the joint
# axes (dark); a capsule fills the bend between them (white). Radii were fitted so that every
# point of franka_description v1.0.1's FR3 collision meshes lies inside (margin about 0.5 mm;
# tools/fr3_collision_coverage.py reproduces the check).
_ARM_GEOMETRY: tuple[tuple[Primitive, ...], ...] = (
    (  # link0: base column and the cable socket at the back; bottom face on z = 0
        Cylinder((-0.02, 0.0, 0.0), (-0.02, 0.0, 0.141), 0.109),
        Box((-0.154, -0.076, 0.0), (-0.09, 0.076, 0.101), dark=True),
    ),
    (  # link1: shoulder column, joint-2 housing, bend
        Cylinder((0.0, 0.0, -0.193), (0.0, 0.0, -0.06), 0.057),
        Cylinder((0.0, 0.0, 0.0), (0.0, -0.131, 0.0), 0.057, dark=True),
        Capsule((0.006, 0.0, -0.166), (0.0, -0.045, -0.007), 0.064),
    ),
    (  # link2: joint-2 housing, upper arm
        Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 0.131), 0.058, dark=True),
        Cylinder((0.0, 0.0, 0.0), (0.0, -0.195, 0.0), 0.058),
        Capsule((0.002, -0.09, 0.036), (0.001, -0.034, 0.046), 0.062),
    ),
    (  # link3: upper arm, joint-4 housing (elbow)
        Cylinder((0.0, 0.0, -0.124), (0.0, 0.0, -0.015), 0.058),
        Cylinder((0.0825, 0.0, 0.0), (0.0825, 0.113, 0.0), 0.058, dark=True),
        Capsule((0.02, 0.028, -0.033), (0.085, 0.025, -0.032), 0.059),
    ),
    (  # link4: joint-4 housing, forearm start
        Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 0.111), 0.058, dark=True),
        Cylinder((-0.0825, 0.0, 0.0), (-0.0825, 0.125, 0.0), 0.058),
        Capsule((-0.04, 0.0385, 0.013), (-0.035, 0.0325, 0.045), 0.047),
    ),
    (  # link5: forearm, joint-6 housing
        Cylinder((0.0, 0.0, -0.26), (0.0, 0.0, -0.17), 0.057),
        Cylinder((0.0, 0.017, 0.0), (0.0, 0.133, 0.0), 0.052, dark=True),
        Capsule((0.0015, 0.0275, -0.251), (0.0, 0.103, 0.006), 0.051),
    ),
    (  # link6: joint-6 housing, joint-7 housing
        Cylinder((0.0, 0.0, -0.017), (0.0, 0.0, 0.056), 0.051, dark=True),
        Cylinder((0.088, -0.052, 0.0), (0.088, 0.082, 0.0), 0.048),
        Capsule((0.032, -0.026, 0.0195), (0.036, 0.03, 0.008), 0.044),
    ),
    (  # link7: flange cylinder and the side connector
        Cylinder((0.0, 0.0, 0.049), (0.0, 0.0, 0.106), 0.056, dark=True),
        Capsule((0.058, 0.03, 0.079), (0.03, 0.058, 0.079), 0.029),
    ),
)

# Hand: the bounding box of franka_description's hand collision mesh plus 1 mm.
_HAND_GEOMETRY: tuple[Primitive, ...] = (Box((-0.033, -0.105, -0.027), (0.033, 0.102, 0.067)),)
# Finger (finger frame): a body box around franka_description's screw-mount, sledge and diagonal
# boxes, and the rubber pad whose inner face is the finger's y = 0 plane.
_FINGER_GEOMETRY: tuple[Primitive, ...] = (
    Box((-0.011, 0.0024, 0.0), (0.011, 0.0265, 0.0405)),
    Box((-0.009, 0.0, 0.036), (0.009, 0.0155, 0.0545), dark=True),
)

# Simulated servo and drive parameters (see robots/fr3/README.md, "Actuators").
_ARMATURE = (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05)
_JOINT_DAMPING = (0.1,) * 7
# Servo stiffness: a 1 mrad error costs 10 / 8 / 3 / 2 Nm, so the torque limit is reached only
# for errors above 4-9 mrad. Damping: critical (zeta = 1) at the largest joint inertia seen over
# the workspace (armature included; 3.9 / 3.9 / 1.6 / 1.2 / 0.12 / 0.11 / 0.06 kg m^2), over-damped
# elsewhere; the implicitfast integrator keeps it stable at 1 ms.
_KP = (10000.0, 10000.0, 8000.0, 8000.0, 3000.0, 3000.0, 2000.0)
_KV = (400.0, 400.0, 230.0, 200.0, 40.0, 40.0, 25.0)


def _adjacent_and_never_pairs() -> tuple[CollisionPair, ...]:
    chain = [f"fr3_link{i}" for i in range(8)] + ["fr3_hand"]
    pairs = [CollisionPair(a, b, "Adjacent") for a, b in itertools.pairwise(chain)]
    pairs += [
        CollisionPair("fr3_hand", "fr3_leftfinger", "Adjacent"),
        CollisionPair("fr3_hand", "fr3_rightfinger", "Adjacent"),
        # the fingers touch each other when the gripper closes on nothing
        CollisionPair("fr3_leftfinger", "fr3_rightfinger", "Adjacent"),
    ]
    pairs += [CollisionPair(a, b, "Never") for a, b in _NEVER_PAIRS]
    return tuple(pairs)


# Pairs that cannot touch inside the joint limits: out of each other's reach along the chain, and
# never closer than 6 cm in 100000 seeded random configurations (never closer than 3 cm in another
# 400000; `python tools/fr3_collision_pairs.py --samples 100000 --margin 0.05 --seed 2`). Pairs that
# do come close (link0-link4, link3-link5, link5-link7, hand-link5, ...) stay checked.
_NEVER_PAIRS: tuple[tuple[str, str], ...] = (
    ("fr3_link0", "fr3_link2"),
    ("fr3_link0", "fr3_link3"),
    ("fr3_link1", "fr3_link3"),
    ("fr3_link1", "fr3_link4"),
    ("fr3_link2", "fr3_link4"),
    ("fr3_link3", "fr3_link6"),
    ("fr3_link3", "fr3_link7"),
    ("fr3_link3", "fr3_hand"),
    ("fr3_link3", "fr3_leftfinger"),
    ("fr3_link3", "fr3_rightfinger"),
    ("fr3_link4", "fr3_link6"),
    ("fr3_link4", "fr3_link7"),
    ("fr3_link4", "fr3_hand"),
    ("fr3_link4", "fr3_leftfinger"),
    ("fr3_link4", "fr3_rightfinger"),
    ("fr3_link5", "fr3_leftfinger"),
    ("fr3_link5", "fr3_rightfinger"),
    ("fr3_link6", "fr3_hand"),
    ("fr3_link6", "fr3_leftfinger"),
    ("fr3_link6", "fr3_rightfinger"),
    ("fr3_link7", "fr3_leftfinger"),
    ("fr3_link7", "fr3_rightfinger"),
)


def build_fr3_description(limits: FR3Limits = FR3_LIMITS) -> FR3Description:
    """The FR3 + Franka Hand description with joint limits taken from ``limits``.

    Args:
        limits: position, velocity and torque limits of the seven joints.

    Returns:
        The description every model file is generated from.
    """
    links = tuple(
        Link(f"fr3_link{i}", _ARM_INERTIALS[i], _ARM_GEOMETRY[i]) for i in range(8)
    )
    joints = tuple(
        ArmJoint(
            name=ARM_JOINT_NAMES[i],
            dh=ModifiedDH(*_DH[i]),
            q_min=float(limits.q_min[i]),
            q_max=float(limits.q_max[i]),
            dq_max=float(limits.dq_max[i]),
            tau_max=float(limits.tau_max[i]),
            armature=_ARMATURE[i],
            damping=_JOINT_DAMPING[i],
            kp=_KP[i],
            kv=_KV[i],
        )
        for i in range(7)
    )
    hand = HandDescription(
        hand=Link("fr3_hand", _HAND_INERTIAL, _HAND_GEOMETRY),
        finger=Link("fr3_finger", _FINGER_INERTIAL, _FINGER_GEOMETRY),
    )
    return FR3Description(
        name="fr3",
        links=links,
        joints=joints,
        flange_offset=_FLANGE_D,
        hand=hand,
        home_q=tuple(float(q) for q in HOME_Q),
        disabled_pairs=_adjacent_and_never_pairs(),
        limits=limits,
    )


FR3: FR3Description = build_fr3_description()
"""The FR3 + Franka Hand that ``robots/fr3`` is generated from."""

# --- reach bounds from the DH table (the IK's first check of a plan) ----------------------------
SHOULDER = np.array([0.0, 0.0, _DH[0][1]])
"""[m] joint 2 axis point (modified DH d1)."""
TCP_TO_FLANGE_FRAME = _FLANGE_D + FR3.hand.tcp_offset
"""[m] TCP to the joint 7 frame origin along the hand axis (flange d + TCP offset)."""
MAX_WRIST_REACH = float(np.hypot(_DH[2][1], _DH[3][0]) + np.hypot(_DH[4][1], _DH[4][0]) + _DH[6][0])
"""[m] largest distance from the shoulder to the joint 7 frame origin (DH: links 3, 5 and a7)."""
