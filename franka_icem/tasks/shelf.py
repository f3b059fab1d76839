"""``shelf1`` and ``shelf2``: pick objects from the table and place them on shelf layers.

The twin's shelf is a set of boards (by default stepped, so a gripper pointing down reaches each
layer from above). ``shelf1`` puts one object on a random layer; ``shelf2`` puts two objects on two
different random layers, object 0 on the lower one (so the redesigned reward's height term
``max(h_1 - h_0, 0)`` points the right way). A goal is a point on its board: xy uniform inside the
board, ``goal_margin`` plus the object's footprint radius from its edges, z the object's resting
height on the board. Success: each object within 0.05 m of its goal, at rest and released.
The episode's ``extras["boards"]`` lists every board as centre and half extents [m], for the
staged reward's obstacle term.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from franka_icem.errors import ConfigError
from franka_icem.tasks.base import Episode
from franka_icem.tasks.multi_object import PlacementTask
from franka_icem.tasks.sampling import sample_object_starts

if TYPE_CHECKING:
    from franka_icem.scene.config import ShelfLayer, TwinConfig

__all__ = ["Shelf1Task", "Shelf2Task", "layer_goal"]

GOAL_MARGIN = 0.01
"""Extra distance [m] of a goal's footprint from its board's edges."""
SHELF_CLEARANCE = 0.05
"""Free height [m] the workspace must leave above an object resting on the top layer."""


def layer_goal(rng: np.random.Generator, layer: ShelfLayer, footprint_radius: float,
               half_height: float) -> np.ndarray:
    """A goal centre (3,) [m] on a board: xy uniform inside it, z resting on it."""
    half = 0.5 * np.array(layer.size[:2]) - footprint_radius - GOAL_MARGIN
    half = np.maximum(half, 0.0)
    u = rng.uniform(-1.0, 1.0, size=2)
    xy = np.array(layer.center[:2]) + u * half
    return np.array([xy[0], xy[1], layer.top_z + half_height])


class Shelf1Task(PlacementTask):
    """One object onto a random shelf layer."""

    name: ClassVar[str] = "shelf1"
    description: ClassVar[str] = "pick one object and place it on a random shelf layer"
    n_objects: ClassVar[int] = 1
    needs_shelf: ClassVar[bool] = True
    uses_goal_table: ClassVar[bool] = False
    default_episode_length: ClassVar[int] = 1000

    def check_config(self, cfg: TwinConfig, origin: str = "<twin>") -> None:
        super().check_config(cfg, origin)
        assert cfg.shelf is not None
        blo, bhi = np.array(cfg.gripper.bounds_low), np.array(cfg.gripper.bounds_high)
        tallest = max(o.size[2] for o in cfg.objects)
        for k, layer in enumerate(cfg.shelf.layers):
            c = np.array(layer.center)
            if np.any(c[:2] < blo[:2]) or np.any(c[:2] > bhi[:2]):
                raise ConfigError(f"{origin}: shelf.layers[{k}].center = {c.tolist()} lies outside the "
                                  f"gripper workspace x in [{blo[0]:g}, {bhi[0]:g}], y in "
                                  f"[{blo[1]:g}, {bhi[1]:g}] m")
            need = layer.top_z + tallest + SHELF_CLEARANCE
            if need > bhi[2]:
                raise ConfigError(f"{origin}: shelf.layers[{k}] (top z = {layer.top_z:g} m) needs the "
                                  f"TCP up to z = {need:.3f} m, above gripper.bounds_high z = "
                                  f"{bhi[2]:g} m")

    def sample_episode(self, rng: np.random.Generator, cfg: TwinConfig,
                       seed: int | None = None) -> Episode:
        assert cfg.shelf is not None
        n_layers = len(cfg.shelf.layers)
        chosen = rng.choice(n_layers, size=self.n_objects, replace=False)
        layers = sorted((int(k) for k in chosen), key=lambda k: cfg.shelf.layers[k].top_z)  # type: ignore[union-attr]
        goals = np.array([
            layer_goal(rng, cfg.shelf.layers[k], obj.footprint_radius, obj.half_height)
            for k, obj in zip(layers, cfg.objects, strict=True)
        ])
        starts = sample_object_starts(rng, cfg)
        boards = [[b.center[0], b.center[1], b.top_z - 0.5 * b.size[2],
                   0.5 * b.size[0], 0.5 * b.size[1], 0.5 * b.size[2]] for b in cfg.shelf.layers]
        return self._object_episode(cfg, seed, starts, goals, layers=tuple(layers),
                                    extras={"boards": boards})


class Shelf2Task(Shelf1Task):
    """Two objects onto two different random layers, object 0 on the lower one."""

    name: ClassVar[str] = "shelf2"
    description: ClassVar[str] = "place two objects on two different random shelf layers"
    n_objects: ClassVar[int] = 2
    default_episode_length: ClassVar[int] = 1000
