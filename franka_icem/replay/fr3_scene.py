"""The FR3 replay scene of a twin: compiled model, an episode's start state and name -> id maps.

The scene is :func:`franka_icem.twin.builder.build_fr3_scene_spec` (our ``robots/fr3`` arm at the
origin with exactly the twin's table, shelf and objects), simulated at the FR3's command period:
one 1 ms MuJoCo step per trajectory sample (the arm model's own timestep, whatever the twin uses).
"""

from __future__ import annotations

import enum
import logging
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, ModelError
from franka_icem.gripper import HAND_MAX_WIDTH
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.limits import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, FR3_LIMITS
from franka_icem.scene.config import TwinConfig
from franka_icem.tasks import Episode, StateBatch, Task, get_task
from franka_icem.twin.builder import (
    GOAL_PREFIX,
    OBJECT_PREFIX,
    build_fr3_scene_spec,
    compile_spec,
    place_episode,
)

__all__ = [
    "ARM_BODIES",
    "FINGER_BODIES",
    "GRIPPER_ACTUATOR",
    "TCP_SITE",
    "FR3Scene",
    "GeomRole",
    "episode_from_dict",
]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

ARM_BODIES: tuple[str, ...] = (*(f"fr3_link{i}" for i in range(8)), "fr3_hand")
"""Bodies of the arm and the hand housing."""
FINGER_BODIES: tuple[str, ...] = ("fr3_leftfinger", "fr3_rightfinger")
"""The two finger bodies."""
TCP_SITE = "tcp"
GRIPPER_ACTUATOR = "fr3_gripper"
STATIC_GEOM_PREFIXES: tuple[str, ...] = ("table", "floor", "shelf")
"""World geoms that are static obstacles (the builder's names)."""


class GeomRole(enum.IntEnum):
    """What a collision geom of the scene belongs to."""

    OTHER = 0
    ARM = 1
    FINGER = 2
    STATIC = 3
    OBJECT = 4


def episode_from_dict(data: dict[str, Any]) -> Episode:
    """Inverse of :meth:`franka_icem.tasks.Episode.to_dict` (the plan's ``metadata["episode"]``).

    Raises:
        ConfigError: when a field is missing or malformed.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"an episode must be a JSON object, got {type(data).__name__}")
    try:
        seed = data.get("seed")
        return Episode(
            task=str(data["task"]),
            seed=None if seed is None else int(seed),
            gripper_start=np.asarray(data["gripper_start"], dtype=np.float64),
            gripper_start_width=float(data["gripper_start_width"]),
            object_start=np.asarray(data["object_start"], dtype=np.float64),
            object_size=np.asarray(data["object_size"], dtype=np.float64),
            goals=np.asarray(data["goals"], dtype=np.float64),
            layers=tuple(int(k) for k in data.get("layers", ())),
            extras=dict(data.get("extras", {})),
        )
    except KeyError as exc:
        raise ConfigError(f"the plan's episode is missing the field {exc.args[0]!r}") from exc
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"the plan's episode is malformed: {exc}") from exc


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: tuple[str, ...], what: str) -> IntArray:
    out = []
    for name in names:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ModelError(f"the FR3 scene has no {what} {name!r}")
        out.append(i)
    return np.array(out, dtype=np.int64)


class FR3Scene:
    """The compiled FR3 scene of one twin and the index maps the replayer needs.

    Attributes:
        cfg: the twin description.
        task: the twin's task.
        model: the compiled scene (``opt.timestep`` = 1 ms).
        arm_qpos_idx, arm_dof_idx, arm_ctrl_idx: (7,) indices of ``fr3_joint1..7``.
        finger_qpos_idx, finger_dof_idx: (2,) indices of the finger joints.
        gripper_ctrl_idx: index of the ``fr3_gripper`` (width servo) actuator.
        object_qpos_idx: (n_obj, 7) free-joint indices in qpos; object_dof_idx: (n_obj, 6) in qvel.
        tcp_site: id of the ``tcp`` site.
        kp, kv, damping: (7,) arm servo stiffness [Nm/rad], servo damping [Nm s/rad] and joint
            damping [Nm s/rad], read from the compiled model.
        velocity_feedforward: (7,) [s] ``(kv + damping) / kp``.
        tau_max: (7,) [Nm] joint torque limits of the model (``actuatorfrcrange``).
        q_min, q_max: (7,) [rad] joint ranges of the model.
        gripper_kp: [N/m] width servo stiffness.
        geom_role: (ngeom,) :class:`GeomRole` of every geom (only colliding geoms are not OTHER).
        geom_object: (ngeom,) object index of object geoms, else -1.
        geom_label: (ngeom,) readable name of every geom (its name or ``body/geom<k>``).
    """

    def __init__(self, cfg: TwinConfig, task: Task | None = None) -> None:
        self.cfg = cfg
        self.task = task or get_task(cfg.task)
        spec = build_fr3_scene_spec(cfg, n_goals=max(1, self.task.n_goals))
        spec.option.timestep = SAMPLE_PERIOD
        self.model = compile_spec(spec)
        m = self.model
        joint = mujoco.mjtObj.mjOBJ_JOINT
        arm_joints = _ids(m, joint, ARM_JOINT_NAMES, "joint")
        finger_joints = _ids(m, joint, FINGER_JOINT_NAMES, "joint")
        self.arm_qpos_idx = m.jnt_qposadr[arm_joints].astype(np.int64)
        self.arm_dof_idx = m.jnt_dofadr[arm_joints].astype(np.int64)
        self.finger_qpos_idx = m.jnt_qposadr[finger_joints].astype(np.int64)
        self.finger_dof_idx = m.jnt_dofadr[finger_joints].astype(np.int64)
        self.arm_ctrl_idx = _ids(m, mujoco.mjtObj.mjOBJ_ACTUATOR, ARM_JOINT_NAMES, "actuator")
        self.gripper_ctrl_idx = int(_ids(m, mujoco.mjtObj.mjOBJ_ACTUATOR, (GRIPPER_ACTUATOR,), "actuator")[0])
        for k, (a, j) in enumerate(zip(self.arm_ctrl_idx, arm_joints, strict=True)):
            if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or m.actuator_trnid[a, 0] != j:
                raise ModelError(f"actuator {ARM_JOINT_NAMES[k]!r} does not drive joint "
                                 f"{ARM_JOINT_NAMES[k]!r}")
        n_obj = cfg.n_objects
        obj_joints = _ids(m, joint, tuple(f"{OBJECT_PREFIX}{i}_joint" for i in range(n_obj)), "joint")
        self.object_qpos_idx = (m.jnt_qposadr[obj_joints][:, None] + np.arange(7)).astype(np.int64)
        self.object_dof_idx = (m.jnt_dofadr[obj_joints][:, None] + np.arange(6)).astype(np.int64)
        n_goals = max(1, self.task.n_goals)
        goal_names = tuple(f"{GOAL_PREFIX}{k}" for k in range(n_goals))
        goal_bodies = _ids(m, mujoco.mjtObj.mjOBJ_BODY, goal_names, "body")
        self.goal_mocap = m.body_mocapid[goal_bodies].astype(np.int64)
        self.tcp_site = int(_ids(m, mujoco.mjtObj.mjOBJ_SITE, (TCP_SITE,), "site")[0])

        a = self.arm_ctrl_idx
        self.kp = np.array(m.actuator_gainprm[a, 0], dtype=np.float64)
        self.kv = np.array(-m.actuator_biasprm[a, 2], dtype=np.float64)
        self.damping = np.array(m.dof_damping[self.arm_dof_idx], dtype=np.float64)
        if np.any(self.kp <= 0) or np.any(np.abs(m.actuator_biasprm[a, 1] + self.kp) > 1e-9 * self.kp):
            raise ModelError("the arm actuators are not position servos (gainprm kp, biasprm -kp, -kv)")
        self.velocity_feedforward = (self.kv + self.damping) / self.kp
        frc = np.array(m.jnt_actfrcrange[arm_joints], dtype=np.float64)
        self.tau_max = np.where(m.jnt_actfrclimited[arm_joints].astype(bool), frc[:, 1], FR3_LIMITS.tau_max)
        self.q_min = np.array(m.jnt_range[arm_joints, 0], dtype=np.float64)
        self.q_max = np.array(m.jnt_range[arm_joints, 1], dtype=np.float64)
        self.gripper_kp = float(m.actuator_gainprm[self.gripper_ctrl_idx, 0])
        self._classify_geoms()

    def _classify_geoms(self) -> None:
        m = self.model
        arm = set(_ids(m, mujoco.mjtObj.mjOBJ_BODY, ARM_BODIES, "body").tolist())
        fingers = set(_ids(m, mujoco.mjtObj.mjOBJ_BODY, FINGER_BODIES, "body").tolist())
        objects = {int(_ids(m, mujoco.mjtObj.mjOBJ_BODY, (f"{OBJECT_PREFIX}{i}",), "body")[0]): i
                   for i in range(self.cfg.n_objects)}
        role = np.zeros(m.ngeom, dtype=np.int64)
        obj = np.full(m.ngeom, -1, dtype=np.int64)
        labels: list[str] = []
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            body_name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or "world"
            labels.append(name or f"{body_name}/geom{g}")
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                continue
            if body in arm:
                role[g] = GeomRole.ARM
            elif body in fingers:
                role[g] = GeomRole.FINGER
            elif body in objects:
                role[g] = GeomRole.OBJECT
                obj[g] = objects[body]
            elif body == 0 and name.startswith(STATIC_GEOM_PREFIXES):
                role[g] = GeomRole.STATIC
        self.geom_role = role
        self.geom_object = obj
        self.geom_label = tuple(labels)
        self.geom_body_label = tuple(
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"
            for g in range(m.ngeom))

    # -- state ----------------------------------------------------------------------------------
    def new_data(self) -> mujoco.MjData:
        """A fresh ``MjData`` of the scene."""
        return mujoco.MjData(self.model)

    def reset(self, data: mujoco.MjData, q: Array, width: float, episode: Episode) -> None:
        """Put the scene into a trajectory's start: arm at ``q`` at rest, fingers at ``width``,
        the episode's objects and goals, servos commanding exactly that state.

        Raises:
            ConfigError: when ``q`` is not 7 finite numbers inside the model's joint ranges,
                ``width`` is outside the stroke, or the episode does not fit the scene.
        """
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"start configuration must be 7 finite numbers [rad], got {q!r}")
        bad = np.flatnonzero((q < self.q_min - 1e-9) | (q > self.q_max + 1e-9))
        if bad.size:
            j = int(bad[0])
            raise ConfigError(f"start configuration {ARM_JOINT_NAMES[j]} = {q[j]:.4f} rad is outside "
                              f"[{self.q_min[j]:.4f}, {self.q_max[j]:.4f}]")
        if not (np.isfinite(width) and 0.0 <= width <= HAND_MAX_WIDTH):
            raise ConfigError(f"start gripper width must lie in [0, {HAND_MAX_WIDTH}] m, got {width!r}")
        if episode.n_objects != self.cfg.n_objects:
            raise ConfigError(f"the plan's episode has {episode.n_objects} object(s), the twin "
                              f"{self.cfg.n_objects}")
        if episode.goals.shape[0] != len(self.goal_mocap):
            raise ConfigError(f"the plan's episode has {episode.goals.shape[0]} goal(s), the twin's "
                              f"task {self.task.name!r} has {len(self.goal_mocap)}")
        m = self.model
        mujoco.mj_resetData(m, data)
        data.qpos[self.arm_qpos_idx] = q
        data.qpos[self.finger_qpos_idx] = 0.5 * width
        place_episode(m, data, episode)
        data.qvel[:] = 0.0
        data.ctrl[self.arm_ctrl_idx] = q
        data.ctrl[self.gripper_ctrl_idx] = width
        mujoco.mj_forward(m, data)

    def tcp(self, data: mujoco.MjData) -> Array:
        """(3,) [m] TCP position."""
        return np.array(data.site_xpos[self.tcp_site])

    def finger_width(self, data: mujoco.MjData) -> float:
        """Opening between the finger pads [m]."""
        return float(np.sum(data.qpos[self.finger_qpos_idx]))

    def state_batch(self, data: mujoco.MjData) -> StateBatch:
        """The task-relevant state (leading shape ``()``) for the task's success test."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, self.tcp_site, vel, 0)
        return StateBatch(
            tcp=self.tcp(data),
            finger_width=np.asarray(self.finger_width(data)),
            objects_pos=np.array(data.qpos[self.object_qpos_idx[:, :3]]),
            objects_quat=np.array(data.qpos[self.object_qpos_idx[:, 3:]]),
            objects_linvel=np.array(data.qvel[self.object_dof_idx[:, :3]]),
            tcp_vel=vel[3:].copy(),
        )

    def tcp_of(self, q: Array) -> Array:
        """Forward kinematics: TCP positions [m] (N, 3) of arm configurations ``q`` (N, 7)."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        d = mujoco.MjData(self.model)
        out = np.empty((q.shape[0], 3))
        for k in range(q.shape[0]):
            d.qpos[self.arm_qpos_idx] = q[k]
            mujoco.mj_kinematics(self.model, d)
            out[k] = d.site_xpos[self.tcp_site]
        return out
