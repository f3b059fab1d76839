"""TwinEnv: one 4-DoF twin (MjModel + MjData) with Fetch-style actions and vectorised helpers.

Action (Fetch convention), 4-D in [-1, 1]:

- ``a[:3]``: TCP motion; the slide targets are the *current* TCP position (read from the slide
  ``qpos``) plus ``action_scale * a[:3]`` (0.05 m at full scale), clipped to the workspace.
- ``a[3]``: gripper (``[physics] gripper_mode``). ``binary`` (default): ``a[3] > 0`` opens fully
  (0.08 m), ``a[3] <= 0`` closes (force-limited squeeze, 30 N), as the Franka Hand calls of the
  FR3 export do. ``proportional``: width target ``0.08 * clip(gripper_gain * a[3], 0, 1)`` [m].
- Blocking hand (``[physics] gripper_blocking``, default on in ``binary`` mode): when the
  gripper command changes, ``a[:3]`` is ignored and the slide targets hold the current TCP; the
  new command reaches the fingers once the arm is at rest, and the arm stays held until the
  fingers are; a command issued while the fingers move is ignored (a hand call runs to
  completion). So fingers open and close with the arm at rest, as on the FR3 (libfranka's hand
  calls block; the export stops the arm at the command's waypoint).

One control step is ``substeps`` physics steps (default 20 x 2 ms = 25 Hz).

The helpers :meth:`TwinEnv.action_to_ctrl` and :meth:`TwinEnv.decode` are pure numpy over any
leading dimensions and use only index arrays into ``qpos`` / ``qvel`` / ``ctrl``, so a planner
that steps a population with ``mujoco.rollout`` or ``mujoco.batch`` can map actions and score
states without any ``MjData``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.contact_rules import PUSHING_TASKS
from franka_icem.errors import ConfigError
from franka_icem.gripper import HAND_MAX_WIDTH
from franka_icem.tasks import Episode, StateBatch, Task, get_task
from franka_icem.twin.builder import (
    GOAL_PREFIX,
    OBJECT_PREFIX,
    SLIDE_ACTUATORS,
    SLIDE_JOINTS,
    build_twin_spec,
    compile_spec,
)
from franka_icem.twin.config import ObjectConfig, TwinConfig

__all__ = ["STATE_SPEC", "TwinEnv"]

_PAD_HALF_X = 0.011
"""[m] half width along base x of the Franka Hand's finger pads (the hand pointing down)."""
_PAD_HEIGHT = 0.025
"""[m] how far above the TCP the finger pads reach."""
_OPEN_SLACK = 0.004
"""[m] a hand this much narrower than fully open holds what lies between its fingers."""
FINGER_CLEARANCE = 0.002
"""[m] the finger brake stops a finger this far from a free object (the servo overshoots a
braking command by about 1 mm)."""
FINGER_OVERLAP = 0.001
"""[m] a finger box and an object overlapping by no more than this along an axis do not count as
facing each other along the other two (a finger brushing an edge)."""
FINGER_BODIES = ("fr3_leftfinger", "fr3_rightfinger")
"""The finger bodies of our hand model, in the order of the finger joints."""
HOUSING_GEOM = "fr3_hand_collision0"
"""The hand housing's collision box in our hand model."""


def _half_extents(obj: ObjectConfig) -> tuple[float, float, float]:
    """Half extents [m] of an object's bounding box in its start orientation (base x, y, z)."""
    return (0.5 * obj.size[0], 0.5 * obj.size[1], 0.5 * obj.size[2])

logger = logging.getLogger(__name__)


def _stopping_speed(distance: NDArray[np.float64], accel: NDArray[np.float64] | float,
                    delay: float) -> NDArray[np.float64]:
    """[m/s] the largest speed from which the TCP still stops within ``distance`` [m]: it goes on
    for ``delay`` [s] (the control step and the servo's lag) and then brakes at ``accel``,
    ``v T + v^2 / (2 a) <= d``."""
    return -accel * delay + np.sqrt((accel * delay) ** 2 + 2.0 * accel * distance)


Array = NDArray[np.float64]


def _axis_caps(near: NDArray[np.bool_], room: Array, rel: Array,
               held: NDArray[np.bool_]) -> tuple[Array, Array]:
    """The brakes' per-axis caps: (..., 3) the largest speed allowed along +i and along -i.

    Along axis i an object caps the speed towards its side (the sign of ``rel[..., i]``) at its
    ``room[..., i]`` where it faces the braked box (``near`` along both other axes) and is not
    held; on each side the tightest object counts.

    Args:
        near, room, rel: (..., n, 3) per object and axis: overlapping (now or before the TCP
            could stop), the stopping speed for the gap, the object's offset from the box.
        held: (..., n) objects the hand holds.
    """
    pos_cap = np.empty((*near.shape[:-2], 3))
    neg_cap = np.empty((*near.shape[:-2], 3))
    for i in range(3):
        others = [j for j in range(3) if j != i]
        facing = near[..., others[0]] & near[..., others[1]] & ~held  # (..., n)
        cap = np.where(facing, room[..., i], np.inf)
        towards = np.sign(rel[..., i])  # the object's side along i
        pos_cap[..., i] = np.min(np.where(towards > 0, cap, np.inf), axis=-1)
        neg_cap[..., i] = np.min(np.where(towards < 0, cap, np.inf), axis=-1)
    return pos_cap, neg_cap


STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

PERTURB_POSITION_STD = 0.001
"""[m] std of the xy shift robust planning gives a free object (:meth:`TwinEnv.perturb_states`):
the millimetre by which the FR3 scene's contacts already differ from the twin's (a slide plan
that ends 0.8 mm from its goal in the twin ends 2-62 mm from it after 1 mm shifts of the puck,
and 48 mm from it at a 1 ms timestep; docs/tasks.md)."""
PERTURB_YAW_STD = 0.0175
"""[rad] std of the yaw turn robust planning gives a free object (1 degree)."""
PERTURB_HAND_GAP = 0.03
"""[m] an object whose centre lies within its footprint radius plus this of the TCP may touch the
fingers: robust planning leaves it where it is (a shift would push it into them)."""
"""What :meth:`TwinEnv.get_state` saves: the full integration state (time, qpos, qvel, act,
warm start, ctrl, applied forces, mocap poses, ...)."""


class TwinEnv:
    """A 4-DoF twin of one task.

    Attributes:
        cfg: the twin description.
        task: the task.
        model, data: the MuJoCo model and its one ``MjData``.
        substeps: physics steps per control step.
        control_dt: control period [s].
        action_scale: TCP displacement [m] per step at full action.
        action_low, action_high: (4,) action bounds (-1 and 1).
        bounds_low, bounds_high: (3,) [m] TCP workspace.
        max_width: largest finger opening [m].
        slide_qpos_idx, slide_dof_idx: (3,) indices of the slides in qpos / qvel.
        finger_qpos_idx, finger_dof_idx: (2,) indices of the two finger joints in qpos / qvel.
        object_qpos_idx: (n_obj, 7) indices of each object's free joint in qpos.
        object_dof_idx: (n_obj, 6) indices of each object's free joint in qvel.
        slide_ctrl_idx: (3,) indices of the slide actuators in ctrl.
        gripper_ctrl_idx: index of the gripper actuator in ctrl.
        episode: the current episode (``None`` before the first reset).
    """

    def __init__(self, cfg: TwinConfig, task: Task | str | None = None) -> None:
        if task is None or isinstance(task, str):
            task = get_task(task or cfg.task)
        if task.name != cfg.task:
            task.check_config(cfg, origin=f"twin for {cfg.task!r}")
        self.cfg = cfg
        self.task = task
        self.model = compile_spec(build_twin_spec(cfg, n_goals=max(1, task.n_goals)))
        self.data = mujoco.MjData(self.model)
        self.substeps = cfg.physics.substeps
        self.control_dt = cfg.physics.control_dt
        self.action_scale = cfg.physics.action_scale
        self.action_low = -np.ones(4)
        self.action_high = np.ones(4)
        self.bounds_low = np.array(cfg.gripper.bounds_low)
        self.bounds_high = np.array(cfg.gripper.bounds_high)
        self.max_width = HAND_MAX_WIDTH
        self.gripper_gain = cfg.physics.gripper_gain
        self.gripper_binary = cfg.physics.gripper_mode == "binary"
        self.gripper_closed = cfg.physics.gripper_mode == "closed"
        self.gripper_blocking = self.gripper_binary and cfg.physics.gripper_blocking
        self.gripper_settle_speed = cfg.physics.gripper_settle_speed
        self.tcp_limits = cfg.physics.tcp_limits
        self.tcp_max_speed = np.array(cfg.physics.tcp_max_speed)
        self.tcp_max_accel = np.array(cfg.physics.tcp_max_accel)
        self.grasp_needs_object = (self.gripper_binary and cfg.physics.grasp_needs_object
                                   and cfg.n_objects > 0)
        m = self.model
        self.slide_qpos_idx = np.array([m.joint(j).qposadr[0] for j in SLIDE_JOINTS])
        self.slide_dof_idx = np.array([m.joint(j).dofadr[0] for j in SLIDE_JOINTS])
        self.finger_qpos_idx = np.array([m.joint(f"fr3_finger_joint{k}").qposadr[0] for k in (1, 2)])
        self.finger_dof_idx = np.array([m.joint(f"fr3_finger_joint{k}").dofadr[0] for k in (1, 2)])
        n_obj = cfg.n_objects
        qadr = [m.joint(f"{OBJECT_PREFIX}{i}_joint").qposadr[0] for i in range(n_obj)]
        vadr = [m.joint(f"{OBJECT_PREFIX}{i}_joint").dofadr[0] for i in range(n_obj)]
        self.object_qpos_idx = (np.array(qadr, dtype=np.int64)[:, None] + np.arange(7)).reshape(n_obj, 7)
        self.object_dof_idx = (np.array(vadr, dtype=np.int64)[:, None] + np.arange(6)).reshape(n_obj, 6)
        self.slide_ctrl_idx = np.array([m.actuator(a).id for a in SLIDE_ACTUATORS])
        self.slide_act_idx = np.array([m.actuator_actadr[i] for i in self.slide_ctrl_idx])
        self._object_half = np.array([_half_extents(o) for o in cfg.objects]).reshape(n_obj, 3)
        # pushing tasks may touch their objects with the whole hand (contact_rules)
        braked = self.tcp_limits and n_obj > 0 and task.name not in PUSHING_TASKS
        self.housing_clearance = cfg.physics.housing_clearance if braked else 0.0
        self.release_height = cfg.physics.release_height if self.gripper_binary and n_obj else 0.0
        self.setdown_braked = self.tcp_limits and self.release_height > 0.0 and cfg.physics.setdown_brake
        self.target_lead = cfg.physics.target_lead if self.tcp_limits else 0.0
        self.bound_brake = self.tcp_limits and cfg.physics.bound_brake
        self.finger_braked = braked and self.gripper_binary and cfg.physics.finger_brake
        self._uses_held = self.release_height > 0.0 or self.housing_clearance > 0.0 or self.finger_braked
        layers = cfg.shelf.layers if cfg.shelf is not None else ()
        self._boards = [(b.center[0], b.center[1], 0.5 * b.size[0], 0.5 * b.size[1], b.top_z) for b in layers]
        ph = cfg.physics
        self._servo_lag = 2.0 * ph.tcp_damping_ratio / ph.tcp_bandwidth
        """[s] how far the slide servos' targets lead the TCP per m/s of its speed."""
        self._stop_delay = ph.control_dt + self._servo_lag
        """[s] how long a commanded velocity goes on moving the TCP: the control step plus the
        servo's lag behind its target."""
        self._bound_delay = self._stop_delay if self.bound_brake else 0.0
        """[s] the delay the stop at the workspace bounds allows for: 0 gives ``sqrt(2 a d)``."""
        self.gripper_ctrl_idx = int(m.actuator("fr3_gripper").id)
        self._goal_mocap = np.array(
            [m.body(f"{GOAL_PREFIX}{k}").mocapid[0] for k in range(max(1, task.n_goals))])
        self.episode: Episode | None = None
        self._state_size = mujoco.mj_stateSize(m, STATE_SPEC)
        # where qpos and qvel lie in a STATE_SPEC vector: [time, qpos, qvel, act, ...]
        self._state_qpos = slice(1, 1 + m.nq)
        self._state_qvel = slice(1 + m.nq, 1 + m.nq + m.nv)
        mujoco.mj_forward(m, self.data)
        # the hand housing's collision box: centre relative to the TCP and half extents, in the
        # base frame (the hand points down with yaw 0 and never turns)
        housing = m.geom(HOUSING_GEOM)
        self._housing_offset = np.array(self.data.geom_xpos[housing.id]) - self.tcp
        self._housing_half = np.abs(self.data.geom_xmat[housing.id].reshape(3, 3)) @ np.array(housing.size)
        self._finger_boxes = self._read_finger_boxes()

    def _read_finger_boxes(self) -> list[tuple[int, float, Array, Array]]:
        """The fingers' collision boxes relative to the TCP, for the finger brake: per box the
        finger (0 left, 1 right), the sign of its side along base y, its centre at zero finger
        opening (x, |y|, z) and its half extents (base frame; the hand points down with yaw 0,
        and a finger's box moves along y with its joint)."""
        m, d = self.model, self.data
        boxes: list[tuple[int, float, Array, Array]] = []
        for k, body in enumerate(FINGER_BODIES):
            q_k = float(d.qpos[self.finger_qpos_idx[k]])
            for g in range(m.ngeom):
                collides = m.geom_contype[g] or m.geom_conaffinity[g]
                if m.body(int(m.geom_bodyid[g])).name != body or not collides:
                    continue
                if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
                    raise ConfigError(f"finger geom {m.geom(g).name!r} of {body!r} is not a box; "
                                      "the finger brake expects box collision geoms")
                off = np.array(d.geom_xpos[g]) - self.tcp
                half = np.abs(d.geom_xmat[g].reshape(3, 3)) @ np.array(m.geom_size[g])
                side = float(np.sign(off[1]))
                boxes.append((k, side, np.array([off[0], abs(off[1]) - q_k, off[2]]), half))
        return boxes

    # -- sizes ----------------------------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Length of qpos."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Length of qvel."""
        return int(self.model.nv)

    @property
    def nu(self) -> int:
        """Length of ctrl."""
        return int(self.model.nu)

    @property
    def state_size(self) -> int:
        """Length of :meth:`get_state`'s vector."""
        return int(self._state_size)

    # -- episodes -------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> Episode:
        """Start a new episode drawn by the task's seeded sampler.

        Args:
            seed: the episode's seed; ``None`` draws one from the OS (and records it).

        Returns:
            The episode (also kept as :attr:`episode`).
        """
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2**31))  # type: ignore[operator]
        rng = np.random.default_rng(seed)
        episode = self.task.sample_episode(rng, self.cfg, seed=seed)
        self.reset_to(episode)
        return episode

    def reset_to(self, episode: Episode) -> None:
        """Put the twin into an episode's start state (objects, goals, gripper at rest)."""
        if episode.n_objects != self.cfg.n_objects:
            raise ConfigError(f"episode has {episode.n_objects} object(s), the twin "
                              f"{self.cfg.n_objects}")
        if episode.goals.shape[0] != len(self._goal_mocap):
            raise ConfigError(f"episode has {episode.goals.shape[0]} goal(s), the twin "
                              f"{len(self._goal_mocap)}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.slide_qpos_idx] = episode.gripper_start
        d.qpos[self.finger_qpos_idx] = 0.5 * episode.gripper_start_width
        if episode.n_objects:
            d.qpos[self.object_qpos_idx] = episode.object_start
        d.qvel[:] = 0.0
        self.set_goals(episode.goals)
        if self.tcp_limits:  # at rest: no commanded velocity, the target at the TCP
            d.ctrl[self.slide_ctrl_idx] = 0.0
            d.act[self.slide_act_idx] = episode.gripper_start
        else:
            d.ctrl[self.slide_ctrl_idx] = episode.gripper_start
        d.ctrl[self.gripper_ctrl_idx] = episode.gripper_start_width
        mujoco.mj_forward(m, d)
        self.episode = episode

    def set_goals(self, goals: Array) -> None:
        """Move the goal markers (mocap bodies) to ``goals`` (n_goal, 3) [m]."""
        goals = np.asarray(goals, dtype=np.float64)
        if goals.shape != (len(self._goal_mocap), 3):
            raise ConfigError(f"goals must have shape ({len(self._goal_mocap)}, 3), got {goals.shape}")
        self.data.mocap_pos[self._goal_mocap] = goals

    # -- stepping -------------------------------------------------------------------------------
    def step(
        self, action: Array, after_substep: Callable[[mujoco.MjData], object] | None = None,
    ) -> StateBatch:
        """Apply one action for one control step (``substeps`` physics steps).

        Args:
            action: (4,) in [-1, 1] (values outside are clipped).
            after_substep: called with :attr:`data` after every physics step (e.g. a
                :class:`~franka_icem.twin.contact_monitor.ContactMonitor`'s update).

        Returns:
            The state after the step (leading shape ``()``).
        """
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"action must be 4 finite numbers, got {a!r}")
        d = self.data
        self.apply_action(d.qpos, d.qvel, d.ctrl, d.act, a)
        if after_substep is None:
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        else:
            for _ in range(self.substeps):
                mujoco.mj_step(self.model, self.data)
                after_substep(self.data)
        return self.state()

    def state(self) -> StateBatch:
        """The current state as a :class:`StateBatch` of leading shape ``()``."""
        return self.decode(self.data.qpos, self.data.qvel)

    def get_state(self) -> Array:
        """The full integration state (``mjSTATE_INTEGRATION``) of :attr:`data`."""
        state = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, state, STATE_SPEC)
        return state

    def set_state(self, state: Array) -> None:
        """Restore a state from :meth:`get_state` and recompute derived quantities."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self._state_size,):
            raise ConfigError(f"state must have shape ({self._state_size},), got {state.shape}")
        mujoco.mj_setState(self.model, self.data, state, STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    @property
    def tcp(self) -> Array:
        """(3,) [m] current TCP position."""
        return np.array(self.data.qpos[self.slide_qpos_idx])

    @property
    def gripper_command(self) -> float:
        """The gripper command in effect (binary mode: +1 open, -1 closed), from ``data.ctrl``."""
        return 1.0 if self.data.ctrl[self.gripper_ctrl_idx] > 0.5 * self.max_width else -1.0

    @property
    def finger_width(self) -> float:
        """Current finger opening [m]."""
        return float(np.sum(self.data.qpos[self.finger_qpos_idx]))

    # -- vectorised helpers ---------------------------------------------------------------------
    def apply_action(self, qpos: Array, qvel: Array, ctrl: Array, act: Array, action: Array) -> None:
        """One control step's action, written into the state in place (any leading shape): the
        controls of :meth:`action_to_ctrl` into ``ctrl`` and the servo targets in ``act`` kept
        near the TCP (:meth:`limit_target_lead`). What :meth:`step` does
        and what the planner's rollouts do.

        Args:
            qpos: (..., nq); qvel: (..., nv).
            ctrl: (..., nu) the previous step's controls, overwritten.
            act: (..., na) the actuator activations, the slide targets clipped in place.
            action: (..., 4) actions in [-1, 1].
        """
        ctrl[...] = self.action_to_ctrl(qpos, qvel, ctrl, action)
        if self.target_lead > 0.0:
            self.limit_target_lead(qpos, qvel, act)

    def limit_target_lead(self, qpos: Array, qvel: Array, act: Array) -> None:
        """Clip the slide servos' targets (``act``) along each axis to within ``target_lead``
        plus the servo's lag times the TCP's speed of the TCP, in place (anti-windup;
        :class:`~franka_icem.scene.config.PhysicsConfig`).

        Args:
            qpos: (..., nq); qvel: (..., nv).
            act: (..., na) actuator activations.
        """
        tcp = np.asarray(qpos)[..., self.slide_qpos_idx]
        v_tcp = np.abs(np.asarray(qvel)[..., self.slide_dof_idx])
        lead = self.target_lead + self._servo_lag * v_tcp
        idx = self.slide_act_idx
        act[..., idx] = np.clip(act[..., idx], tcp - lead, tcp + lead)

    def action_to_ctrl(self, qpos: Array, qvel: Array, ctrl: Array, action: Array) -> Array:
        """Map actions to actuator controls for many states at once (pure numpy).

        Args:
            qpos: (..., nq) joint positions (the slides and objects are read).
            qvel: (..., nv) joint velocities (slides and fingers, for the blocking hand).
            ctrl: (..., nu) the controls of the previous step (its commanded TCP velocity and
                gripper command are read); after :meth:`reset_to`, ``data.ctrl``.
            action: (..., 4) actions in [-1, 1] (clipped).

        Returns:
            (..., nu) controls. Slides, with ``tcp_limits`` (default): the commanded TCP
            velocity [m/s], :meth:`commanded_velocity` of the requested one,
            ``action_scale * a[:3] / control_dt``; without: position targets [m] = current TCP
            + ``action_scale * a[:3]`` clipped to the workspace. Gripper width target [m]:
            ``max_width`` if ``a[3] > 0`` else 0 (binary mode), or
            ``max_width * clip(gripper_gain * a[3], 0, 1)`` (proportional).
            With the blocking hand, the arm is held (zero requested velocity, or the current
            TCP as target) where the gripper command differs from ``ctrl``'s or a finger moves
            faster than ``gripper_settle_speed``; a new command reaches the fingers (else
            ``ctrl``'s stays) only once the TCP and the fingers are slower than that and no
            velocity is commanded: a hand call runs to completion, as libfranka's do. With
            ``grasp_needs_object``, a close command reaches the fingers only while an object
            lies between them (:meth:`object_between_fingers`).
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        ctrl = np.asarray(ctrl, dtype=np.float64)
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        lead = np.broadcast_shapes(qpos.shape[:-1], a.shape[:-1])
        out = np.zeros((*lead, self.nu))
        tcp = qpos[..., self.slide_qpos_idx]
        step = self.action_scale * a[..., :3]
        if self.gripper_closed:
            width = np.zeros(lead)
        elif self.gripper_binary:
            width = np.where(a[..., 3] > 0.0, self.max_width, 0.0)
        else:
            width = self.max_width * np.clip(self.gripper_gain * a[..., 3], 0.0, 1.0)
        previous = ctrl[..., self.gripper_ctrl_idx]
        if self.grasp_needs_object:
            closing = (width < previous) & ~np.any(self.objects_graspable(qpos), axis=-1)
            width = np.where(closing, previous, width)
        opening = width > previous
        held = self.objects_held(qpos) if self._uses_held else None  # once for every brake
        if self.release_height > 0.0 and np.any(opening):  # only an opening asks what is held
            width = np.where(opening & ~self.held_objects_supported(qpos, held), previous, width)
        hold = np.zeros(lead, dtype=bool)
        busy = np.zeros(lead, dtype=bool)
        if self.gripper_blocking:
            qvel = np.asarray(qvel, dtype=np.float64)
            change = width != previous
            fingers = np.max(np.abs(qvel[..., self.finger_dof_idx]), axis=-1) > self.gripper_settle_speed
            arm = np.linalg.norm(qvel[..., self.slide_dof_idx], axis=-1) > self.gripper_settle_speed
            hold = change | fingers
            busy = change & (arm | fingers)
        if self.tcp_limits:
            v_prev = ctrl[..., self.slide_ctrl_idx]
            if self.target_lead > 0.0:
                # anti-windup: a blocked TCP does not keep the command it cannot follow; the
                # next command changes from within two steps' change of the TCP's own velocity
                # (free motion, reversals and workspace bounds included, lags by at most 1.7)
                v_tcp = np.asarray(qvel, dtype=np.float64)[..., self.slide_dof_idx]
                dv = 2.0 * self.tcp_max_accel * self.control_dt
                v_prev = np.clip(v_prev, v_tcp - dv, v_tcp + dv)
            v = self.commanded_velocity(tcp, v_prev, np.where(hold[..., None], 0.0, step / self.control_dt))
            if self.housing_clearance > 0.0:
                v = self.housing_brake(qpos, v, held)
            if self.setdown_braked:
                v = self.setdown_brake(qpos, v, held)
            if self.finger_braked:
                v = self.finger_brake(qpos, v, held)
            out[..., self.slide_ctrl_idx] = v
            # the hand waits for the commanded velocity to reach zero too
            busy = busy | (hold & np.any(v != 0.0, axis=-1))
        else:
            step = np.where(hold[..., None], 0.0, step)
            out[..., self.slide_ctrl_idx] = np.clip(tcp + step, self.bounds_low, self.bounds_high)
        # a hand call starts once arm and fingers are at rest and runs to completion: the arm
        # holds meanwhile, and commands issued while the hand is busy never reach it
        out[..., self.gripper_ctrl_idx] = np.where(busy, previous, width)
        return out

    def commanded_velocity(self, tcp: Array, v_prev: Array, v_request: Array) -> Array:
        """The TCP velocity the twin commands this step (``tcp_limits``), pure numpy.

        The request is scaled into the speed ellipsoid ``|v / tcp_max_speed| <= 1``, the change
        from ``v_prev`` into the ellipsoid ``|dv / (tcp_max_accel * control_dt)| <= 1``, and
        each axis is capped at ``sqrt(2 a_max d)`` towards a workspace bound ``d`` away, so the
        TCP can always stop there at ``tcp_max_accel`` (with ``bound_brake``: at the brakes'
        ``v T + v^2 / (2 a_max) <= d``, which allows for the control step and the servo's lag).

        Args:
            tcp: (..., 3) [m] current TCP.
            v_prev: (..., 3) [m/s] the previous step's commanded velocity.
            v_request: (..., 3) [m/s] requested velocity.

        Returns:
            (..., 3) [m/s].
        """
        v_request = np.asarray(v_request, dtype=np.float64)
        ratio = np.linalg.norm(v_request / self.tcp_max_speed, axis=-1, keepdims=True)
        v_request = v_request / np.maximum(ratio, 1.0)
        dv_max = self.tcp_max_accel * self.control_dt
        dv = v_request - v_prev
        ratio = np.linalg.norm(dv / dv_max, axis=-1, keepdims=True)
        v = v_prev + dv / np.maximum(ratio, 1.0)
        room_high = np.maximum(self.bounds_high - tcp, 0.0)
        room_low = np.maximum(tcp - self.bounds_low, 0.0)
        a, delay = self.tcp_max_accel, self._bound_delay
        return np.clip(v, -_stopping_speed(room_low, a, delay), _stopping_speed(room_high, a, delay))

    def housing_brake(self, qpos: Array, v: Array, held: NDArray[np.bool_] | None = None) -> Array:
        """Cap a commanded TCP velocity so the hand housing keeps ``housing_clearance`` from every
        object the hand does not hold (pure numpy, any leading shape).

        Boxes are axis-aligned (the housing's collision box; each object's box in its start
        orientation). Along an axis where the two boxes overlap (within the clearance) in the
        other two axes, now or before the TCP could stop at its current velocity, the speed
        towards the object is capped so that the TCP stops within the
        gap ``d`` beyond the clearance: ``v T + v^2 / (2 a) <= d``, ``a`` the axis'
        ``tcp_max_accel`` and ``T`` the control step plus the servo's lag. An object between the
        fingers of a closed hand is held and not capped against.

        Args:
            qpos: (..., nq).
            v: (..., 3) [m/s] commanded TCP velocity.
            held: (..., n_objects) :meth:`objects_held` of ``qpos`` if already known.

        Returns:
            (..., 3) [m/s] the capped velocity.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        tcp = qpos[..., self.slide_qpos_idx]
        centre = tcp + self._housing_offset
        rel = qpos[..., self.object_qpos_idx[:, :3]] - centre[..., None, :]  # (..., n, 3)
        gap = np.abs(rel) - (self._housing_half + self._object_half)  # per-axis separation
        c = self.housing_clearance
        a, lag = self.tcp_max_accel, self._stop_delay
        out = np.array(v, dtype=np.float64, copy=True)
        # an axis counts as overlapping if it does now or will before the TCP could stop: a
        # diagonal approach brings two axes into overlap within one step
        closing = np.maximum(0.0, out[..., None, :] * np.sign(rel))  # (..., n, 3) speed towards
        near = gap - (closing * lag + closing**2 / (2.0 * a)) < c
        if held is None:
            held = self.objects_held(qpos)
        # the speed from which the TCP still stops short of the clearance: it travels on for the
        # control step and the servo's lag (T) before braking at a_max: v T + v^2 / (2 a) <= d
        room = _stopping_speed(np.maximum(gap - c, 0.0), a, lag)  # (..., n, 3)
        pos_cap, neg_cap = _axis_caps(near, room, rel, held)
        return np.clip(out, -neg_cap, pos_cap)

    def held_objects_supported(self, qpos: Array, held: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
        """Whether every object the hand holds rests within ``release_height`` of a support.

        A support under object k: the table top, the top of another object whose footprint
        overlaps k's, a shelf board under k's centre (boxes axis-aligned, start orientation).

        Args:
            qpos: (..., nq).
            held: (..., n_objects) :meth:`objects_held` of ``qpos`` if already known.

        Returns:
            (...,) bool (True where the hand holds nothing).
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        if held is None:
            held = self.objects_held(qpos)  # (..., n)
        resting = self._height_above_support(qpos, whole_footprint=False) <= self.release_height
        return np.asarray(np.all(resting | ~held, axis=-1))

    def setdown_brake(self, qpos: Array, v: Array, held: NDArray[np.bool_] | None = None) -> Array:
        """Cap a commanded TCP velocity so no held object is pushed down into its support
        (``setdown_brake``; pure numpy, any leading shape).

        Under each object the hand holds, the support is the highest of the table top, the top
        of another object and a shelf board whose footprint overlaps the object's and lies no
        higher than its bottom (boxes axis-aligned, start orientation). The downward speed is
        capped so that the TCP stops within the gap ``d`` between the two, as the housing brake
        does: ``v T + v^2 / (2 a) <= d``, ``a`` the z ``tcp_max_accel`` and ``T`` the control step
        plus the servo's lag. A held object therefore lands on its support at almost no speed,
        and once it rests there the hand does not press it down.

        Args:
            qpos: (..., nq).
            v: (..., 3) [m/s] commanded TCP velocity.
            held: (..., n_objects) :meth:`objects_held` of ``qpos`` if already known.

        Returns:
            (..., 3) [m/s] the capped velocity.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        out = np.array(v, dtype=np.float64, copy=True)
        if held is None:
            held = self.objects_held(qpos)  # (..., n)
        if not np.any(held):
            return out
        gap = np.maximum(self._height_above_support(qpos, whole_footprint=True), 0.0)
        a, lag = self.tcp_max_accel[2], self._stop_delay
        room = _stopping_speed(gap, a, lag)  # (..., n)
        cap = np.min(np.where(held, room, np.inf), axis=-1)
        out[..., 2] = np.maximum(out[..., 2], -cap)
        return out

    def finger_brake(self, qpos: Array, v: Array, held: NDArray[np.bool_] | None = None) -> Array:
        """Cap a commanded TCP velocity so no finger runs into an object the hand does not hold
        (``finger_brake``; pure numpy, any leading shape).

        Each finger's collision boxes (the pad and the finger above it, moving along base y with
        the finger's joint) are tested against each free object's box (axis-aligned, start
        orientation), as the housing brake tests the housing: along an axis where the two boxes
        overlap by more than :data:`FINGER_OVERLAP` in the other two axes, now or before the TCP
        could stop at its current velocity, the speed towards the object is capped so that the
        TCP stops :data:`FINGER_CLEARANCE` short of it, ``v T + v^2 / (2 a) <= d``. So an open
        hand neither lands on a block nor pushes it with a finger; a grasp closes the fingers
        themselves (their joints, not the TCP) around the object, and what they hold is not
        braked against.

        Args:
            qpos: (..., nq).
            v: (..., 3) [m/s] commanded TCP velocity.
            held: (..., n_objects) :meth:`objects_held` of ``qpos`` if already known.

        Returns:
            (..., 3) [m/s] the capped velocity.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        out = np.array(v, dtype=np.float64, copy=True)
        if held is None:
            held = self.objects_held(qpos)
        tcp = qpos[..., self.slide_qpos_idx]
        pos = qpos[..., self.object_qpos_idx[:, :3]]  # (..., n, 3)
        half = self._object_half
        a, lag = self.tcp_max_accel, self._stop_delay
        pos_cap = np.full(out.shape, np.inf)  # (..., 3) the largest speed allowed along +i
        neg_cap = np.full(out.shape, np.inf)
        for k, side, offset, box in self._finger_boxes:
            centre = tcp + offset
            centre[..., 1] = tcp[..., 1] + side * (qpos[..., self.finger_qpos_idx[k]] + offset[1])
            rel = pos - centre[..., None, :]  # (..., n, 3)
            gap = np.abs(rel) - (box + half)  # per-axis separation
            closing = np.maximum(0.0, out[..., None, :] * np.sign(rel))
            near = gap - (closing * lag + closing**2 / (2.0 * a)) < -FINGER_OVERLAP
            room = _stopping_speed(np.maximum(gap - FINGER_CLEARANCE, 0.0), a, lag)  # (..., n, 3)
            up, down = _axis_caps(near, room, rel, held)
            pos_cap, neg_cap = np.minimum(pos_cap, up), np.minimum(neg_cap, down)
        return np.clip(out, -neg_cap, pos_cap)

    def _height_above_support(self, qpos: Array, whole_footprint: bool) -> Array:
        """(..., n_objects) [m] each object's bottom above the highest support under it.

        Supports: the table top, the top of another object whose footprint overlaps the
        object's, and a shelf board under the object's centre (``whole_footprint`` False) or
        overlapping its footprint (True); each no higher than the object's bottom + 1 mm. Boxes
        are axis-aligned, in their start orientation.
        """
        pos = qpos[..., self.object_qpos_idx[:, :3]]  # (..., n, 3)
        half = self._object_half
        bottom = pos[..., 2] - half[:, 2]
        support = np.full(bottom.shape, self.cfg.table.top_z)
        n = self.cfg.n_objects
        for j in range(n):  # other objects' tops under each object
            top_j = pos[..., j, 2] + half[j, 2]  # (...,)
            over = np.all(np.abs(pos[..., :2] - pos[..., j, None, :2]) < half[:, :2] + half[j, :2], axis=-1)
            below = top_j[..., None] <= bottom + 1e-3
            candidate = np.where(over & below & (np.arange(n) != j), top_j[..., None], -np.inf)
            support = np.maximum(support, candidate)
        reach = half[:, :2] if whole_footprint else np.zeros_like(half[:, :2])
        for board in self._boards:  # (cx, cy, hx, hy, top)
            inside = ((np.abs(pos[..., 0] - board[0]) <= board[2] + reach[:, 0])
                      & (np.abs(pos[..., 1] - board[1]) <= board[3] + reach[:, 1])
                      & (board[4] <= bottom + 1e-3))
            support = np.where(inside, np.maximum(support, board[4]), support)
        return np.asarray(bottom - support)

    def perturb_states(self, states: Array, rng: np.random.Generator) -> Array:
        """Robust planning's variations of twin states (a :data:`~franka_icem.planners.problem.PerturbFn`).

        Every free object away from the fingers (centre farther than its footprint radius plus
        :data:`PERTURB_HAND_GAP` from the TCP) is shifted in xy by N(0, :data:`PERTURB_POSITION_STD`)
        and turned about the vertical by N(0, :data:`PERTURB_YAW_STD`), both cut at two stds;
        objects near the fingers and everything else stay as they are.

        Args:
            states: (k, nstate) mjSTATE_INTEGRATION vectors of this twin.
            rng: the planner's generator.

        Returns:
            (k, nstate) the perturbed copies.
        """
        out = np.array(states, dtype=np.float64, copy=True)
        if out.ndim != 2 or out.shape[1] != self._state_size:
            raise ConfigError(f"states must have shape (k, {self._state_size}), got {out.shape}")
        n_obj = self.object_qpos_idx.shape[0]
        if n_obj == 0:
            return out
        k = out.shape[0]
        qpos = out[:, self._state_qpos]
        tcp = qpos[:, self.slide_qpos_idx]
        pos = qpos[:, self.object_qpos_idx[:, :3]]
        radius = np.array([o.footprint_radius for o in self.cfg.objects[:n_obj]])
        free = np.linalg.norm(pos - tcp[:, None, :], axis=-1) > radius + PERTURB_HAND_GAP
        shift = np.clip(rng.normal(0.0, PERTURB_POSITION_STD, (k, n_obj, 2)),
                        -2 * PERTURB_POSITION_STD, 2 * PERTURB_POSITION_STD)
        yaw = np.clip(rng.normal(0.0, PERTURB_YAW_STD, (k, n_obj)), -2 * PERTURB_YAW_STD, 2 * PERTURB_YAW_STD)
        shift = np.where(free[..., None], shift, 0.0)
        yaw = np.where(free, yaw, 0.0)
        xy = self.object_qpos_idx[:, :2]
        qpos[:, xy] = qpos[:, xy] + shift
        # turn about world z: q' = (cos(y/2), 0, 0, sin(y/2)) * q
        quat = qpos[:, self.object_qpos_idx[:, 3:]]
        c, s_ = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
        w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
        turned = np.stack([c * w - s_ * z, c * x - s_ * y, c * y + s_ * x, c * z + s_ * w], axis=-1)
        qpos[:, self.object_qpos_idx[:, 3:]] = turned
        out[:, self._state_qpos] = qpos
        return out

    def objects_held(self, qpos: Array) -> NDArray[np.bool_]:
        """(..., n_objects) objects between the fingers of a hand that is not fully open."""
        qpos = np.asarray(qpos, dtype=np.float64)
        width = qpos[..., self.finger_qpos_idx[0]] + qpos[..., self.finger_qpos_idx[1]]
        return self.objects_between_fingers(qpos) & (width < self.max_width - _OPEN_SLACK)[..., None]

    def object_between_fingers(self, qpos: Array) -> NDArray[np.bool_]:
        """Whether any object's centre lies between the fingers (:meth:`objects_between_fingers`)."""
        return np.any(self.objects_between_fingers(qpos), axis=-1)

    def objects_between_fingers(self, qpos: Array) -> NDArray[np.bool_]:
        """Which objects' centres lie between the open fingers, for many states at once.

        Between: within the finger pads' reach along the closing axis (base y: half the open
        stroke plus the object's half width), within the pads' width plus the object's half
        extent along base x, and within the pads' height (TCP to 25 mm above it) plus the
        object's half height along z.

        Args:
            qpos: (..., nq).

        Returns:
            (..., n_objects) bool.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        rel = qpos[..., self.object_qpos_idx[:, :3]] - qpos[..., None, self.slide_qpos_idx]
        half = self._object_half
        inside = ((np.abs(rel[..., 0]) <= _PAD_HALF_X + half[:, 0])
                  & (np.abs(rel[..., 1]) <= 0.5 * self.max_width + half[:, 1])
                  & (rel[..., 2] >= -half[:, 2]) & (rel[..., 2] <= _PAD_HEIGHT + half[:, 2]))
        return np.asarray(inside)

    def objects_graspable(self, qpos: Array) -> NDArray[np.bool_]:
        """Which objects a close command would grasp, for many states at once: the object lies
        between the fingers along base y (as in :meth:`objects_between_fingers`) and the finger
        pads' centres face it, along base x within the object's half extent and along z within
        its half height (the pads' centre is at the TCP). Grasps in the session-10 sweep's plans
        had the block centre within 17 mm of the TCP in x and 10 mm in z; a close with the
        block 35 mm off in x (inside the 36 mm window of :meth:`objects_between_fingers`) grazed
        it with the pads' edge and closed on nothing (stack3 seed 8).

        Args:
            qpos: (..., nq).

        Returns:
            (..., n_objects) bool.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        rel = qpos[..., self.object_qpos_idx[:, :3]] - qpos[..., None, self.slide_qpos_idx]
        half = self._object_half
        inside = ((np.abs(rel[..., 0]) <= half[:, 0])
                  & (np.abs(rel[..., 1]) <= 0.5 * self.max_width + half[:, 1])
                  & (np.abs(rel[..., 2]) <= half[:, 2]))
        return np.asarray(inside)

    def decode_states(self, states: Array) -> StateBatch:
        """:meth:`decode` of (k, nstate) mjSTATE_INTEGRATION vectors (from :meth:`get_state` or a
        planner's scenario worlds): a :class:`StateBatch` of leading shape ``(k,)``."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != self._state_size:
            raise ConfigError(f"states must have shape (k, {self._state_size}), got {states.shape}")
        return self.decode(states[:, self._state_qpos], states[:, self._state_qvel])

    def decode(self, qpos: Array, qvel: Array) -> StateBatch:
        """Task-relevant state from qpos / qvel of any leading shape (index arrays only).

        Args:
            qpos: (..., nq).
            qvel: (..., nv), same leading shape.

        Returns:
            The :class:`StateBatch` (arrays are copies).
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        qvel = np.asarray(qvel, dtype=np.float64)
        if qpos.shape[-1] != self.nq or qvel.shape[-1] != self.nv or qpos.shape[:-1] != qvel.shape[:-1]:
            raise ConfigError(f"decode needs qpos (..., {self.nq}) and qvel (..., {self.nv}) with the "
                              f"same leading shape, got {qpos.shape} and {qvel.shape}")
        return StateBatch(
            tcp=qpos[..., self.slide_qpos_idx],
            finger_width=qpos[..., self.finger_qpos_idx[0]] + qpos[..., self.finger_qpos_idx[1]],
            objects_pos=qpos[..., self.object_qpos_idx[:, :3]],
            objects_quat=qpos[..., self.object_qpos_idx[:, 3:]],
            objects_linvel=qvel[..., self.object_dof_idx[:, :3]],
            tcp_vel=qvel[..., self.slide_dof_idx],
            objects_angvel=qvel[..., self.object_dof_idx[:, 3:]],
        )

    # -- scoring shortcuts ----------------------------------------------------------------------
    def reward(self, kind: str = "dense") -> float:
        """The task's reward of the current state for the current episode."""
        return float(self.task.reward(self.state(), self._require_episode(), kind))

    def success(self) -> bool:
        """The task's success test on the current state."""
        return bool(self.task.success(self.state(), self._require_episode()))

    def _require_episode(self) -> Episode:
        if self.episode is None:
            raise ConfigError("no episode yet: call reset() first")
        return self.episode
