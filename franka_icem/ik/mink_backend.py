"""Differential IK with mink on the FR3 MJCF.

The model is the project's FR3 MJCF with the obstacles added as box geoms (built with
``mujoco.MjSpec``, because mink's :class:`mink.CollisionAvoidanceLimit` works on geom pairs of
one MuJoCo model). Its joint ranges are replaced by the IK's padded limits. Each iteration solves
one QP (daqp) with

* a :class:`mink.FrameTask` on the ``tcp`` site (position and orientation),
* a :class:`mink.PostureTask` towards the ready pose (low cost: redundancy resolution only),
* :class:`mink.ConfigurationLimit` with ``min_distance_from_limits > 0``,
* :class:`mink.VelocityLimit` with the FR3 velocity limits (so one iteration moves a joint at
  most ``dq_max * step_dt``),
* :class:`mink.CollisionAvoidanceLimit` between the arm's collision geoms and the obstacles,

and the finger joints are frozen.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import IKError, ModelError
from franka_icem.ik.base import IKStep, orientation_error
from franka_icem.ik.config import IKConfig
from franka_icem.ik.obstacles import BoxObstacle
from franka_icem.limits import ARM_JOINT_NAMES, FR3_LIMITS

__all__ = ["OBSTACLE_PREFIX", "MinkBackend", "build_ik_model"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

TCP_SITE = "tcp"
OBSTACLE_PREFIX = "ik_obstacle_"
"""Name prefix of the obstacle geoms added to the IK model."""


def build_ik_model(
    config: IKConfig, obstacles: Sequence[BoxObstacle] = (), mjcf_path: str | Path | None = None,
) -> mujoco.MjModel:
    """The FR3 MJCF with the IK's joint ranges and the obstacles as box geoms.

    Args:
        config: supplies the padded joint limits (``config.limits()``).
        obstacles: boxes added to the world body as geoms ``ik_obstacle_<name>``; they collide
            with every geom of the arm that has a non-zero ``contype`` or ``conaffinity``.
        mjcf_path: robot MJCF (default: :func:`franka_icem.robot.fr3_mjcf_path`).

    Raises:
        ModelError: if the file cannot be read or compiled or lacks the FR3 joints or TCP site.
    """
    from franka_icem.robot import load_fr3_spec

    spec = load_fr3_spec(mjcf_path)
    path = mjcf_path or "robots/fr3/fr3.xml"
    limits = config.limits()
    for joint in spec.joints:  # the fingers are frozen in the IK; only the arm has limits
        if joint.name not in ARM_JOINT_NAMES:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    for i, name in enumerate(ARM_JOINT_NAMES):
        joint = spec.joint(name)
        if joint is None:
            raise ModelError(f"the MJCF {str(path)!r} has no joint {name!r}")
        joint.range = [float(limits.q_min[i]), float(limits.q_max[i])]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    for obstacle in obstacles:
        spec.worldbody.add_geom(
            name=OBSTACLE_PREFIX + obstacle.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(obstacle.half_size),
            pos=list(obstacle.pos),
            quat=list(obstacle.quat),
            contype=0xFFFF,
            conaffinity=0xFFFF,
            group=4,
        )
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ModelError(f"cannot compile the FR3 MJCF with obstacles: {exc}") from exc
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITE) < 0:
        raise ModelError(f"the MJCF {str(path)!r} has no site {TCP_SITE!r}")
    return model


def _arm_collision_geoms(model: mujoco.MjModel) -> list[int]:
    """Collision geoms (non-zero contype or conaffinity) on bodies moved by the arm joints."""
    first = model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ARM_JOINT_NAMES[0])]
    out = []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        b = body
        while b > 0 and b != first:
            b = int(model.body_parentid[b])
        if b == first:
            out.append(g)
    return out


class MinkBackend:
    """mink differential IK (see the module docstring).

    Args:
        config: IK settings.
        obstacles: boxes to keep away from.
        mjcf_path: robot MJCF (default: the project's FR3 model).
    """

    name = "mink"

    def __init__(
        self, config: IKConfig, obstacles: Sequence[BoxObstacle] = (),
        mjcf_path: str | Path | None = None,
    ) -> None:
        self.config = config
        self.model = build_ik_model(config, obstacles, mjcf_path)
        model = self.model
        self._qadr = np.array([
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
            for n in ARM_JOINT_NAMES
        ])
        self._dofadr = np.array([
            model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
            for n in ARM_JOINT_NAMES
        ])
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITE)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self._q_full = model.key_qpos[key].copy() if key >= 0 else model.qpos0.copy()
        self.configuration = mink.Configuration(model, self._q_full.copy())
        self._fk_data = mujoco.MjData(model)

        self.frame_task = mink.FrameTask(
            frame_name=TCP_SITE, frame_type="site", position_cost=config.position_cost,
            orientation_cost=config.orientation_cost,
        )
        posture_cost = np.zeros(model.nv)
        posture_cost[self._dofadr] = config.posture_cost
        self.posture_task = mink.PostureTask(model, cost=posture_cost)
        posture_q = self._q_full.copy()
        if config.posture is not None:
            posture_q[self._qadr] = np.asarray(config.posture, dtype=np.float64)
        self.posture_task.set_target(posture_q)

        vmax = FR3_LIMITS.dq_max * config.velocity_scale
        self.limits: list[mink.Limit] = [
            mink.ConfigurationLimit(model, min_distance_from_limits=config.min_distance_from_limits),
            mink.VelocityLimit(model, {n: float(v) for n, v in zip(ARM_JOINT_NAMES, vmax, strict=True)}),
        ]
        arm = set(self._qadr.tolist())
        frozen = [int(model.jnt_dofadr[j]) for j in range(model.njnt)
                  if int(model.jnt_qposadr[j]) not in arm]
        self.constraints: list[mink.Task] = []
        if frozen:
            self.constraints.append(mink.DofFreezingTask(model, dof_indices=frozen))
        self._arm_geoms = _arm_collision_geoms(model)
        self._obstacle_geoms = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, OBSTACLE_PREFIX + o.name)
            for o in obstacles
        ]
        self._obstacle_names = [o.name for o in obstacles]
        if self._obstacle_geoms and self._arm_geoms:
            self.limits.append(mink.CollisionAvoidanceLimit(
                model, geom_pairs=[(self._arm_geoms, self._obstacle_geoms)],
                minimum_distance_from_collisions=config.collision_margin,
                collision_detection_distance=config.collision_detection_distance,
            ))
        elif self._obstacle_geoms:
            logger.warning("the FR3 MJCF has no collision geoms on the arm; obstacles are ignored")

    # --- IKBackend ---------------------------------------------------------------------------
    def reset(self, q: Array) -> None:
        """Set the current configuration (7,) [rad] (fingers stay at the keyframe's)."""
        full = self._q_full.copy()
        full[self._qadr] = np.asarray(q, dtype=np.float64)
        self.configuration.update(full)

    @property
    def q(self) -> Array:
        """(7,) [rad] the current arm configuration."""
        return np.asarray(self.configuration.q[self._qadr], dtype=np.float64).copy()

    def solve(
        self, position: Array, rotation: Array, avoid_obstacles: bool = True, min_iterations: int = 0,
    ) -> IKStep:
        """Iterate towards the TCP pose (see :class:`~franka_icem.ik.base.IKBackend`).

        Raises:
            IKError: if the QP has no solution (e.g. the constraints contradict each other).
        """
        cfg = self.config
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position)
        self.frame_task.set_target(target)
        tol_p = cfg.convergence * cfg.tolerance_pos
        tol_r = cfg.convergence * cfg.tolerance_rot
        data = self.configuration.data
        pos_err = float(np.linalg.norm(data.site_xpos[self._site] - position))
        rot_err = orientation_error(data.site_xmat[self._site].reshape(3, 3), rotation)
        it = 0
        # a target already within the convergence band is not chased: plan jitter below it would
        # otherwise drive large joint motion near singular configurations
        while (pos_err > tol_p or rot_err > tol_r or it < min_iterations) and it < cfg.max_iterations:
            it += 1
            try:
                v = mink.solve_ik(
                    self.configuration, [self.frame_task, self.posture_task], cfg.step_dt,
                    cfg.solver, damping=cfg.damping,
                    limits=self.limits if avoid_obstacles else self.limits[:2],
                    constraints=self.constraints or None,
                )
            except mink.NoSolutionFound as exc:
                raise IKError(f"mink found no IK step: {exc}") from exc
            self.configuration.integrate_inplace(v, cfg.step_dt)
            pos = data.site_xpos[self._site]
            rot = data.site_xmat[self._site].reshape(3, 3)
            pos_err = float(np.linalg.norm(pos - position))
            rot_err = orientation_error(rot, rotation)
        return IKStep(q=self.q, position=data.site_xpos[self._site].copy(),
                      position_error=pos_err, orientation_error=rot_err, iterations=it)

    def tcp_pose(self, q: Array) -> tuple[Array, Array]:
        """TCP (position (3,) [m], rotation (3, 3)) at ``q`` (7,) [rad]."""
        d = self._fk_data
        d.qpos[:] = self._q_full
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()

    def obstacle_distance(self, q: Array) -> tuple[float, str]:
        """Smallest arm-obstacle distance [m] at ``q`` and the pair (``"geom/obstacle"``)."""
        if not self._obstacle_geoms:
            return float("inf"), ""
        d = self._fk_data
        d.qpos[:] = self._q_full
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, d)
        fromto = np.zeros(6)
        best, pair = float("inf"), ""
        for g in self._arm_geoms:
            for o, name in zip(self._obstacle_geoms, self._obstacle_names, strict=True):
                dist = mujoco.mj_geomDistance(self.model, d, g, o, 1.0, fromto)
                if dist < best:
                    gname = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
                    best, pair = float(dist), f"{gname}/{name}"
        return best, pair
