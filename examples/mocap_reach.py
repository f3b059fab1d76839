"""Plan on your own MuJoCo model: a mocap-driven hand that carries its fingertip to a goal.

Everything here is franka-icem's public API (``franka_icem.planners``); nothing of the twin is
used. The model has no actuators: a mocap body is welded to the hand, and an action is a
Cartesian step of the hand (as in gymnasium-robotics' Fetch tasks). The reward reads the
fingertip *site*, whose position the batch computes once per control step for every candidate.
The goal is per-episode data (``RolloutProblem.episode``), not a closure.

Run: ``python examples/mocap_reach.py`` (about 10 s on one core).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from franka_icem.planners import (
    ICEM,
    MPCResult,
    PlannerConfig,
    ProblemSystem,
    RolloutProblem,
    RolloutStates,
    SimView,
    run_mpc,
)

XML = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body name="target" mocap="true" pos="0 0 0.2"/>
    <body name="hand" pos="0 0 0.2">
      <freejoint/>
      <geom type="box" size="0.03 0.03 0.01" mass="0.3"/>
      <site name="tip" pos="0 0 -0.05" size="0.005"/>
      <body name="finger" pos="0 0 -0.025">
        <joint name="finger" type="slide" axis="1 0 0" range="-0.02 0.02" damping="1"/>
        <geom type="capsule" size="0.005 0.02" mass="0.02" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <weld body1="target" body2="hand" solref="0.02 1"/>
  </equality>
</mujoco>
"""

STEP = 0.05
"""[m] hand displacement of a full action."""
THRESHOLD = 0.01
"""[m] success: fingertip within this of the goal."""


@dataclass(frozen=True)
class Goal:
    """The per-episode data: where the fingertip must go [m]."""

    position: np.ndarray


def apply_action(sim: SimView, action: np.ndarray) -> None:
    """Move every simulation's mocap target to its hand's position plus the action's step."""
    sim.mocap_pos[:, 0] = sim.body_pos("hand") + STEP * action
    sim.mocap_quat[:, 0] = (1.0, 0.0, 0.0, 0.0)


def after_step(sim: SimView) -> None:
    """The finger is not actuated: hold it centred after every step (a per-step hook)."""
    sim.qpos[:, 7] = 0.0
    sim.qvel[:, 6] = 0.0


def distance(states: RolloutStates) -> np.ndarray:
    """(n, h) [m] fingertip to goal."""
    return np.linalg.norm(states.site_pos["tip"] - states.episode.position, axis=-1)


def reward(states: RolloutStates) -> np.ndarray:
    """(n, h): minus the distance, minus a little for large steps."""
    return -distance(states) - 0.01 * np.square(states.actions).sum(axis=-1)


def success(states: RolloutStates) -> np.ndarray:
    return distance(states) < THRESHOLD


def make_problem(goal: Goal) -> RolloutProblem:
    return RolloutProblem(
        model=mujoco.MjModel.from_xml_string(XML),
        action_to_ctrl=None,
        reward=None,
        action_low=-np.ones(3),
        action_high=np.ones(3),
        substeps=20,
        name="mocap-reach",
        apply_action=apply_action,
        after_step=after_step,
        state_reward=reward,
        sites=("tip",),
        bodies=("hand",),
        episode=goal,
    )


def main(goal: tuple[float, float, float] = (0.15, -0.1, 0.25), max_steps: int = 40, seed: int = 0,
         stop_on_success: bool = True) -> MPCResult:
    problem = make_problem(Goal(np.asarray(goal, dtype=np.float64)))
    system = ProblemSystem(problem, success=success, distance=distance)
    planner = ICEM(problem, PlannerConfig(samples=30, elites=6, horizon=10, threads=1), seed=seed)
    result = run_mpc(system, planner, max_steps, stop_on_success=stop_on_success)
    print(f"success {result.success} after {result.steps} steps "
          f"(first at step {result.first_success_step}), final distance "
          f"{1000 * result.step_distances[-1]:.1f} mm, {result.wall_time:.1f} s")
    return result


if __name__ == "__main__":
    main()
