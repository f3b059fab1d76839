"""One robustness trial's table: a :class:`Perturbation` drawn from the twin's envelope, and the
perturbed twin description, episode and replay settings it makes.

Every quantity of :class:`~franka_icem.scene.config.RobustnessEnvelope` is drawn independently
and uniformly within its bound, from a generator seeded by ``(seed, trial)``: trial ``t`` of seed
``s`` is the same table on every machine and whatever the number of workers, so the worst trial
of a run is reproduced by its two numbers (``franka-icem robustness FILE --seed s --trial t``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.replay.config import ReplayConfig
from franka_icem.scene.config import RobustnessEnvelope, ShelfLayer, TwinConfig
from franka_icem.tasks import Episode

__all__ = ["Perturbation", "draw_perturbation", "perturb_replay_config", "perturb_scene"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Perturbation:
    """How one trial's table differs from the twin.

    Attributes:
        seed, trial: the generator's seed ``(seed, trial)``.
        object_offset: (n_obj, 2) [m] start x, y shift of each object.
        object_yaw: (n_obj,) [rad] start yaw change of each object.
        object_size: (n_obj, 3) [m] change of each object's extents (a cylinder's two diameters
            change together).
        object_friction: (n_obj,) factor on each object's sliding friction.
        object_mass: (n_obj,) factor on each object's mass.
        table_friction: factor on the table's sliding friction.
        table_height: [m] shift of the table top and everything standing on it.
        gripper_delay: [s] how late every hand call starts.
        tracking_delay: [s] how late the arm's servos see the command (whole samples).
    """

    seed: int
    trial: int
    object_offset: Array
    object_yaw: Array
    object_size: Array
    object_friction: Array
    object_mass: Array
    table_friction: float
    table_height: float
    gripper_delay: float
    tracking_delay: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy: lengths in m, angles in rad, delays in s."""
        return {
            "seed": self.seed, "trial": self.trial,
            "object_offset": self.object_offset.tolist(), "object_yaw": self.object_yaw.tolist(),
            "object_size": self.object_size.tolist(),
            "object_friction": self.object_friction.tolist(), "object_mass": self.object_mass.tolist(),
            "table_friction": self.table_friction, "table_height": self.table_height,
            "gripper_delay": self.gripper_delay, "tracking_delay": self.tracking_delay,
        }


def draw_perturbation(envelope: RobustnessEnvelope, twin: TwinConfig, seed: int, trial: int) -> Perturbation:
    """Trial ``trial`` of seed ``seed``: every quantity uniform within the envelope.

    The draws come in a fixed order from ``numpy.random.default_rng([seed, trial])``.
    """
    rng = np.random.default_rng([int(seed), int(trial)])
    n = twin.n_objects
    e = envelope

    def within(bound: float, shape: int | tuple[int, ...] | None = None) -> Any:
        return rng.uniform(-bound, bound, shape)

    offset = within(e.object_position, (n, 2))
    yaw = within(e.object_yaw, n)
    size = within(e.object_size, (n, 3))
    for i, obj in enumerate(twin.objects):
        if obj.shape == "cylinder":
            size[i, 1] = size[i, 0]
    friction = 1.0 + within(e.friction, n)
    mass = 1.0 + within(e.mass, n)
    table_friction = 1.0 + float(within(e.friction))
    table_height = float(within(e.table_height))
    gripper_delay = float(rng.uniform(0.0, e.gripper_delay))
    tracking_delay = round(float(rng.uniform(0.0, e.tracking_delay)) / SAMPLE_PERIOD) * SAMPLE_PERIOD
    return Perturbation(seed=int(seed), trial=int(trial), object_offset=offset, object_yaw=yaw,
                        object_size=size, object_friction=friction, object_mass=mass,
                        table_friction=table_friction, table_height=table_height,
                        gripper_delay=gripper_delay, tracking_delay=tracking_delay)


def _yawed(quat: Array, yaw: float) -> Array:
    """``quat`` (w, x, y, z) turned by ``yaw`` about the world z axis."""
    turn = np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])
    out = np.empty(4)
    mujoco.mju_mulQuat(out, turn, np.asarray(quat, dtype=np.float64))
    return out


def perturb_scene(twin: TwinConfig, episode: Episode, p: Perturbation) -> tuple[TwinConfig, Episode]:
    """The twin description and episode of the trial's table.

    Objects change size, mass and friction; the table moves by ``table_height`` with the shelf,
    the objects (which also rise by half their height change, so they still rest on it) and the
    goals; object starts shift in x, y and turn about z. The goals' x, y stay: they are where the
    user wants the objects.
    """
    def resized(size: tuple[float, float, float], delta: Array) -> tuple[float, float, float]:
        return (float(size[0] + delta[0]), float(size[1] + delta[1]), float(size[2] + delta[2]))

    objects = tuple(
        dataclasses.replace(obj, size=resized(obj.size, p.object_size[i]),
                            mass=float(obj.mass * p.object_mass[i]),
                            friction=float(obj.friction * p.object_friction[i]))
        for i, obj in enumerate(twin.objects))
    cx, cy, cz = twin.table.center
    table = dataclasses.replace(twin.table, center=(cx, cy, cz + p.table_height),
                                friction=float(twin.table.friction * p.table_friction))
    shelf = twin.shelf
    if shelf is not None:
        shelf = dataclasses.replace(shelf, layers=tuple(
            ShelfLayer(center=(layer.center[0], layer.center[1], layer.center[2] + p.table_height),
                       size=layer.size) for layer in shelf.layers))
    cfg = dataclasses.replace(twin, objects=objects, table=table, shelf=shelf)

    start = np.array(episode.object_start, dtype=np.float64, copy=True)
    for i in range(episode.n_objects):
        start[i, :2] += p.object_offset[i]
        start[i, 2] += p.table_height + 0.5 * p.object_size[i, 2]
        start[i, 3:] = _yawed(start[i, 3:], float(p.object_yaw[i]))
    goals = np.array(episode.goals, dtype=np.float64, copy=True)
    if goals.size:
        goals[:, 2] += p.table_height
    ep = dataclasses.replace(episode, object_start=start,
                             object_size=np.asarray(episode.object_size) + p.object_size, goals=goals)
    return cfg, ep


def perturb_replay_config(config: ReplayConfig, p: Perturbation) -> ReplayConfig:
    """The replay settings of the trial: its hand-call and tracking delays."""
    return dataclasses.replace(config, gripper_delay=p.gripper_delay, tracking_delay=p.tracking_delay)
