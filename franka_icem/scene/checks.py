"""Geometric consistency of a twin description, the checks every task needs (see
:func:`check_twin`; the per-task checks are each task's ``check_config``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.scene.config import TwinConfig

__all__ = ["check_twin"]

Array = NDArray[np.float64]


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

