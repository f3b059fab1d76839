"""The scene schema: the dataclasses of a twin description (table, objects, shelf, gripper, goals,
physics).

One :class:`TwinConfig` describes a table in the FR3 base frame (the FR3 base at the origin,
z up), the task's objects, an optional stepped shelf, the twin gripper's start and workspace, the
goal randomisation and the physics settings. The same description builds the 4-DoF twin scene
and the FR3 replay scene (:mod:`franka_icem.twin.builder`), so the two cannot drift.

This module and the rest of :mod:`franka_icem.scene` import nothing from the tasks: the tasks
read these dataclasses, and :mod:`franka_icem.twin.config` (which knows both) adds the per-task
checks and the default twins. The file format is documented in ``docs/tasks.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.gripper import HAND_MAX_WIDTH

__all__ = [
    "DEFAULT_TCP_MASS",
    "DEFAULT_TCP_MAX_ACCEL",
    "DEFAULT_TCP_MAX_SPEED",
    "HAND_MASS",
    "OBJECT_SHAPES",
    "GoalConfig",
    "GripperConfig",
    "ObjectConfig",
    "PhysicsConfig",
    "RobustnessEnvelope",
    "SamplingConfig",
    "ShelfConfig",
    "ShelfLayer",
    "TableConfig",
    "TwinConfig",
]

Array = NDArray[np.float64]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

DEFAULT_TCP_MAX_SPEED: Vec3 = (0.55, 0.8, 0.6)
"""[m/s] TCP speed bound of the twin along base x, y, z. What the FR3 reaches inside the export's
envelope (90 % of its joint velocity limits) with the hand pointing down, over the workspace
(``benchmarks/fr3_tcp_capability.py``, docs/tasks.md): x at its 25th percentile (0.56 m/s; the
elbow limits it), y and z below their 10th (0.95 and 0.74 m/s)."""
DEFAULT_TCP_MASS: Vec3 = (2.9, 2.4, 7.8)
"""[kg] the FR3's translational operational-space inertia at the TCP along base x, y, z: the median
over the workspace of our model (``benchmarks/fr3_tcp_capability.py``)."""
HAND_MASS = 0.7126
"""[kg] the Franka Hand with its fingers (our model, ``robots/fr3/hand.xml``)."""
DEFAULT_TCP_MAX_ACCEL: Vec3 = (2.0, 3.0, 2.5)
"""[m/s^2] TCP acceleration bound of the twin along base x, y, z, from the same measurement with
90 % of the FR3's joint acceleration limits: x just below its 25th percentile (2.13 m/s^2), y and
z below their 10th (3.28 and 2.61 m/s^2)."""
Rgba = tuple[float, float, float, float]

OBJECT_SHAPES: tuple[str, ...] = ("box", "cylinder")
"""Object primitives: ``box`` (size = x, y, z edge lengths) and ``cylinder`` (size = diameter,
diameter, height; the two diameters must be equal)."""


_PALETTE: tuple[Rgba, ...] = (
    (0.85, 0.20, 0.18, 1.0),
    (0.20, 0.45, 0.85, 1.0),
    (0.20, 0.70, 0.30, 1.0),
    (0.90, 0.70, 0.15, 1.0),
)


@dataclass(frozen=True)
class PhysicsConfig:
    """Simulation and control timing of the twin.

    Attributes:
        timestep: physics step [s] (MuJoCo ``opt.timestep``), default 0.002 (Fetch).
        substeps: physics steps per control step, default 20, i.e. 25 Hz control.
        action_scale: TCP target offset [m] per control step at ``|a| = 1`` (Fetch: 0.05).
        slide_kp, slide_kv, slide_force: gains [N/m], [N s/m] and force limit [N] of the x/y/z
            slide servos. With the defaults (from the prototype: a reliable grasp, lift and stack)
            the TCP moves about 0.029 m per step at full action (0.72 m/s), not the full
            ``action_scale``: the servo lags its target.
        gripper_kp, gripper_kv, gripper_force: gains and force limit [N] of the finger-width servo.
        gripper_mode: how ``a[3]`` sets the finger-width target. ``"binary"`` (default): open
            fully (0.08 m) for ``a[3] > 0``, close for ``a[3] <= 0``, which is exactly what the
            FR3 export does (a Franka Hand ``move`` to the full width or a ``grasp``; the IK cuts
            the path at every sign change), so the twin never relies on a half-open hand the real
            one will not reproduce. ``"proportional"``: ``0.08 m * clip(gripper_gain * a[3], 0,
            1)``, a continuous opening (for planning studies; such plans do not transfer as well).
            ``"closed"``: the fingers stay closed and ``a[3]`` is ignored, Fetch's
            ``block_gripper`` of its Reach, Push and Slide tasks: the closed hand is the pushing
            tool and the plan makes no hand call (needs ``[gripper] start_width = 0``).
        gripper_gain: gain of the ``proportional`` mode.
        hand_clearance: [m] distance the twin's hand and fingers keep from the shelf, enforced
            physically: every shelf board and post gets an invisible copy grown by this much
            that only the hand collides with (objects still rest on the real board). It makes
            the planner keep the clearance the FR3's IK and validator keep from static geometry
            (5 mm), so a plan that threads the fingers past a board edge stays convertible.
            0 switches it off.
        gripper_blocking: hand calls hold the arm, as libfranka's blocking Franka Hand calls
            do (``binary`` mode only). On the control step where the gripper command changes,
            and on every later step while a finger still moves faster than
            ``gripper_settle_speed``, the slide targets are the current TCP, whatever ``a[:3]``
            says. So the twin opens and closes its fingers at rest at the waypoint where the
            command changed, which is where the FR3 export stops the arm for the hand call.
            Without it the twin grasps on the fly (its TCP travels 26-129 mm while its fingers
            close) and the FR3's grasp, made at rest at the command's waypoint, misses.
        gripper_settle_speed: [m/s] finger joint speed below which a moving hand counts as
            settled (``gripper_blocking``).
        tcp_limits: the twin's TCP moves only as the FR3 can follow at the plan's own timing
            (default on). The x/y/z slides are then driven by integrated-velocity servos
            (MuJoCo ``intvelocity``: the TCP target integrates a commanded velocity; see
            ``tcp_mass`` and ``tcp_bandwidth``), and each control step the commanded velocity is the
            requested one (``action_scale * a[:3] / control_dt``) bounded by ``tcp_max_speed``,
            changed by at most ``tcp_max_accel * control_dt`` from the previous step's, and
            small enough to stop at the workspace bounds at ``tcp_max_accel``; both bounds are
            ellipsoids with these semi-axes (``|v / v_max| <= 1``). Off: the prototype's
            position servo (target = current TCP + ``action_scale * a[:3]``), which
            accelerates the hand at up to about 74 m/s^2.
        tcp_mass: (3,) [kg] effective mass of the hand along base x, y, z (``tcp_limits``):
            the slides get the armature that makes hand plus armature this heavy. The defaults
            are the FR3's translational operational-space inertia at the TCP, the median over
            the workspace of our model (2.9, 2.4, 7.8 kg; the hand alone weighs 0.71 kg), so
            a block the hand bumps into moves the hand as little as it moves the arm.
        tcp_bandwidth: [rad/s] natural frequency of the integrated-velocity slide servos
            (``tcp_limits``); gains per axis: kp = m w^2, kv = 2 zeta w m. With the defaults
            (110 rad/s, zeta 1.1) the TCP follows its target with a time constant of about
            14 ms and lags it by 0.02 s times its speed.
        tcp_damping_ratio: damping ratio zeta of those servos.
        tcp_force: (3,) [N] force limits of those servos along x, y, z (``tcp_limits``; the
            prototype's servo uses ``slide_force``): enough to move the FR3-heavy hand at its
            acceleration bounds with a lifted block (x 5.8 N, y 7.2 N, z 19.5 N + 1 N), not more,
            so the twin does not press on a block or the table harder than the FR3's wrist can
            (12 Nm at joints 5-7; a stack plan that pressed with the prototype's 60 N saturated
            joint 6 on the FR3 replay).
        tcp_max_speed: (3,) [m/s] semi-axes along base x, y, z of the TCP speed bound.
        tcp_max_accel: (3,) [m/s^2] semi-axes of the bound on the change of commanded velocity
            per control step, divided by ``control_dt``.
        grasp_needs_object: a close command reaches the fingers only while an object lies
            between them (``binary`` mode with objects): the plan never makes a hand call that
            grasps nothing, so its trajectory has none.
        release_height: [m] an opening command reaches the fingers only while every object they
            hold rests within this of a support below it (the table, another object's top, a
            shelf board): the twin sets objects down and does not drop them, since where a
            dropped block lands is not reproducible (a stack plan released the upper block 26 mm
            above the tower; it landed in the twin and fell off on the FR3). 0 switches it off.
        housing_clearance: [m] with ``tcp_limits``, the commanded velocity never brings the hand
            housing (its collision box) closer than this to an object the hand does not hold:
            towards an object, along an axis where the two boxes overlap in the other two, the
            speed is capped so the TCP can still stop within the gap beyond this clearance. It keeps
            the FR3's 5 mm (``franka_icem.contact_rules.CLEARANCE``) with 3 mm to spare (the
            servo overshoots a braking command by about 1 mm), as
            ``hand_clearance`` does for the shelf. 0 switches it off.
        setdown_brake: with ``tcp_limits`` and ``release_height`` (the binary hand with objects),
            the commanded velocity never pushes a held object down into what lies under it
            (the table, another object's top, a shelf board its footprint overlaps): the downward
            speed is capped so the TCP stops where the object's bottom meets that support. The
            twin's z servo presses with up to ``tcp_force`` (30 N) once its target passes a
            contact, and its fingers squeeze with ``gripper_force``; the FR3 hand squeezes with
            20 N, so a block pressed or landed fast slid up between the FR3's fingers until the
            housing touched it (shelf1 seed 5, shelf2 seeds 3 and 8 of the session-8 sweep).
        finger_brake: with ``tcp_limits`` and the binary hand, in the tasks that grasp (not push
            and slide, whose closed hand is the pushing tool), the commanded velocity never
            brings a finger down on the top of an object the hand does not hold: where a
            finger's collision box (the pad, the finger above it) lies above the object and
            their footprints overlap, the downward speed is capped so the TCP stops 2 mm above
            the top (``TwinEnv.finger_brake``). Without it an open pad landed on a block's edge:
            3.7 mm into block 0 in a stack3 plan (seed 0, session 10), which on the FR3 stopped
            the arm 9.8 mm from its command; in a stack plan (seed 3) it tipped the block and
            the housing touched it.
        target_lead: [m] with ``tcp_limits``, anti-windup of the slide servos: at each control
            step their targets (the integrated commanded velocity) are kept within
            ``target_lead`` plus the servo's lag times the TCP's speed (``2 zeta / w |v|``) of the
            TCP along each axis, and the previous commanded velocity the next one changes from
            is clipped to within two steps' change (``2 tcp_max_accel control_dt``) of the TCP's
            actual velocity. Without it a blocked hand (against a board's clearance copy, a
            block on its support) keeps a target that runs on at the commanded velocity and a
            command it cannot follow, and answers a reversed request only once both have come
            back: in a shelf2 plan (seed 2, session 10) the x target ran 222 mm past the TCP
            wedged against the upper board, and the hand stood still for 330 control steps
            whatever the planner asked. In free motion the target leads by at most 1.1 mm more
            than the lag term and the velocity by at most 1.7 steps' change (random full actions
            with reversals, at the workspace bounds too), so 3 mm and two steps leave free motion
            alone; a blocked servo still presses with its ``tcp_force`` (3 mm of
            lead is 100 N of spring). 0 switches both off.
        bound_brake: with ``tcp_limits``, the speed towards a workspace bound ``d`` away is
            capped with the brakes' stopping rule ``v T + v^2 / (2 a) <= d`` (``T`` the control
            step plus the servo's lag, ``a`` the axis' ``tcp_max_accel``) instead of
            ``v <= sqrt(2 a d)``. The latter ignores that a command acts for a whole step and that
            the TCP lags its target: the hand reaches the bound at speed and stops within one or
            two steps, 5-6 m/s^2 on a slide strike against its x bound (bound 2.0). The export
            follows the plan's timing, so at such a corner the FR3 must slow down (3.5 times
            the joint acceleration limit), and it starts braking during the strike itself: the
            mechanism of slide seeds 5 and 9 in session 11 (puck 83-84 mm short). Off by default
            (the rule of the session-11 table for every task but slide, whose scene sets it);
            ``docs/tasks.md``.
    """

    timestep: float = 0.002
    substeps: int = 20
    action_scale: float = 0.05
    slide_kp: float = 2000.0
    slide_kv: float = 100.0
    slide_force: float = 60.0
    gripper_kp: float = 1000.0
    gripper_kv: float = 20.0
    gripper_force: float = 30.0
    finger_damping: float = 2.0
    gripper_mode: str = "binary"
    gripper_gain: float = 4.0
    hand_clearance: float = 0.009
    gripper_blocking: bool = True
    gripper_settle_speed: float = 0.01
    tcp_limits: bool = True
    tcp_mass: Vec3 = DEFAULT_TCP_MASS
    tcp_bandwidth: float = 110.0
    tcp_damping_ratio: float = 1.1
    tcp_force: Vec3 = (15.0, 15.0, 30.0)
    tcp_max_speed: Vec3 = DEFAULT_TCP_MAX_SPEED
    tcp_max_accel: Vec3 = DEFAULT_TCP_MAX_ACCEL
    grasp_needs_object: bool = True
    housing_clearance: float = 0.008
    release_height: float = 0.01
    setdown_brake: bool = True
    finger_brake: bool = True
    target_lead: float = 0.003
    bound_brake: bool = False

    @property
    def control_dt(self) -> float:
        """Control period [s] = ``timestep * substeps``."""
        return self.timestep * self.substeps


@dataclass(frozen=True)
class TableConfig:
    """The table, a box whose top surface is the task's working plane.

    Attributes:
        center: (3,) [m] centre of the table's top surface in the FR3 base frame.
        size: (3,) [m] length along its x axis, width along its y axis, thickness.
        yaw: rotation about z [rad] of the table in the base frame.
        friction: sliding friction coefficient of the top (MuJoCo combines two geoms' friction
            by taking the larger one).
    """

    center: Vec3
    size: Vec3
    yaw: float = 0.0
    friction: float = 1.0

    @property
    def top_z(self) -> float:
        """Height of the table top [m] in the base frame."""
        return self.center[2]

    def contains_xy(self, xy: Array, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether points lie on the table top, at least ``margin`` [m] inside its edges.

        Args:
            xy: (..., 2) [m] points in the base frame.
            margin: required distance [m] from the table edges.

        Returns:
            (...,) bool.
        """
        xy = np.asarray(xy, dtype=np.float64)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = xy - np.asarray(self.center[:2])
        local_x = c * d[..., 0] + s * d[..., 1]
        local_y = -s * d[..., 0] + c * d[..., 1]
        return (np.abs(local_x) <= 0.5 * self.size[0] - margin) & (
            np.abs(local_y) <= 0.5 * self.size[1] - margin
        )


@dataclass(frozen=True)
class ObjectConfig:
    """One free object (a rigid primitive) of the task.

    Attributes:
        shape: ``"box"`` or ``"cylinder"``.
        size: (3,) [m] full extents x, y, z (for a cylinder: diameter, diameter, height).
        mass: [kg].
        friction: sliding friction coefficient.
        start: (x, y, yaw) fixed start on the table ([m], [m], [rad]), or ``None`` to sample.
        start_low, start_high: (2,) [m] xy region the start is sampled from (when ``start`` is
            ``None``); the object stands on the table at yaw 0.
        rgba: colour for rendering.
    """

    shape: Literal["box", "cylinder"]
    size: Vec3
    mass: float
    friction: float = 1.0
    start: tuple[float, float, float] | None = None
    start_low: Vec2 | None = None
    start_high: Vec2 | None = None
    rgba: Rgba = _PALETTE[0]

    @property
    def half_height(self) -> float:
        """Half of the object's height [m]: its centre's height above the surface it rests on."""
        return 0.5 * self.size[2]

    @property
    def footprint_radius(self) -> float:
        """Radius [m] of the smallest circle around the object's footprint, at any yaw."""
        if self.shape == "cylinder":
            return 0.5 * self.size[0]
        return 0.5 * math.hypot(self.size[0], self.size[1])

    @property
    def grasp_width(self) -> float:
        """Width [m] the fingers close on when grasping across the base-frame y axis at yaw 0."""
        return self.size[1]


@dataclass(frozen=True)
class ShelfLayer:
    """One board of the stepped shelf.

    Attributes:
        center: (3,) [m] centre of the board's top surface in the base frame.
        size: (3,) [m] board extents x, y and thickness.
    """

    center: Vec3
    size: Vec3

    @property
    def top_z(self) -> float:
        """Height of the board's top surface [m]."""
        return self.center[2]

    def contains_xy(self, xy: Array, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether points lie over the board, at least ``margin`` [m] inside its edges."""
        xy = np.asarray(xy, dtype=np.float64)
        d = np.abs(xy - np.asarray(self.center[:2]))
        return (d[..., 0] <= 0.5 * self.size[0] - margin) & (d[..., 1] <= 0.5 * self.size[1] - margin)


@dataclass(frozen=True)
class ShelfConfig:
    """A shelf of axis-aligned boards standing on the table, each on four posts.

    The default shelves are stepped (each board further away and higher than the one before), so
    a gripper pointing down can reach every layer from above.

    Attributes:
        layers: the boards, ordered from layer 0 upwards.
        post_size: edge length [m] of the square posts under each board's corners (0: none).
        friction: sliding friction coefficient of the boards.
        rgba: colour for rendering.
    """

    layers: tuple[ShelfLayer, ...]
    post_size: float = 0.015
    friction: float = 1.0
    rgba: Rgba = (0.62, 0.47, 0.32, 1.0)


@dataclass(frozen=True)
class GripperConfig:
    """Start and workspace of the twin gripper (the TCP, pointing down).

    Attributes:
        start: (3,) [m] TCP position at the start of every episode.
        start_width: finger opening [m] at the start, in [0, 0.08].
        bounds_low, bounds_high: (3,) [m] axis-aligned workspace box of the TCP (the slide joint
            ranges); every point in it must be reachable by the real FR3 with the TCP pointing down.
    """

    start: Vec3
    bounds_low: Vec3
    bounds_high: Vec3
    start_width: float = HAND_MAX_WIDTH


@dataclass(frozen=True)
class GoalConfig:
    """How the task's goals are chosen.

    For tasks whose goals lie on the table (push, slide, stack base, pick-and-place), goal xy is
    drawn uniformly from [low, high]; the goal centre then sits at the object's resting height,
    raised by ``U(height)`` with probability ``air_probability`` (Fetch's "target in the air").
    For ``reach`` the resting height is the table top. Shelf tasks draw their goals on the shelf
    and use only ``fixed``.

    Attributes:
        low, high: (2,) [m] xy region of the goals.
        height: (min, max) [m] lift of an in-air goal above its resting height.
        air_probability: probability in [0, 1] that a goal is in the air.
        fixed: fixed goal centres (n_goals, 3) [m], or ``None`` to sample.
    """

    low: Vec2
    high: Vec2
    height: Vec2 = (0.0, 0.0)
    air_probability: float = 0.0
    fixed: tuple[Vec3, ...] | None = None


@dataclass(frozen=True)
class SamplingConfig:
    """Separation rules of the seeded start and goal sampler (Fetch / construction env).

    Attributes:
        min_gripper_distance: least xy distance [m] of every object start from the gripper start
            (Fetch: 0.1).
        min_object_distance: least xy distance [m] between object starts (construction env: 0.06);
            never less than the sum of the two footprint radii plus 5 mm, so objects cannot overlap.
        min_goal_distance: least xy distance [m] of every object start from every on-table goal,
            so an episode is not solved at reset and a tower site is free.
        goal_keepout: (2,) [m] half-extents (x, y) of a rectangle around every on-table goal that
            object starts must also avoid (0, 0: none). The Franka Hand's housing is 0.2 m wide
            along y, so grasping a block beside a two-block tower hits the tower unless the block
            is about 0.13 m away in y; the stack scenes use (0.07, 0.14).
        object_keepout: (2,) [m] half-extents (x, y) of a rectangle around every object start
            that the other object starts must avoid (0, 0: none). The same reasoning for a
            block beside the block being grasped: with a neighbour under the housing's
            footprint (0.066 x 0.207 m) or a finger's, the open hand cannot reach a grasp
            without coming inside the housing's clearance or landing a finger on the
            neighbour (stack3 seed 2: the scripted policy's finger stopped on block 2, 76 mm
            from block 0 in y; the planner was held 8 mm above block 0 for 380 steps). The
            multi-block scenes use goal_keepout's (0.07, 0.14).
        max_tries: rejection-sampling attempts before the sampler gives up.
    """

    min_gripper_distance: float = 0.10
    min_object_distance: float = 0.06
    min_goal_distance: float = 0.10
    goal_keepout: Vec2 = (0.0, 0.0)
    object_keepout: Vec2 = (0.0, 0.0)
    max_tries: int = 1000


@dataclass(frozen=True)
class RobustnessEnvelope:
    """How far the real table may differ from this twin: the ``[robustness]`` table.

    ``franka-icem robustness`` replays a trajectory on FR3 scenes drawn from this envelope; each
    trial draws every quantity independently and uniformly within its bound (docs/replay.md,
    "Robustness"). The defaults are what a careful lab measures with a ruler, a caliper and a
    kitchen scale, and what it cannot measure (friction, latency) a generous guess:

    Attributes:
        object_position: [m] each object's start x and y: +- this (placed by hand on a marked
            spot, checked with a ruler: 2 mm).
        object_yaw: [rad] each object's start yaw: +- this (0.035 rad = 2 deg: a block squared
            by eye against a line, 1 mm over its 50 mm edge is 1.1 deg).
        object_size: [m] each edge (diameter, height) of each object: +- this (cut or printed
            blocks measured with a caliper: 0.5 mm).
        friction: relative: the sliding friction of each object and of the table is multiplied
            by a factor in [1 - friction, 1 + friction] (nobody measures it: 0.2).
        mass: relative: each object's mass is multiplied by a factor in [1 - mass, 1 + mass]
            (a 100 g block weighed to 1 g; 0.05 leaves room for uneven density).
        table_height: [m] the table top, with everything standing on it (objects, shelf, goals),
            moves up or down by up to this (measured against the robot's mounting plate: 2 mm).
        gripper_delay: [s] every hand call starts up to this late while the arm keeps the file's
            timing (the Franka Hand is a separate network service; 50 ms).
        tracking_delay: [s] the arm follows its command up to this late, in whole 1 ms samples
            (a client that loses packets or a slower servo: 2 ms).
    """

    object_position: float = 0.002
    object_yaw: float = 0.035
    object_size: float = 0.0005
    friction: float = 0.2
    mass: float = 0.05
    table_height: float = 0.002
    gripper_delay: float = 0.05
    tracking_delay: float = 0.002

    def __post_init__(self) -> None:
        for name in ("object_position", "object_yaw", "object_size", "friction", "mass", "table_height",
                     "gripper_delay", "tracking_delay"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"RobustnessEnvelope.{name} must be a number >= 0, got {value!r}")
        for name in ("friction", "mass"):
            if getattr(self, name) >= 1.0:
                raise ConfigError(f"RobustnessEnvelope.{name} is relative and must be < 1, got "
                                 f"{getattr(self, name)!r}")

    def to_dict(self) -> dict[str, float]:
        """JSON-ready copy."""
        from dataclasses import asdict

        return asdict(self)


@dataclass(frozen=True)
class TwinConfig:
    """A complete digital-twin description: table, objects, shelf, gripper, goals and physics.

    Attributes:
        task: name of the task this twin is set up for (see :data:`franka_icem.tasks.TASK_NAMES`).
        table: the table.
        gripper: twin gripper start and workspace.
        objects: the free objects, ``object0``, ``object1``, ... in the scene.
        goals: goal randomisation (``None`` for the shelf tasks, whose goals lie on the layers).
        sampling: separation rules of the sampler.
        physics: timing of simulation and control.
        shelf: the shelf, or ``None``.
        robustness: how far the real table may differ (``franka-icem robustness``).
        description: free text.
        source: the file the config was read from (``None`` if built in code).
        source_sha256: hex digest of that file's bytes (for plan metadata).
    """

    task: str
    table: TableConfig
    gripper: GripperConfig
    objects: tuple[ObjectConfig, ...]
    goals: GoalConfig | None
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    shelf: ShelfConfig | None = None
    robustness: RobustnessEnvelope = field(default_factory=RobustnessEnvelope)
    description: str = ""
    source: Path | None = None
    source_sha256: str | None = None

    @property
    def n_objects(self) -> int:
        """Number of free objects."""
        return len(self.objects)

    @property
    def timestep(self) -> float:
        """Physics step [s]."""
        return self.physics.timestep

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return self.physics.substeps

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return self.physics.control_dt

    @property
    def action_scale(self) -> float:
        """TCP displacement [m] per control step at full action."""
        return self.physics.action_scale

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python summary for plan metadata and reports."""
        from dataclasses import asdict

        out = asdict(self)
        out["source"] = str(self.source) if self.source is not None else None
        return out
