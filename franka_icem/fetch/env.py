"""A Fetch task on gymnasium-robotics' own model: the gym env's reset, goal sampling and step,
on one ``MjData`` (the "real" system of MPC), and the planner's view of it (a mocap-driven
:class:`~franka_icem.planners.RolloutProblem`).

What gym's ``MujocoFetchEnv`` does, in the order it does it (``tests/test_fetch.py`` checks it
against gymnasium-robotics' source and utilities):

- setup (once): the model's mocap welds get a zero relative pose; the named joints are set; the
  mocap target is put at the grip site + (-0.498, 0.005, -0.431 + gripper_extra_height) with
  orientation (1, 0, 1, 0), and 10 control steps are run. The state then is the start of every
  episode; the grip site's position then (``initial_gripper_xpos``) centres the sampling, and the
  object site's height is the goals' height (``height_offset``).
- reset(seed): ``mj_resetData``, the saved time, qpos and qvel; the object's xy drawn uniformly in
  +-obj_range around the gripper until it is at least 0.1 m from it; ``mj_forward``; then the goal:
  the gripper's position + U(+-target_range)^3 + target_offset, its height the table's, and with
  ``target_in_the_air`` raised by U(0, 0.45) if U(0, 1) < 0.5. Random numbers come from
  ``numpy.random.default_rng(seed)`` (gymnasium's ``np_random(seed)``).
- step(a): a clipped to [-1, 1]; fingers' position actuators (Pick&Place) target their current
  position + a[3] (0 with a blocked gripper); the mocap target becomes the gripper link's position
  + 0.05 a[:3] and its orientation the link's + (1, 0, 1, 0); 20 physics steps; a blocked
  gripper's fingers are set to 0 and ``mj_forward`` runs.
- success: the object site within ``distance_threshold`` of the goal; reward: ``-d`` (dense) or
  ``-(d > threshold)`` (sparse).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.fetch.assets import fetch_assets_dir
from franka_icem.fetch.tasks import FetchTaskSpec, get_fetch_task
from franka_icem.planners import RolloutProblem, RolloutStates, SimView, StepMetrics

__all__ = ["ACTION_SCALE", "FETCH_REWARDS", "FetchEnv", "FetchEpisode", "build_fetch_model"]

Array = NDArray[np.float64]

ACTION_SCALE = 0.05
"""[m] mocap displacement of a full action (gym's ``pos_ctrl *= 0.05``)."""
GRIPPER_QUAT = np.array([1.0, 0.0, 1.0, 0.0])
"""gym's fixed end-effector rotation, added to the gripper link's orientation every step."""
_SETUP_OFFSET = np.array([-0.498, 0.005, -0.431])
FETCH_REWARDS = ("dense", "sparse", "shaped")
"""Reward kinds: gym's ``dense`` (-d) and ``sparse`` (-(d > threshold)); ``shaped`` adds half the
grip-to-object distance (the planner gets a reason to approach the object)."""
GRIP_SITE = "robot0:grip"
OBJECT_SITE = "object0"
GRIPPER_BODY = "robot0:gripper_link"
_FINGERS = ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")


@dataclass(frozen=True)
class FetchEpisode:
    """One Fetch episode: the seed and what reset drew from it.

    Attributes:
        seed: the reset seed.
        goal: (3,) [m] the goal (world frame).
        object_xy: (2,) [m] the object's start position.
    """

    seed: int
    goal: Array
    object_xy: Array

    def to_dict(self) -> dict[str, Any]:
        return {"seed": self.seed, "goal": self.goal.tolist(), "object_xy": self.object_xy.tolist()}


def build_fetch_model(spec: FetchTaskSpec, assets: Path | None = None) -> mujoco.MjModel:
    """gym's model of ``spec``, with its mocap welds' relative pose zeroed as gym's setup does."""
    path = (assets or fetch_assets_dir()) / spec.xml
    model = mujoco.MjModel.from_xml_path(str(path))
    if model.nmocap > 0:
        for i in range(model.neq):
            if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                model.eq_data[i, :7] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    return model


def _joint_qpos_slice(model: mujoco.MjModel, name: str) -> slice:
    j = model.joint(name)
    size = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4}.get(int(j.type[0]), 1)
    return slice(int(j.qposadr[0]), int(j.qposadr[0]) + size)


class FetchEnv:
    """One Fetch task as gym runs it, on gymnasium-robotics' model.

    Args:
        task: task name (``fetch_push``, ``fetch_pick_and_place``, ``fetch_slide``) or spec.
        assets: the Fetch assets directory (None: the installed gymnasium-robotics').

    Raises:
        ConfigError: unknown task, or gymnasium-robotics not installed.
    """

    def __init__(self, task: str | FetchTaskSpec, assets: Path | None = None) -> None:
        self.spec = get_fetch_task(task) if isinstance(task, str) else task
        self.model = build_fetch_model(self.spec, assets)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        self._grip = m.site(GRIP_SITE).id
        self._object = m.site(OBJECT_SITE).id
        self._gripper_body = m.body(GRIPPER_BODY).id
        self._object_qpos = _joint_qpos_slice(m, "object0:joint")
        self.finger_qpos = np.array([m.joint(f).qposadr[0] for f in _FINGERS], dtype=np.intp)
        # position actuators target qpos + action; gym's ctrl_set_action reads their joints
        self.actuator_qpos = np.array([m.jnt_qposadr[m.actuator_trnid[i, 0]] for i in range(m.nu)],
                                      dtype=np.intp)
        self.actuator_biased = np.array([m.actuator_biastype[i] != 0 for i in range(m.nu)], dtype=bool)
        mujoco.mj_forward(m, d)
        for name, value in self.spec.initial_qpos.items():
            d.qpos[_joint_qpos_slice(m, name)] = value
        mujoco.mj_forward(m, d)
        d.mocap_pos[0] = _SETUP_OFFSET + (0.0, 0.0, self.spec.gripper_extra_height) + d.site_xpos[self._grip]
        d.mocap_quat[0] = GRIPPER_QUAT
        for _ in range(10):
            mujoco.mj_step(m, d, nstep=self.spec.n_substeps)
        self.initial_time = float(d.time)
        self.initial_qpos = d.qpos.copy()
        self.initial_qvel = d.qvel.copy()
        self.initial_gripper_xpos = d.site_xpos[self._grip].copy()
        self.height_offset = float(d.site_xpos[self._object][2])
        self.episode: FetchEpisode | None = None

    @property
    def control_dt(self) -> float:
        """[s] one control step (0.04 s: 25 Hz)."""
        return float(self.model.opt.timestep * self.spec.n_substeps)

    # --- gym's reset ------------------------------------------------------------------------------
    def reset(self, seed: int) -> FetchEpisode:
        """Start the episode of ``seed`` (object start and goal as gym draws them)."""
        rng = np.random.default_rng(seed)
        m, d, s = self.model, self.data, self.spec
        mujoco.mj_resetData(m, d)
        d.time = self.initial_time
        d.qpos[:] = self.initial_qpos
        d.qvel[:] = self.initial_qvel
        centre = self.initial_gripper_xpos[:2]
        object_xy = centre.copy()
        while np.linalg.norm(object_xy - centre) < 0.1:
            object_xy = centre + rng.uniform(-s.obj_range, s.obj_range, size=2)
        d.qpos[self._object_qpos.start : self._object_qpos.start + 2] = object_xy
        mujoco.mj_forward(m, d)
        goal = self.initial_gripper_xpos[:3] + rng.uniform(-s.target_range, s.target_range, size=3)
        goal += s.offset
        goal[2] = self.height_offset
        if s.target_in_the_air and rng.uniform() < 0.5:
            goal[2] += rng.uniform(0, 0.45)
        self.episode = FetchEpisode(seed=int(seed), goal=goal.copy(), object_xy=object_xy.copy())
        return self.episode

    # --- gym's step -------------------------------------------------------------------------------
    def step(self, action: Array) -> None:
        """One control step of gym's ``step(action)``."""
        m, d = self.model, self.data
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(4), -1.0, 1.0)
        gripper = 0.0 if self.spec.block_gripper else a[3]
        for i in range(m.nu):
            d.ctrl[i] = d.qpos[self.actuator_qpos[i]] + gripper if self.actuator_biased[i] else gripper
        d.mocap_pos[0] = d.xpos[self._gripper_body] + ACTION_SCALE * a[:3]
        d.mocap_quat[0] = d.xquat[self._gripper_body] + GRIPPER_QUAT
        mujoco.mj_step(m, d, nstep=self.spec.n_substeps)
        if self.spec.block_gripper:
            d.qpos[self.finger_qpos] = 0.0
            mujoco.mj_forward(m, d)

    def achieved_goal(self) -> Array:
        """(3,) [m] the object site's position, as gym's observation gives it."""
        return self.data.site_xpos[self._object].copy()

    def grip_pos(self) -> Array:
        """(3,) [m] the grip site's position."""
        return self.data.site_xpos[self._grip].copy()

    def _goal(self) -> Array:
        if self.episode is None:
            raise ConfigError("reset the Fetch env before stepping it")
        return self.episode.goal

    def distance(self) -> float:
        """[m] object to goal."""
        return float(np.linalg.norm(self.achieved_goal() - self._goal()))

    def is_success(self) -> bool:
        """gym's ``is_success``: the object within the threshold of the goal."""
        return self.distance() < self.spec.distance_threshold

    def metrics(self) -> StepMetrics:
        """gym's dense reward (-d) and the distance [m]."""
        dist = self.distance()
        return StepMetrics(reward=-dist, distance=dist)

    def get_state(self) -> Array:
        """(nstate,) the mjSTATE_INTEGRATION vector (mocap target included)."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    # --- the planner's view -----------------------------------------------------------------------
    def problem(self, reward: str = "dense") -> RolloutProblem:
        """The planning problem of the current episode (goal as ``problem.episode``).

        The candidates run gym's step on ``mujoco.batch``: the mocap target and orientation per
        simulation, the fingers' controls, the blocked fingers reset after the physics. Positions
        are taken when gym takes them: Push and Slide run ``mj_forward`` after every step
        (``positions = "current"``), Pick&Place reads what ``mj_step`` left, computed in its last
        substep (``"last_substep"``). A rollout's first step starts from positions at its start
        state (gym's Pick&Place, mid-episode, from its last substep's: the one difference).

        Raises:
            ConfigError: before :meth:`reset`, or for an unknown reward kind.
        """
        if reward not in FETCH_REWARDS:
            raise ConfigError(f"unknown Fetch reward {reward!r}; valid: {', '.join(FETCH_REWARDS)}")
        episode = self.episode
        if episode is None:
            raise ConfigError("reset the Fetch env before asking for its planning problem")
        return RolloutProblem(
            model=self.model, action_to_ctrl=None, reward=None,
            action_low=-np.ones(4), action_high=np.ones(4), substeps=self.spec.n_substeps,
            name=f"{self.spec.name}/{reward}",
            apply_action=self._apply_action,
            after_step=self._release_fingers if self.spec.block_gripper else None,
            state_reward=_REWARDS[reward](self.spec.distance_threshold),
            sites=(GRIP_SITE, OBJECT_SITE), bodies=(GRIPPER_BODY,), episode=episode,
            positions="current" if self.spec.block_gripper else "last_substep",
        )

    def _apply_action(self, sim: SimView, action: Array) -> None:
        gripper = np.zeros(sim.n) if self.spec.block_gripper else action[:, 3]
        if self.model.nu:
            ctrl = sim.ctrl
            qpos = sim.qpos
            for i in range(self.model.nu):
                ctrl[:, i] = qpos[:, self.actuator_qpos[i]] + gripper if self.actuator_biased[i] else gripper
        sim.mocap_pos[:, 0] = sim.body_pos(GRIPPER_BODY) + ACTION_SCALE * action[:, :3]
        sim.mocap_quat[:, 0] = sim.body_quat(GRIPPER_BODY) + GRIPPER_QUAT

    def _release_fingers(self, sim: SimView) -> None:
        sim.qpos[:, self.finger_qpos] = 0.0


def _dense(threshold: float) -> Any:
    def reward(states: RolloutStates) -> Array:
        return -np.linalg.norm(states.site_pos[OBJECT_SITE] - states.episode.goal, axis=-1)
    return reward


def _sparse(threshold: float) -> Any:
    def reward(states: RolloutStates) -> Array:
        d = np.linalg.norm(states.site_pos[OBJECT_SITE] - states.episode.goal, axis=-1)
        return -(d > threshold).astype(np.float64)
    return reward


def _shaped(threshold: float) -> Any:
    def reward(states: RolloutStates) -> Array:
        obj = states.site_pos[OBJECT_SITE]
        d = np.linalg.norm(obj - states.episode.goal, axis=-1)
        return -d - 0.5 * np.linalg.norm(states.site_pos[GRIP_SITE] - obj, axis=-1)
    return reward


_REWARDS = {"dense": _dense, "sparse": _sparse, "shaped": _shaped}
