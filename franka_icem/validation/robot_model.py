"""The validator's robot model: pinocchio on our URDF, with its collision geometry (coal).

This is deliberately not the generator's stack (MuJoCo / mink): kinematics, dynamics and
collision geometry come from the URDF through pinocchio and coal.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ModelError
from franka_icem.limits import ARM_JOINT_NAMES, FINGER_JOINT_NAMES

__all__ = ["RobotModelSpec", "ValidationModel", "default_model_spec", "load_validation_model"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RobotModelSpec:
    """Which URDF to load and what its frames are called.

    Attributes:
        urdf: the URDF file.
        srdf: SRDF whose ``disable_collisions`` pairs are skipped in self-collision checks.
        package_dirs: directories ``package://`` mesh paths resolve against.
        arm_joints: the 7 arm joints in trajectory column order.
        finger_joints: the finger joints (set to half the gripper width each).
        tcp_frame: the TCP frame.
    """

    urdf: Path
    srdf: Path | None = None
    package_dirs: tuple[Path, ...] = ()
    arm_joints: tuple[str, ...] = ARM_JOINT_NAMES
    finger_joints: tuple[str, ...] = FINGER_JOINT_NAMES
    tcp_frame: str = "fr3_tcp"


def default_model_spec() -> RobotModelSpec:
    """Our FR3 + Franka Hand URDF and SRDF (``franka_icem.robot``).

    Raises:
        ModelError: when the robot model package or its files are missing.
    """
    try:
        from franka_icem.robot import fr3_srdf_path, fr3_urdf_path
    except ImportError as exc:
        raise ModelError(f"the FR3 model (franka_icem.robot) is not available: {exc}") from exc
    urdf = Path(fr3_urdf_path())
    return RobotModelSpec(urdf=urdf, srdf=Path(fr3_srdf_path()), package_dirs=(urdf.parent,))


@dataclass
class ValidationModel:
    """A loaded robot: pinocchio model and data, collision geometry, index maps.

    Not frozen (pinocchio data is a work buffer); create one per thread.

    Attributes:
        spec: what was loaded.
        model: ``pinocchio.Model``.
        data: ``pinocchio.Data``.
        geom_model: ``pinocchio.GeometryModel`` of the collision geometry.
        arm_q: (7,) indices of the arm joints in the configuration vector.
        arm_v: (7,) indices of the arm joints in the velocity vector.
        finger_q: indices of the finger joints in the configuration vector.
        tcp_frame: frame id of the TCP.
        hand_joint: id of the joint the hand and TCP hang on (the last arm joint).
        self_pairs: (P, 2) geometry index pairs checked for self-collision (SRDF pairs removed,
            and pairs of geometries on one joint).
        moving_geoms: indices of geometries that move with some arm joint.
        geom_joint: (G,) parent joint of each geometry.
        reach: (7,) [m] for each arm joint, an upper bound on the distance from its axis of any
            point of the collision geometry it moves (for swept-motion bounds).
    """

    spec: RobotModelSpec
    model: Any
    data: Any
    geom_model: Any
    arm_q: NDArray[np.int64]
    arm_v: NDArray[np.int64]
    finger_q: NDArray[np.int64]
    tcp_frame: int
    hand_joint: int
    self_pairs: NDArray[np.int64]
    moving_geoms: NDArray[np.int64]
    geom_joint: NDArray[np.int64]
    reach: Array
    q_neutral: Array = field(default_factory=lambda: np.zeros(0))

    def full_q(self, q: Array, finger_width: float | Array = 0.08) -> Array:
        """Configuration vectors of the full model.

        Args:
            q: (N, 7) [rad] arm positions (or (7,)).
            finger_width: gripper opening [m] (scalar or (N,)); each finger gets half.

        Returns:
            (N, nq) (or (nq,)).
        """
        q = np.asarray(q, dtype=np.float64)
        single = q.ndim == 1
        q2 = np.atleast_2d(q)
        out = np.repeat(self.q_neutral[None, :], q2.shape[0], axis=0)
        out[:, self.arm_q] = q2
        if self.finger_q.size:
            half = 0.5 * np.broadcast_to(np.asarray(finger_width, dtype=np.float64), (q2.shape[0],))
            out[:, self.finger_q] = half[:, None]
        return out[0] if single else out


def _build(spec: RobotModelSpec) -> ValidationModel:
    import pinocchio as pin

    if not spec.urdf.is_file():
        raise ModelError(f"URDF {str(spec.urdf)!r} does not exist")
    try:
        model = pin.buildModelFromUrdf(str(spec.urdf))
        geom = pin.buildGeomFromUrdf(model, str(spec.urdf), pin.COLLISION,
                                     package_dirs=[str(p) for p in spec.package_dirs])
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"pinocchio cannot load {spec.urdf}: {exc}") from exc
    names = list(model.names)
    missing = [j for j in spec.arm_joints if j not in names]
    if missing:
        raise ModelError(f"{spec.urdf}: joints {missing} not found; joints are {names[1:]}")
    arm_ids = [model.getJointId(j) for j in spec.arm_joints]
    arm_q = np.array([model.joints[i].idx_q for i in arm_ids], dtype=np.int64)
    arm_v = np.array([model.joints[i].idx_v for i in arm_ids], dtype=np.int64)
    finger_q = np.array([model.joints[model.getJointId(j)].idx_q for j in spec.finger_joints
                         if j in names], dtype=np.int64)
    if not model.existFrame(spec.tcp_frame):
        raise ModelError(f"{spec.urdf}: no frame {spec.tcp_frame!r}")
    tcp = model.getFrameId(spec.tcp_frame)
    hand_joint = int(model.frames[tcp].parentJoint)

    geom.addAllCollisionPairs()
    if spec.srdf is not None:
        if not spec.srdf.is_file():
            raise ModelError(f"SRDF {str(spec.srdf)!r} does not exist")
        pin.removeCollisionPairs(model, geom, str(spec.srdf))
    geom_joint = np.array([g.parentJoint for g in geom.geometryObjects], dtype=np.int64)
    pairs = [(cp.first, cp.second) for cp in geom.collisionPairs
             if geom_joint[cp.first] != geom_joint[cp.second]]
    moving = np.flatnonzero(geom_joint != 0)

    # Reach bound: distance from joint i's origin along the chain to each geometry it moves.
    data = model.createData()
    q0 = pin.neutral(model)
    reach = np.zeros(len(arm_ids))
    for g, gobj in enumerate(geom.geometryObjects):
        j = int(geom_joint[g])
        if j == 0:
            continue
        gobj.geometry.computeLocalAABB()
        radius = float(np.linalg.norm(gobj.placement.translation)) + float(gobj.geometry.aabb_radius) + float(
            np.linalg.norm(gobj.geometry.aabb_center))
        # walk up the kinematic tree, adding the length of each fixed joint-to-joint offset
        length = radius
        while j != 0:
            if j in arm_ids:
                k = arm_ids.index(j)
                reach[k] = max(reach[k], length)
            length += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = int(model.parents[j])
    del data
    pair_arr = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    logger.info("validation model %s: %d geometries, %d self-collision pairs", spec.urdf,
                len(geom.geometryObjects), len(pair_arr))
    return ValidationModel(
        spec=spec, model=model, data=model.createData(), geom_model=geom, arm_q=arm_q, arm_v=arm_v,
        finger_q=finger_q, tcp_frame=tcp, hand_joint=hand_joint, self_pairs=pair_arr,
        moving_geoms=moving, geom_joint=geom_joint, reach=reach, q_neutral=np.asarray(q0),
    )


@lru_cache(maxsize=4)
def _cached(spec: RobotModelSpec) -> ValidationModel:
    return _build(spec)


def load_validation_model(spec: RobotModelSpec | None = None) -> ValidationModel:
    """Load (once per spec, cached) the validator's robot model.

    Raises:
        ModelError: when the URDF or SRDF is missing or does not load, or lacks the joints and
            TCP frame.
    """
    return _cached(spec or default_model_spec())
