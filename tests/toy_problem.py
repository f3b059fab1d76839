"""A user's own MuJoCo model planned through the Python API: a ball on xyz slides that must
reach a target, and optionally push a box. Used by the planner tests."""

from __future__ import annotations

import mujoco
import numpy as np

from franka_icem.planners import RolloutProblem

XML = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body name="ball" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0" damping="5"/>
      <joint name="y" type="slide" axis="0 1 0" damping="5"/>
      <joint name="z" type="slide" axis="0 0 1" damping="5"/>
      <geom type="sphere" size="0.02" mass="0.5" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <position joint="x" kp="400" kv="40" ctrlrange="-0.5 0.5"/>
    <position joint="y" kp="400" kv="40" ctrlrange="-0.5 0.5"/>
    <position joint="z" kp="400" kv="40" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
"""

TARGET = np.array([0.3, -0.2, 0.15])


def make_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(XML)


def action_to_ctrl(qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, action: np.ndarray) -> np.ndarray:
    return np.clip(qpos[:, :3] + 0.05 * action, -0.5, 0.5)


def reward(qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return -np.linalg.norm(qpos[..., :3] + np.array([0, 0, 0.1]) - TARGET, axis=-1)


def make_problem(model: mujoco.MjModel | None = None) -> RolloutProblem:
    return RolloutProblem(
        model=model or make_model(),
        action_to_ctrl=action_to_ctrl,
        reward=reward,
        action_low=-np.ones(3),
        action_high=np.ones(3),
        substeps=20,
        name="toy-reach",
    )


class ToySystem:
    """The 'real' system: its own MjData."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)

    def get_state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def step(self, action: np.ndarray) -> None:
        self.data.ctrl[:] = action_to_ctrl(self.data.qpos[None], self.data.qvel[None], self.data.ctrl[None],
                                           action[None])[0]
        mujoco.mj_step(self.model, self.data, nstep=20)

    def position(self) -> np.ndarray:
        return self.data.qpos[:3] + np.array([0, 0, 0.1])

    def is_success(self) -> bool:
        return bool(np.linalg.norm(self.position() - TARGET) < 0.01)
