"""TwinConfig: the description of a real FR3 table set-up, read from a strict TOML file.

One :class:`TwinConfig` describes a table in the FR3 base frame (the FR3 base at the origin,
z up), the task's objects, an optional stepped shelf, the twin gripper's start and workspace, the
goal randomisation and the physics settings. The same description builds the 4-DoF twin scene
and the FR3 replay scene (:mod:`franka_icem.twin.builder`), so the two cannot drift.

Every task ships a default file ``scenes/<task>.toml`` (:func:`default_twin`); a user's own file
is read by :func:`load_twin`. Reading is strict: unknown keys, missing fields, wrong types and
out-of-range values raise :class:`~franka_icem.errors.ConfigError` naming the field, the bad value
and what is valid. The file format is documented in ``docs/tasks.md``.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.gripper import HAND_MAX_WIDTH
from franka_icem.paths import scenes_dir

__all__ = [
    "OBJECT_SHAPES",
    "GoalConfig",
    "GripperConfig",
    "ObjectConfig",
    "PhysicsConfig",
    "SamplingConfig",
    "ShelfConfig",
    "ShelfLayer",
    "TableConfig",
    "TwinConfig",
    "default_twin",
    "load_twin",
    "parse_twin",
    "resolve_twin",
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
            is about 0.13 m away in y; the stack scenes use (0.06, 0.13).
        max_tries: rejection-sampling attempts before the sampler gives up.
    """

    min_gripper_distance: float = 0.10
    min_object_distance: float = 0.06
    min_goal_distance: float = 0.10
    goal_keepout: Vec2 = (0.0, 0.0)
    max_tries: int = 1000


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


# --------------------------------------------------------------------------------------------
# strict TOML reading
# --------------------------------------------------------------------------------------------


class _Table:
    """A TOML table being read; every read key is recorded so leftovers can be reported."""

    def __init__(self, data: Any, where: str, origin: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"{origin}: field {where!r} must be a table, got {data!r}")
        self.data: dict[str, Any] = data
        self.where = where
        self.origin = origin
        self.used: set[str] = set()

    def name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, value: Any, valid: str) -> ConfigError:
        return ConfigError(f"{self.origin}: field {self.name(key)!r} = {value!r} is invalid; {valid}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, required: bool, valid: str = "") -> Any:
        self.used.add(key)
        if key not in self.data:
            if required:
                hint = f"; {valid}" if valid else ""
                raise ConfigError(f"{self.origin}: missing field {self.name(key)!r}{hint}")
            return None
        return self.data[key]

    def number(
        self,
        key: str,
        default: float | None = None,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
        unit: str = "",
    ) -> float:
        valid = f"expected a number in {_interval(lo, hi, lo_open)}{_unit(unit)}"
        value = self.raw(key, required=default is None, valid=valid)
        if value is None:
            assert default is not None
            return default
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(key, value, valid)
        if value < lo or value > hi or (lo_open and value == lo):
            raise self.fail(key, value, valid)
        return float(value)

    def boolean(self, key: str, default: bool) -> bool:
        value = self.raw(key, required=False)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.fail(key, value, "expected true or false")
        return value

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        value = self.raw(key, required=False)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, value, f"expected an integer in [{lo}, {hi}]")
        if not lo <= value <= hi:
            raise self.fail(key, value, f"expected an integer in [{lo}, {hi}]")
        return int(value)

    def vector(
        self,
        key: str,
        n: int,
        required: bool = True,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
        unit: str = "",
    ) -> tuple[float, ...] | None:
        valid = f"expected a list of {n} numbers in {_interval(lo, hi, lo_open)}{_unit(unit)}"
        value = self.raw(key, required=required, valid=valid)
        if value is None:
            return None
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(key, value, valid)
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise self.fail(key, value, valid)
            if v < lo or v > hi or (lo_open and v == lo):
                raise self.fail(key, value, valid)
            out.append(float(v))
        return tuple(out)

    def string(self, key: str, choices: Sequence[str] | None = None, default: str | None = None) -> str:
        valid = f"valid choices: {', '.join(choices)}" if choices is not None else "expected a string"
        value = self.raw(key, required=default is None, valid=valid)
        if value is None:
            assert default is not None
            return default
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise self.fail(key, value, valid)
        return value

    def table(self, key: str, required: bool = True) -> _Table | None:
        value = self.raw(key, required=required, valid=f"expected a [{self.name(key)}] table")
        if value is None:
            return None
        return _Table(value, self.name(key), self.origin)

    def array_of_tables(self, key: str, required: bool = True) -> list[_Table]:
        value = self.raw(key, required=required, valid=f"expected [[{self.name(key)}]] tables")
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(key, value, "expected an array of tables ([[...]])")
        return [_Table(v, f"{self.name(key)}[{i}]", self.origin) for i, v in enumerate(value)]

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ConfigError(
                f"{self.origin}: unknown field {self.name(unknown[0])!r}; valid fields"
                f"{' of ' + repr(self.where) if self.where else ''}: {', '.join(sorted(self.used))}"
            )


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _interval(lo: float, hi: float, lo_open: bool) -> str:
    left = "(" if lo_open or lo == -math.inf else "["
    right = ")" if hi == math.inf else "]"
    return f"{left}{_fmt(lo)}, {_fmt(hi)}{right}"


def _fmt(x: float) -> str:
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    return f"{x:g}"


def _v2(t: tuple[float, ...] | None) -> Vec2 | None:
    return None if t is None else (t[0], t[1])


def _v3(t: tuple[float, ...] | None) -> Vec3 | None:
    return None if t is None else (t[0], t[1], t[2])


def _rgba(t: tuple[float, ...] | None, default: Rgba) -> Rgba:
    return default if t is None else (t[0], t[1], t[2], t[3])


def _read_physics(t: _Table | None) -> PhysicsConfig:
    if t is None:
        return PhysicsConfig()
    cfg = PhysicsConfig(
        timestep=t.number("timestep", 0.002, lo=1e-4, hi=0.01, unit="s"),
        substeps=t.integer("substeps", 20, lo=1, hi=500),
        action_scale=t.number("action_scale", 0.05, lo=0.0, hi=0.2, lo_open=True, unit="m"),
        slide_kp=t.number("slide_kp", 2000.0, lo=0.0, hi=1e5, lo_open=True, unit="N/m"),
        slide_kv=t.number("slide_kv", 100.0, lo=0.0, hi=1e4, unit="N s/m"),
        slide_force=t.number("slide_force", 60.0, lo=0.0, hi=1000.0, lo_open=True, unit="N"),
        gripper_kp=t.number("gripper_kp", 1000.0, lo=0.0, hi=1e5, lo_open=True, unit="N/m"),
        gripper_kv=t.number("gripper_kv", 20.0, lo=0.0, hi=1e4, unit="N s/m"),
        gripper_force=t.number("gripper_force", 30.0, lo=0.0, hi=70.0, lo_open=True, unit="N"),
        finger_damping=t.number("finger_damping", 2.0, lo=0.0, hi=1e4, unit="N s/m"),
        gripper_mode=t.string("gripper_mode", ("binary", "proportional", "closed"), "binary"),
        gripper_gain=t.number("gripper_gain", 4.0, lo=0.0, hi=100.0, lo_open=True),
        hand_clearance=t.number("hand_clearance", 0.009, lo=0.0, hi=0.05, unit="m"),
        gripper_blocking=t.boolean("gripper_blocking", True),
        gripper_settle_speed=t.number("gripper_settle_speed", 0.01, lo=0.0, hi=1.0, lo_open=True,
                                      unit="m/s"),
        tcp_limits=t.boolean("tcp_limits", True),
        tcp_mass=_v3(t.vector("tcp_mass", 3, required=False, lo=HAND_MASS, hi=50.0, unit="kg"))
        or DEFAULT_TCP_MASS,
        tcp_bandwidth=t.number("tcp_bandwidth", 110.0, lo=1.0, hi=2000.0, unit="rad/s"),
        tcp_damping_ratio=t.number("tcp_damping_ratio", 1.1, lo=0.1, hi=10.0),
        tcp_force=_v3(t.vector("tcp_force", 3, required=False, lo=0.0, hi=1000.0, lo_open=True, unit="N"))
        or (15.0, 15.0, 30.0),
        tcp_max_speed=_v3(t.vector("tcp_max_speed", 3, required=False, lo=0.0, hi=3.0, lo_open=True,
                                   unit="m/s")) or DEFAULT_TCP_MAX_SPEED,
        tcp_max_accel=_v3(t.vector("tcp_max_accel", 3, required=False, lo=0.0, hi=9.0, lo_open=True,
                                   unit="m/s^2")) or DEFAULT_TCP_MAX_ACCEL,
        grasp_needs_object=t.boolean("grasp_needs_object", True),
        housing_clearance=t.number("housing_clearance", 0.008, lo=0.0, hi=0.05, unit="m"),
        release_height=t.number("release_height", 0.01, lo=0.0, hi=0.5, unit="m"),
    )
    t.finish()
    return cfg


def _read_table(t: _Table) -> TableConfig:
    center = _v3(t.vector("center", 3, unit="m"))
    size = _v3(t.vector("size", 3, lo=0.0, hi=5.0, lo_open=True, unit="m"))
    assert center is not None and size is not None
    cfg = TableConfig(
        center=center,
        size=size,
        yaw=t.number("yaw", 0.0, lo=-math.pi, hi=math.pi, unit="rad"),
        friction=t.number("friction", 1.0, lo=0.0, hi=5.0, lo_open=True),
    )
    t.finish()
    return cfg


def _read_gripper(t: _Table) -> GripperConfig:
    start = _v3(t.vector("start", 3, unit="m"))
    low = _v3(t.vector("bounds_low", 3, unit="m"))
    high = _v3(t.vector("bounds_high", 3, unit="m"))
    assert start is not None and low is not None and high is not None
    width = t.number("start_width", HAND_MAX_WIDTH, lo=0.0, hi=HAND_MAX_WIDTH, unit="m")
    for i, axis in enumerate("xyz"):
        if not low[i] < high[i]:
            raise t.fail("bounds_high", list(high), f"each entry must exceed bounds_low = {list(low)} "
                         f"(axis {axis})")
        if not low[i] <= start[i] <= high[i]:
            raise t.fail("start", list(start), f"must lie inside bounds_low = {list(low)} .. "
                         f"bounds_high = {list(high)} (axis {axis})")
    t.finish()
    return GripperConfig(start=start, bounds_low=low, bounds_high=high, start_width=width)


def _read_object(t: _Table, index: int) -> ObjectConfig:
    shape = t.string("shape", OBJECT_SHAPES, default="box")
    size = _v3(t.vector("size", 3, lo=0.005, hi=0.5, unit="m"))
    assert size is not None
    if shape == "cylinder" and size[0] != size[1]:
        raise t.fail("size", list(size), "a cylinder's size is [diameter, diameter, height]")
    mass = t.number("mass", lo=0.0, hi=5.0, lo_open=True, unit="kg")
    friction = t.number("friction", 1.0, lo=0.0, hi=5.0, lo_open=True)
    start = t.vector("start", 3, required=False)
    low = _v2(t.vector("start_low", 2, required=False, unit="m"))
    high = _v2(t.vector("start_high", 2, required=False, unit="m"))
    rgba = _rgba(t.vector("rgba", 4, required=False, lo=0.0, hi=1.0), _PALETTE[index % len(_PALETTE)])
    if start is not None and (low is not None or high is not None):
        raise ConfigError(f"{t.origin}: {t.where} has both 'start' and 'start_low'/'start_high'; "
                          "give a fixed start [x, y, yaw] or a region, not both")
    if start is None:
        if low is None or high is None:
            missing = "start_low" if low is None else "start_high"
            raise ConfigError(f"{t.origin}: missing field {t.name(missing)!r} (an object needs "
                              "'start' = [x, y, yaw] or both 'start_low' and 'start_high' = [x, y])")
        if not (low[0] <= high[0] and low[1] <= high[1]):
            raise t.fail("start_high", list(high), f"must be >= start_low = {list(low)} in x and y")
    elif not -math.pi <= start[2] <= math.pi:
        raise t.fail("start", list(start), "yaw (third entry) must lie in [-pi, pi] [rad]")
    t.finish()
    return ObjectConfig(
        shape=shape,  # type: ignore[arg-type]
        size=size,
        mass=mass,
        friction=friction,
        start=None if start is None else (start[0], start[1], start[2]),
        start_low=low,
        start_high=high,
        rgba=rgba,
    )


def _read_goals(t: _Table | None) -> GoalConfig | None:
    if t is None:
        return None
    low = _v2(t.vector("low", 2, unit="m"))
    high = _v2(t.vector("high", 2, unit="m"))
    assert low is not None and high is not None
    if not (low[0] <= high[0] and low[1] <= high[1]):
        raise t.fail("high", list(high), f"must be >= low = {list(low)} in x and y")
    height = _v2(t.vector("height", 2, required=False, lo=0.0, hi=1.0, unit="m")) or (0.0, 0.0)
    if height[0] > height[1]:
        raise t.fail("height", list(height), "expected [min, max] with min <= max")
    p_air = t.number("air_probability", 0.0, lo=0.0, hi=1.0)
    fixed_raw = t.raw("fixed", required=False)
    fixed: tuple[Vec3, ...] | None = None
    if fixed_raw is not None:
        valid = "expected an array of [x, y, z] goal centres [m]"
        if not isinstance(fixed_raw, list) or not fixed_raw:
            raise t.fail("fixed", fixed_raw, valid)
        rows = []
        for row in fixed_raw:
            if (not isinstance(row, list) or len(row) != 3 or any(
                    isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                    for v in row)):
                raise t.fail("fixed", fixed_raw, valid)
            rows.append((float(row[0]), float(row[1]), float(row[2])))
        fixed = tuple(rows)
    t.finish()
    return GoalConfig(low=low, high=high, height=height, air_probability=p_air, fixed=fixed)


def _read_sampling(t: _Table | None) -> SamplingConfig:
    if t is None:
        return SamplingConfig()
    cfg = SamplingConfig(
        min_gripper_distance=t.number("min_gripper_distance", 0.10, lo=0.0, hi=1.0, unit="m"),
        min_object_distance=t.number("min_object_distance", 0.06, lo=0.0, hi=1.0, unit="m"),
        min_goal_distance=t.number("min_goal_distance", 0.10, lo=0.0, hi=1.0, unit="m"),
        goal_keepout=_v2(t.vector("goal_keepout", 2, required=False, lo=0.0, hi=1.0, unit="m"))
        or (0.0, 0.0),
        max_tries=t.integer("max_tries", 1000, lo=1, hi=1_000_000),
    )
    t.finish()
    return cfg


def _read_shelf(t: _Table | None) -> ShelfConfig | None:
    if t is None:
        return None
    layers = []
    for lt in t.array_of_tables("layers"):
        center = _v3(lt.vector("center", 3, unit="m"))
        size = _v3(lt.vector("size", 3, lo=0.0, hi=2.0, lo_open=True, unit="m"))
        assert center is not None and size is not None
        lt.finish()
        layers.append(ShelfLayer(center=center, size=size))
    if not layers:
        raise ConfigError(f"{t.origin}: field 'shelf.layers' is empty; a shelf needs at least one layer")
    cfg = ShelfConfig(
        layers=tuple(layers),
        post_size=t.number("post_size", 0.015, lo=0.0, hi=0.1, unit="m"),
        friction=t.number("friction", 1.0, lo=0.0, hi=5.0, lo_open=True),
        rgba=_rgba(t.vector("rgba", 4, required=False, lo=0.0, hi=1.0), ShelfConfig.rgba),
    )
    t.finish()
    return cfg


def parse_twin(data: dict[str, Any], origin: str = "<twin>") -> TwinConfig:
    """Build a :class:`TwinConfig` from parsed TOML data and check it.

    Args:
        data: the TOML document as a dictionary.
        origin: file name used in error messages.

    Returns:
        The checked configuration (geometry checked by :func:`check_twin`, the task's own
        requirements by its ``check_config``).

    Raises:
        ConfigError: on any missing, unknown, mistyped or out-of-range field, naming it.
    """
    from franka_icem.tasks import TASK_NAMES, get_task

    root = _Table(data, "", origin)
    task = root.string("task", TASK_NAMES)
    description = root.string("description", default="")
    table = root.table("table")
    gripper = root.table("gripper")
    assert table is not None and gripper is not None
    objects = tuple(_read_object(t, i) for i, t in enumerate(root.array_of_tables("objects",
                                                                                 required=False)))
    cfg = TwinConfig(
        task=task,
        description=description,
        table=_read_table(table),
        gripper=_read_gripper(gripper),
        objects=objects,
        goals=_read_goals(root.table("goals", required=get_task(task).uses_goal_table)),
        sampling=_read_sampling(root.table("sampling", required=False)),
        physics=_read_physics(root.table("physics", required=False)),
        shelf=_read_shelf(root.table("shelf", required=False)),
    )
    root.finish()
    check_twin(cfg, origin)
    get_task(task).check_config(cfg, origin)
    return cfg


def load_twin(path: str | Path) -> TwinConfig:
    """Read and check a twin description from a TOML file.

    Args:
        path: the ``.toml`` file.

    Returns:
        The configuration, with ``source`` and ``source_sha256`` set.

    Raises:
        ConfigError: if the file is missing, not valid TOML, or any field is invalid.
    """
    from franka_icem.io_utils import read_input_text

    p = Path(path)
    text = read_input_text(p, "twin file", ConfigError)
    raw = text.encode("utf-8")  # the file's bytes (valid UTF-8 round-trips exactly)
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ConfigError(f"twin file {str(p)!r} is not valid TOML: {exc}") from exc
    cfg = parse_twin(data, origin=str(p))
    from dataclasses import replace

    return replace(cfg, source=p.resolve(), source_sha256=hashlib.sha256(raw).hexdigest())


def default_twin(task_name: str) -> TwinConfig:
    """The default twin of a task, ``scenes/<task_name>.toml``.

    Raises:
        ConfigError: if ``task_name`` is not a known task (the message lists the valid names).
    """
    from franka_icem.tasks import TASK_NAMES

    if task_name not in TASK_NAMES:
        raise ConfigError(f"unknown task {task_name!r}; valid tasks: {', '.join(TASK_NAMES)}")
    return load_twin(scenes_dir() / f"{task_name}.toml")


def resolve_twin(task: str | None, twin: str | Path | None) -> TwinConfig:
    """The twin for a ``--task`` / ``--twin FILE`` pair of options: the file, else the default.

    Args:
        task: task name, or ``None`` to take the file's.
        twin: a twin file, or ``None`` for ``scenes/<task>.toml``.

    Raises:
        ConfigError: if neither is given, or the file is for another task than ``task``.
    """
    if twin is not None:
        cfg = load_twin(twin)
        if task is not None and task != cfg.task:
            raise ConfigError(f"--task {task!r} does not match the twin file {str(twin)!r}, which is "
                              f"for task {cfg.task!r}")
        return cfg
    if task is None:
        raise ConfigError("give --task (and optionally --twin FILE)")
    return default_twin(task)


# --------------------------------------------------------------------------------------------
# geometric consistency
# --------------------------------------------------------------------------------------------


def _box_corners(low: Sequence[float], high: Sequence[float]) -> Array:
    return np.array([[x, y] for x in (low[0], high[0]) for y in (low[1], high[1])])


def check_twin(cfg: TwinConfig, origin: str = "<twin>") -> None:
    """Check the geometry of a twin description that every task needs.

    - a hand that stays closed (``gripper_mode = "closed"``) starts closed;
    - the workspace's lowest TCP height is not below the table top;
    - every object's start (fixed, or the whole start region) lies on the table, at least the
      object's footprint radius inside its edges, and inside the gripper's xy workspace;
    - fixed starts do not overlap each other or a shelf board's footprint;
    - shelf boards lie on the table and above its top.

    Raises:
        ConfigError: naming the object or layer, the bad value and the rule.
    """
    table = cfg.table
    g = cfg.gripper
    if cfg.physics.gripper_mode == "closed" and g.start_width != 0.0:
        raise ConfigError(f"{origin}: field 'gripper.start_width' = {g.start_width:g} is invalid with "
                          "physics.gripper_mode = 'closed'; expected 0 (the hand stays closed)")
    if g.bounds_low[2] < table.top_z:
        raise ConfigError(f"{origin}: field 'gripper.bounds_low' = {list(g.bounds_low)} is invalid; "
                          f"its z must not be below the table top z = {table.top_z:g} m")
    lo_xy, hi_xy = np.array(g.bounds_low[:2]), np.array(g.bounds_high[:2])
    fixed_xy: list[tuple[int, Array]] = []
    for i, obj in enumerate(cfg.objects):
        name = f"objects[{i}]"
        value: object
        if obj.start is not None:
            pts = np.array([obj.start[:2]])
            what, value = "start", list(obj.start)
            fixed_xy.append((i, pts[0]))
        else:
            assert obj.start_low is not None and obj.start_high is not None
            pts = _box_corners(obj.start_low, obj.start_high)
            what, value = "start_low/start_high", [list(obj.start_low), list(obj.start_high)]
        if not np.all(table.contains_xy(pts, margin=obj.footprint_radius)):
            raise ConfigError(
                f"{origin}: object {name}.{what} = {value} lies outside the table (table centre "
                f"{list(table.center[:2])}, size {list(table.size[:2])}, yaw {table.yaw:g}; the object "
                f"must stay {obj.footprint_radius:.3f} m inside the edges)")
        if np.any(pts < lo_xy - 1e-9) or np.any(pts > hi_xy + 1e-9):
            raise ConfigError(
                f"{origin}: object {name}.{what} = {value} lies outside the gripper workspace "
                f"x in [{lo_xy[0]:g}, {hi_xy[0]:g}], y in [{lo_xy[1]:g}, {hi_xy[1]:g}] m")
    for a in range(len(fixed_xy)):
        for b in range(a + 1, len(fixed_xy)):
            ia, pa = fixed_xy[a]
            ib, pb = fixed_xy[b]
            need = cfg.objects[ia].footprint_radius + cfg.objects[ib].footprint_radius
            dist = float(np.linalg.norm(pa - pb))
            if dist < need:
                raise ConfigError(
                    f"{origin}: objects[{ia}].start and objects[{ib}].start overlap: centres "
                    f"{dist:.3f} m apart, need at least {need:.3f} m")
    if cfg.shelf is not None:
        for k, layer in enumerate(cfg.shelf.layers):
            corners = _box_corners(
                [layer.center[0] - 0.5 * layer.size[0], layer.center[1] - 0.5 * layer.size[1]],
                [layer.center[0] + 0.5 * layer.size[0], layer.center[1] + 0.5 * layer.size[1]])
            if not np.all(table.contains_xy(corners)):
                raise ConfigError(f"{origin}: field 'shelf.layers[{k}].center' = {list(layer.center)} "
                                  "puts the board outside the table")
            if layer.top_z - layer.size[2] <= table.top_z:
                raise ConfigError(f"{origin}: field 'shelf.layers[{k}].center' = {list(layer.center)} "
                                  f"puts the board's underside at or below the table top z = "
                                  f"{table.top_z:g} m")
            for i, p in fixed_xy:
                if layer.contains_xy(p, margin=-cfg.objects[i].footprint_radius):
                    raise ConfigError(f"{origin}: objects[{i}].start = {list(cfg.objects[i].start or ())}"
                                      f" lies under shelf layer {k}")

