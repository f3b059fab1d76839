"""A simulated FR3 for ``execute``: franky-sim's MuJoCo server on 127.0.0.1 with a twin's objects.

franky-sim (pip ``franky-sim``) serves an FR3 and a Franka Hand over libfranka's network protocol
(TCP 1337 robot, 1338 hand, UDP state at 1 kHz), so franky connects to it as to a real robot. Its
scene is an MJCF tree that may be extended before the server starts; :func:`add_twin_objects`
adds the twin's table, shelf and objects there, placed at the episode's starts, so the
simulator's final state can be checked with the task's own success test (:func:`task_outcome`).

The server binds 127.0.0.1 only (:class:`SimServerConfig` refuses anything else).
"""

from __future__ import annotations

import importlib
import logging
import math
import threading
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, RobotUnavailable
from franka_icem.gripper import HAND_MAX_WIDTH
from franka_icem.scene.config import TwinConfig
from franka_icem.tasks import Episode, StateBatch, get_task
from franka_icem.twin.builder import solid_inertia

__all__ = ["SIM_HOST", "SimFinalState", "SimServerConfig", "TaskOutcome", "add_twin_objects", "serve",
           "task_outcome"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

SIM_HOST = "127.0.0.1"
"""The only address the simulated robot binds (libfranka's ports are fixed, so one at a time)."""


@dataclass(frozen=True)
class SimServerConfig:
    """What the simulated robot starts with.

    Attributes:
        start_q: (7,) [rad] arm configuration at the start (None: franky-sim's default,
            ``[0, 0, 0, -1.57, 0, 1.57, 0.785]``).
        start_width: [m] finger opening at the start.
        twin: the twin whose table, shelf and objects are added (None: franky-sim's bare floor).
        episode: where the twin's objects start (required with ``twin`` when it has objects).
        host: must be ``127.0.0.1``.
        realtime: run at wall-clock speed (True) or as fast as it can (False).
    """

    start_q: tuple[float, ...] | None = None
    start_width: float = 0.08
    twin: TwinConfig | None = None
    episode: Episode | None = None
    host: str = SIM_HOST
    realtime: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.host != SIM_HOST:
            raise ConfigError(f"the simulated robot binds {SIM_HOST} only, got host {self.host!r}")
        if self.start_q is not None:
            q = np.asarray(self.start_q, dtype=np.float64)
            if q.shape != (7,) or not np.all(np.isfinite(q)):
                raise ConfigError(f"start_q must be 7 finite numbers [rad], got {self.start_q!r}")
        if not (math.isfinite(self.start_width) and 0.0 <= self.start_width <= HAND_MAX_WIDTH):
            raise ConfigError(f"start_width must lie in [0, {HAND_MAX_WIDTH}] m, got {self.start_width!r}")
        if self.twin is not None and self.twin.n_objects and self.episode is None:
            raise ConfigError("a twin with objects needs the episode that places them")
        if (self.twin is not None and self.episode is not None
                and self.episode.n_objects != self.twin.n_objects):
            raise ConfigError(f"the episode has {self.episode.n_objects} object(s), the twin "
                              f"{self.twin.n_objects}")


@dataclass(frozen=True)
class SimFinalState:
    """The simulator's state when it stopped.

    Attributes:
        q: (7,) [rad] arm; dq: (7,) [rad/s].
        tcp: (3,) [m] TCP position (franky-sim's kinematics, 0.1034 m below the flange).
        finger_width: [m].
        objects_pos: (n_obj, 3) [m]; objects_quat: (n_obj, 4) (w, x, y, z);
        objects_linvel: (n_obj, 3) [m/s].
        sim_time: [s] simulated time since the server started.
    """

    q: Array
    dq: Array
    tcp: Array
    finger_width: float
    objects_pos: Array
    objects_quat: Array
    objects_linvel: Array
    sim_time: float

    def to_dict(self) -> dict[str, Any]:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class TaskOutcome:
    """The task's success test on the simulator's final state.

    Attributes:
        success: the task's own test (:meth:`Task.success`).
        goal_errors: (n,) [m] object (or TCP) distance to each goal.
        threshold: [m] the task's success distance.
    """

    success: bool
    goal_errors: Array
    threshold: float

    def describe(self) -> str:
        errs = ", ".join(f"{1e3 * e:.1f} mm" for e in self.goal_errors)
        return (f"task success: {self.success}; distance to goal: {errs} "
                f"(threshold {1e3 * self.threshold:.0f} mm)")


def _import_sim() -> tuple[Any, Any]:
    try:
        franky_sim = importlib.import_module("franky_sim")
        mujoco_simulator = importlib.import_module("franky_sim.mujoco_simulator")
    except ImportError as exc:
        raise RobotUnavailable(f"franky-sim is not available ({exc}); install the test extra: "
                               "pip install -e '.[test]'") from exc
    return franky_sim, mujoco_simulator


def _f(values: Any) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)



def add_twin_objects(worldbody: ET.Element, twin: TwinConfig, episode: Episode | None) -> None:
    """Add the twin's table, shelf and objects (free bodies at the episode's starts) to an MJCF
    ``<worldbody>``; the robot's base is at the origin and the table top at ``twin.table.top_z``.

    Geometry, masses and friction are the twin's (``franka_icem.twin.builder``); contacts use
    MuJoCo's defaults (contype = conaffinity = 1), which collide with franky-sim's FR3.
    """
    t = twin.table
    top = t.top_z
    yaw = [math.cos(0.5 * t.yaw), 0.0, 0.0, math.sin(0.5 * t.yaw)]
    ET.SubElement(worldbody, "geom", name="fi_table", type="box",
                  size=_f([0.5 * t.size[0], 0.5 * t.size[1], 0.5 * t.size[2]]),
                  pos=_f([t.center[0], t.center[1], top - 0.5 * t.size[2]]), quat=_f(yaw),
                  friction=_f([t.friction, 0.005, 0.0001]), rgba="0.8 0.78 0.74 1")
    if twin.shelf is not None:
        sh = twin.shelf
        for k, layer in enumerate(sh.layers):
            lc, ls = layer.center, layer.size
            ET.SubElement(worldbody, "geom", name=f"fi_shelf_layer{k}", type="box",
                          size=_f([0.5 * s for s in ls]), pos=_f([lc[0], lc[1], lc[2] - 0.5 * ls[2]]),
                          friction=_f([sh.friction, 0.005, 0.0001]), rgba=_f(sh.rgba))
            if sh.post_size > 0:
                post_h = lc[2] - ls[2] - top
                half = 0.5 * sh.post_size
                for m, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
                    ET.SubElement(worldbody, "geom", name=f"fi_shelf_layer{k}_post{m}", type="box",
                                  size=_f([half, half, 0.5 * post_h]),
                                  pos=_f([lc[0] + sx * (0.5 * ls[0] - half),
                                          lc[1] + sy * (0.5 * ls[1] - half), top + 0.5 * post_h]),
                                  rgba=_f(sh.rgba))
    for i, obj in enumerate(twin.objects):
        pose = episode.object_start[i] if episode is not None else None
        pos = pose[:3] if pose is not None else [t.center[0], t.center[1], top + obj.half_height]
        quat = pose[3:] if pose is not None else [1.0, 0.0, 0.0, 0.0]
        body = ET.SubElement(worldbody, "body", name=f"fi_object{i}", pos=_f(pos), quat=_f(quat))
        ET.SubElement(body, "freejoint", name=f"fi_object{i}_joint")
        ET.SubElement(body, "inertial", pos="0 0 0", mass=f"{obj.mass:.9g}",
                      diaginertia=_f(solid_inertia(obj)))
        if obj.shape == "box":
            ET.SubElement(body, "geom", name=f"fi_object{i}", type="box",
                          size=_f([0.5 * s for s in obj.size]),
                          friction=_f([obj.friction, 0.005, 0.0001]), condim="3", rgba=_f(obj.rgba))
        else:
            ET.SubElement(body, "geom", name=f"fi_object{i}", type="cylinder",
                          size=_f([0.5 * obj.size[0], 0.5 * obj.size[2]]),
                          friction=_f([obj.friction, 0.005, 0.0001]), condim="3", rgba=_f(obj.rgba))


def _final_state(sim: Any, robot: Any, n_objects: int) -> SimFinalState:
    model, data = sim.model, sim.data
    import mujoco

    pos, quat, vel = np.zeros((n_objects, 3)), np.zeros((n_objects, 4)), np.zeros((n_objects, 3))
    for i in range(n_objects):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"fi_object{i}_joint")
        a, d = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
        pos[i], quat[i], vel[i] = data.qpos[a:a + 3], data.qpos[a + 3:a + 7], data.qvel[d:d + 3]
    inner = robot.inner_state
    q = np.array(inner.q, dtype=np.float64)
    tcp = np.array(robot.kinematics(q).translation, dtype=np.float64)
    return SimFinalState(q=q, dq=np.array(inner.dq, dtype=np.float64), tcp=tcp,
                         finger_width=float(robot.hand_width), objects_pos=pos, objects_quat=quat,
                         objects_linvel=vel, sim_time=float(data.time))


def task_outcome(final: SimFinalState, twin: TwinConfig, episode: Episode) -> TaskOutcome:
    """The twin's task's success test on the simulator's final state (arm taken at rest)."""
    task = get_task(twin.task)
    states = StateBatch(tcp=final.tcp, finger_width=np.asarray(final.finger_width),
                        objects_pos=final.objects_pos, objects_quat=final.objects_quat,
                        objects_linvel=final.objects_linvel, tcp_vel=np.zeros(3))
    ok = bool(np.asarray(task.success(states, episode)))
    n_obj = final.objects_pos.shape[0]
    if n_obj:
        errors = np.linalg.norm(final.objects_pos - episode.goals[:n_obj], axis=-1)
    else:
        errors = np.linalg.norm(final.tcp[None] - episode.goals[:1], axis=-1)
    return TaskOutcome(success=ok, goal_errors=errors, threshold=float(task.success_config.threshold))


def serve(config: SimServerConfig, stop: threading.Event,
          on_ready: Callable[[str], None] | None = None) -> SimFinalState:
    """Run franky-sim's MuJoCo FR3 on 127.0.0.1 until ``stop`` is set.

    Args:
        config: start state and scene.
        stop: set it (from another thread or a signal handler) to stop the server.
        on_ready: called with the host once clients can connect.

    Returns:
        The simulator's state when it stopped.

    Raises:
        RobotUnavailable: when franky-sim is missing or 127.0.0.1's ports 1337/1338 are taken.
    """
    franky_sim, mujoco_simulator = _import_sim()
    kwargs: dict[str, Any] = {"initial_hand_width": config.start_width}
    if config.start_q is not None:
        kwargs["initial_q"] = tuple(float(x) for x in config.start_q)
    n_obj = 0
    with mujoco_simulator.MujocoSimulator(enable_visualization=False) as sim:
        robot = sim.add_robot(**kwargs)
        if config.twin is not None:
            add_twin_objects(sim.worldbody, config.twin, config.episode)
            n_obj = config.twin.n_objects
        try:
            server = franky_sim.SimulationServer(sim, hostname_candidates=[config.host])
            server.init()
        except Exception as exc:
            raise RobotUnavailable(f"franky-sim cannot serve on {config.host} (ports 1337/1338 in use by "
                                   f"another robot server?): {exc}") from exc
        try:
            server.run_async(realtime=config.realtime)
            logger.info("franky-sim FR3 ready on %s", config.host)
            if on_ready is not None:
                on_ready(config.host)
            while not stop.wait(0.05):
                if server.async_thread is not None and not server.async_thread.is_alive():
                    raise RobotUnavailable("franky-sim's control loop stopped unexpectedly")
            server.running = False
            if server.async_thread is not None:
                server.async_thread.join(timeout=5.0)
            return _final_state(sim, robot, n_obj)
        finally:
            server.cleanup()
