"""Read a twin description from parsed TOML with the strict reader (:mod:`franka_icem.toml_reader`).

:func:`read_twin_data` builds and geometry-checks a :class:`~franka_icem.scene.config.TwinConfig`.
It knows nothing about the tasks: the valid task names and which tasks need a ``[goals]`` table
come in as data, and the per-task checks are :func:`franka_icem.twin.config.parse_twin`'s.
Unknown keys, missing fields, wrong types and out-of-range values raise
:class:`~franka_icem.errors.ConfigError` naming the field, the bad value and what is valid.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.gripper import HAND_MAX_WIDTH
from franka_icem.scene.checks import check_twin
from franka_icem.scene.config import (
    _PALETTE,
    DEFAULT_TCP_MASS,
    DEFAULT_TCP_MAX_ACCEL,
    DEFAULT_TCP_MAX_SPEED,
    HAND_MASS,
    OBJECT_SHAPES,
    GoalConfig,
    GripperConfig,
    ObjectConfig,
    PhysicsConfig,
    Rgba,
    RobustnessEnvelope,
    SamplingConfig,
    ShelfConfig,
    ShelfLayer,
    TableConfig,
    TwinConfig,
    Vec2,
    Vec3,
)
from franka_icem.toml_reader import TomlTable

__all__ = ["read_twin_data"]


def _v2(t: tuple[float, ...] | None) -> Vec2 | None:
    return None if t is None else (t[0], t[1])


def _v3(t: tuple[float, ...] | None) -> Vec3 | None:
    return None if t is None else (t[0], t[1], t[2])


def _rgba(t: tuple[float, ...] | None, default: Rgba) -> Rgba:
    return default if t is None else (t[0], t[1], t[2], t[3])


def _read_physics(t: TomlTable | None) -> PhysicsConfig:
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
        setdown_brake=t.boolean("setdown_brake", True),
        finger_brake=t.boolean("finger_brake", True),
        target_lead=t.number("target_lead", 0.003, lo=0.0, hi=0.5, unit="m"),
        bound_brake=t.boolean("bound_brake", False),
    )
    t.finish()
    return cfg


def _read_table(t: TomlTable) -> TableConfig:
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


def _read_gripper(t: TomlTable) -> GripperConfig:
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


def _read_object(t: TomlTable, index: int) -> ObjectConfig:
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


def _read_goals(t: TomlTable | None) -> GoalConfig | None:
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


def _read_sampling(t: TomlTable | None) -> SamplingConfig:
    if t is None:
        return SamplingConfig()
    cfg = SamplingConfig(
        min_gripper_distance=t.number("min_gripper_distance", 0.10, lo=0.0, hi=1.0, unit="m"),
        min_object_distance=t.number("min_object_distance", 0.06, lo=0.0, hi=1.0, unit="m"),
        min_goal_distance=t.number("min_goal_distance", 0.10, lo=0.0, hi=1.0, unit="m"),
        goal_keepout=_v2(t.vector("goal_keepout", 2, required=False, lo=0.0, hi=1.0, unit="m"))
        or (0.0, 0.0),
        object_keepout=_v2(t.vector("object_keepout", 2, required=False, lo=0.0, hi=1.0, unit="m"))
        or (0.0, 0.0),
        max_tries=t.integer("max_tries", 1000, lo=1, hi=1_000_000),
    )
    t.finish()
    return cfg


def _read_shelf(t: TomlTable | None) -> ShelfConfig | None:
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




def _read_robustness(t: TomlTable | None) -> RobustnessEnvelope:
    d = RobustnessEnvelope()
    if t is None:
        return d
    cfg = RobustnessEnvelope(
        object_position=t.number("object_position", d.object_position, lo=0.0, hi=0.05, unit="m"),
        object_yaw=t.number("object_yaw", d.object_yaw, lo=0.0, hi=math.pi, unit="rad"),
        object_size=t.number("object_size", d.object_size, lo=0.0, hi=0.01, unit="m"),
        friction=t.number("friction", d.friction, lo=0.0, hi=0.9),
        mass=t.number("mass", d.mass, lo=0.0, hi=0.9),
        table_height=t.number("table_height", d.table_height, lo=0.0, hi=0.02, unit="m"),
        gripper_delay=t.number("gripper_delay", d.gripper_delay, lo=0.0, hi=1.0, unit="s"),
        tracking_delay=t.number("tracking_delay", d.tracking_delay, lo=0.0, hi=0.05, unit="s"),
    )
    t.finish()
    return cfg


def read_twin_data(data: dict[str, Any], origin: str, task_names: Sequence[str],
                   goal_tasks: Collection[str]) -> TwinConfig:
    """Build a :class:`TwinConfig` from parsed TOML data and check its geometry.

    Args:
        data: the TOML document as a dictionary.
        origin: file name used in error messages.
        task_names: the valid values of the ``task`` field.
        goal_tasks: the tasks whose twin needs a ``[goals]`` table.

    Returns:
        The configuration, geometry checked by :func:`~franka_icem.scene.checks.check_twin`
        (not yet the task's own requirements).

    Raises:
        ConfigError: on any missing, unknown, mistyped or out-of-range field, naming it.
    """
    root = TomlTable(data, "", origin)
    task = root.string("task", task_names)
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
        goals=_read_goals(root.table("goals", required=task in goal_tasks)),
        sampling=_read_sampling(root.table("sampling", required=False)),
        physics=_read_physics(root.table("physics", required=False)),
        shelf=_read_shelf(root.table("shelf", required=False)),
        robustness=_read_robustness(root.table("robustness", required=False)),
    )
    root.finish()
    check_twin(cfg, origin)
    return cfg
