"""Consistency checks of the FR3 model files (``franka-icem model check``).

Each check returns a :class:`ModelCheckResult`; :func:`check_model_files` runs them all on a model
directory and returns a :class:`ModelCheckReport` whose ``passed`` is the verdict.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, ModelError
from franka_icem.limits import POSITION_TABLE_2022, POSITION_TABLE_2025
from franka_icem.paths import fr3_dir
from franka_icem.robot.fr3_description import FR3, FR3Description
from franka_icem.robot.generate import SCENE_FILES, stale_model_files

if TYPE_CHECKING:
    import mujoco
    import pinocchio

__all__ = [
    "ModelCheckConfig",
    "ModelCheckReport",
    "ModelCheckResult",
    "check_model_files",
    "mujoco_frames",
    "pinocchio_frames",
    "random_configurations",
    "rotation_angle",
    "simulate_from_home",
]

logger = logging.getLogger(__name__)
Array = NDArray[np.float64]

MUJOCO_FRAMES: tuple[str, str] = ("flange", "tcp")
"""MJCF sites compared with :data:`URDF_FRAMES`."""
URDF_FRAMES: tuple[str, str] = ("fr3_link8", "fr3_tcp")
"""URDF frames of the flange and the TCP."""


@dataclass(frozen=True)
class ModelCheckConfig:
    """Settings of :func:`check_model_files`.

    Attributes:
        n_configurations: random arm configurations for the MuJoCo-vs-pinocchio FK comparison.
        seed: seed of those configurations.
        sim_seconds: simulated time per scene, from the ``home`` keyframe [s].
        fk_tolerance: largest allowed position [m] and rotation [rad] difference.
    """

    n_configurations: int = 300
    seed: int = 0
    sim_seconds: float = 1.0
    fk_tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if self.n_configurations < 1:
            raise ConfigError(f"n_configurations must be >= 1, got {self.n_configurations}")
        if not self.sim_seconds > 0:
            raise ConfigError(f"sim_seconds must be > 0 [s], got {self.sim_seconds}")
        if not self.fk_tolerance > 0:
            raise ConfigError(f"fk_tolerance must be > 0, got {self.fk_tolerance}")


@dataclass(frozen=True)
class ModelCheckResult:
    """One check: its name, verdict and a one-line detail with the measured numbers."""

    name: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class ModelCheckReport:
    """All checks of one model directory.

    Attributes:
        model_dir: the directory checked.
        results: every check, in the order run.
    """

    model_dir: Path
    results: tuple[ModelCheckResult, ...]

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return all(r.passed for r in self.results)

    @property
    def failures(self) -> tuple[ModelCheckResult, ...]:
        """The checks that failed."""
        return tuple(r for r in self.results if not r.passed)


# --- helpers shared with the tests ---------------------------------------------------------------
def random_configurations(n: int, seed: int, desc: FR3Description = FR3) -> Array:
    """``n`` arm configurations drawn uniformly inside the joint limits, (n, 7) [rad]."""
    rng = np.random.default_rng(seed)
    lo = np.array([j.q_min for j in desc.joints])
    hi = np.array([j.q_max for j in desc.joints])
    return np.asarray(lo + (hi - lo) * rng.random((n, 7)), dtype=np.float64)


def mujoco_frames(model: mujoco.MjModel, q: Array, sites: tuple[str, ...] = MUJOCO_FRAMES,
                  finger: float = 0.04) -> tuple[Array, Array]:
    """World poses of MJCF sites over arm configurations.

    Args:
        model: a compiled FR3 model (``fr3.xml`` or a scene including it).
        q: arm configurations, (N, 7) [rad].
        sites: site names.
        finger: opening of each finger [m].

    Returns:
        (positions (N, S, 3) [m], rotation matrices (N, S, 3, 3)).
    """
    import mujoco

    data = mujoco.MjData(model)
    arm = [model.joint(f"fr3_joint{i}").qposadr[0] for i in range(1, 8)]
    fingers = [model.joint(n).qposadr[0] for n in ("fr3_finger_joint1", "fr3_finger_joint2")]
    ids = [model.site(s).id for s in sites]
    q = np.atleast_2d(q)
    pos = np.zeros((len(q), len(ids), 3))
    rot = np.zeros((len(q), len(ids), 3, 3))
    for k, qk in enumerate(q):
        data.qpos[arm] = qk
        data.qpos[fingers] = finger
        mujoco.mj_kinematics(model, data)
        for s, sid in enumerate(ids):
            pos[k, s] = data.site_xpos[sid]
            rot[k, s] = data.site_xmat[sid].reshape(3, 3)
    return pos, rot


def pinocchio_frames(model: pinocchio.Model, q: Array, frames: tuple[str, ...] = URDF_FRAMES,
                     joint_names: tuple[str, ...] | None = None, finger: float = 0.04
                     ) -> tuple[Array, Array]:
    """World poses of URDF frames over arm configurations (pinocchio).

    Args:
        model: a pinocchio model of the URDF.
        q: arm configurations, (N, 7) [rad].
        frames: frame names.
        joint_names: the 7 arm joint names in ``model`` (default ``fr3_joint1..7``).
        finger: value of every other 1-DoF joint (the fingers) [m].

    Returns:
        (positions (N, F, 3) [m], rotation matrices (N, F, 3, 3)).
    """
    import pinocchio as pin

    names = joint_names or tuple(f"fr3_joint{i}" for i in range(1, 8))
    data = model.createData()
    idx = [model.joints[model.getJointId(n)].idx_q for n in names]
    ids = [model.getFrameId(f) for f in frames]
    for f, fid in zip(frames, ids, strict=True):
        if fid >= model.nframes:
            raise ModelError(f"URDF has no frame {f!r}")
    q = np.atleast_2d(q)
    pos = np.zeros((len(q), len(ids), 3))
    rot = np.zeros((len(q), len(ids), 3, 3))
    full = pin.neutral(model)
    full[:] = finger
    for k, qk in enumerate(q):
        full[idx] = qk
        pin.framesForwardKinematics(model, data, full)
        for s, fid in enumerate(ids):
            pos[k, s] = data.oMf[fid].translation
            rot[k, s] = data.oMf[fid].rotation
    return pos, rot


def rotation_angle(r1: Array, r2: Array) -> Array:
    """Angle of ``r1^T r2`` [rad] over leading axes of (..., 3, 3) rotation stacks."""
    rel = np.einsum("...ji,...jk->...ik", r1, r2)
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    # arccos is ill-conditioned near 0: use the skew part as well
    skew = np.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0],
                     rel[..., 1, 0] - rel[..., 0, 1]], axis=-1)
    return np.asarray(np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), cos), dtype=np.float64)


def simulate_from_home(model: mujoco.MjModel, seconds: float) -> tuple[int, dict[str, int]]:
    """Step ``model`` for ``seconds`` from its ``home`` keyframe (or qpos0 without one).

    Returns:
        (number of steps, MuJoCo warning counters that are non-zero, by warning name).
    """
    import mujoco

    data = mujoco.MjData(model)
    if model.nkey > 0:
        key = model.key("home").id if "home" in [model.key(i).name for i in range(model.nkey)] else 0
        mujoco.mj_resetDataKeyframe(model, data, key)
    steps = round(seconds / model.opt.timestep)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    warnings = {
        mujoco.mjtWarning(i).name: int(data.warning[i].number)
        for i in range(len(data.warning))
        if data.warning[i].number > 0
    }
    if not np.all(np.isfinite(data.qpos)):
        warnings["non-finite qpos"] = 1
    return steps, warnings


# --- the checks ----------------------------------------------------------------------------------
def _check_files_current(model_dir: Path, desc: FR3Description) -> ModelCheckResult:
    stale = stale_model_files(model_dir, desc)
    detail = "match the description" if not stale else f"stale or missing: {', '.join(stale)}"
    return ModelCheckResult("files up to date", not stale, detail)


def _check_scenes(model_dir: Path, config: ModelCheckConfig) -> list[ModelCheckResult]:
    import mujoco

    out = []
    for name in SCENE_FILES:
        path = model_dir / name
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            out.append(ModelCheckResult(f"{name} compiles and steps", False, f"compile error: {exc}"))
            continue
        steps, warnings = simulate_from_home(model, config.sim_seconds)
        ok = not warnings
        detail = f"{steps} steps of {model.opt.timestep:g} s, " + (
            f"warnings {warnings}" if warnings else "no warnings"
        )
        out.append(ModelCheckResult(f"{name} compiles and steps", ok, detail))
    return out


def _check_home(model_dir: Path, desc: FR3Description) -> list[ModelCheckResult]:
    import mujoco
    import pinocchio as pin

    model = mujoco.MjModel.from_xml_path(str(model_dir / "fr3.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    robot = set(desc.link_names)
    pairs = sorted({
        (model.body(model.geom_bodyid[c.geom1]).name, model.body(model.geom_bodyid[c.geom2]).name)
        for c in data.contact[: data.ncon]
    })
    own = [p for p in pairs if p[0] in robot and p[1] in robot]
    results = [ModelCheckResult("home: no MuJoCo self-contact", not own,
                           f"contacts {own}" if own else f"{data.ncon} contacts")]

    urdf = str(model_dir / "fr3.urdf")
    pmodel = pin.buildModelFromUrdf(urdf)
    gmodel = pin.buildGeomFromUrdf(pmodel, urdf, pin.GeometryType.COLLISION)
    gmodel.addAllCollisionPairs()
    pin.removeCollisionPairs(pmodel, gmodel, str(model_dir / "fr3.srdf"), False)
    pdata, gdata = pmodel.createData(), pin.GeometryData(gmodel)
    q = pin.neutral(pmodel)
    q[:] = desc.hand.finger_stroke
    q[[pmodel.joints[pmodel.getJointId(j.name)].idx_q for j in desc.joints]] = desc.home_q
    pin.computeCollisions(pmodel, pdata, gmodel, gdata, q, False)
    hits = [
        (gmodel.geometryObjects[p.first].name, gmodel.geometryObjects[p.second].name)
        for k, p in enumerate(gmodel.collisionPairs)
        if gdata.collisionResults[k].isCollision()
    ]
    detail = f"{len(gmodel.collisionPairs)} geometry pairs checked" + (f", hits {hits}" if hits else "")
    results.append(ModelCheckResult("home: no pinocchio/coal self-collision", not hits, detail))

    tcp_z = data.site("tcp").xmat.reshape(3, 3)[:, 2]
    err = float(np.linalg.norm(tcp_z - np.array([0.0, 0.0, -1.0])))
    results.append(ModelCheckResult("home: TCP points down", err < 1e-6, f"|z_tcp - (0,0,-1)| = {err:.1e}"))
    return results


def _check_fk(model_dir: Path, desc: FR3Description, config: ModelCheckConfig) -> ModelCheckResult:
    import mujoco
    import pinocchio as pin

    q = random_configurations(config.n_configurations, config.seed, desc)
    mpos, mrot = mujoco_frames(mujoco.MjModel.from_xml_path(str(model_dir / "fr3.xml")), q)
    ppos, prot = pinocchio_frames(pin.buildModelFromUrdf(str(model_dir / "fr3.urdf")), q)
    dp = float(np.max(np.linalg.norm(mpos - ppos, axis=-1)))
    dr = float(np.max(rotation_angle(mrot, prot)))
    ok = dp <= config.fk_tolerance and dr <= config.fk_tolerance
    return ModelCheckResult(
        "FK MuJoCo vs pinocchio",
        ok,
        f"{len(q)} configurations, flange + TCP: max {dp:.1e} m, {dr:.1e} rad",
    )


def _check_limits(desc: FR3Description) -> ModelCheckResult:
    lo = np.array([j.q_min for j in desc.joints])
    hi = np.array([j.q_max for j in desc.joints])
    inside = all(
        bool(np.all(lo >= table[0]) and np.all(hi <= table[1]))
        for table in (POSITION_TABLE_2025, POSITION_TABLE_2022)
    )
    return ModelCheckResult("joint ranges inside both tables", inside,
                       "2025 and 2022 position tables" if inside else "a range exceeds a table")


def check_model_files(model_dir: str | Path | None = None, config: ModelCheckConfig | None = None,
                      desc: FR3Description = FR3) -> ModelCheckReport:
    """Run every model check on ``model_dir`` (default ``robots/fr3``).

    Raises:
        ModelError: if ``model_dir`` is not a directory.
    """
    folder = Path(model_dir) if model_dir is not None else fr3_dir()
    if not folder.is_dir():
        raise ModelError(f"model directory {str(folder)!r} does not exist")
    cfg = config or ModelCheckConfig()
    results = [_check_files_current(folder, desc)]
    results += _check_scenes(folder, cfg)
    missing = [n for n in ("fr3.xml", "fr3.urdf", "fr3.srdf") if not (folder / n).is_file()]
    if missing:
        results.append(ModelCheckResult("model files present", False, f"missing: {', '.join(missing)}"))
    else:
        results += _check_home(folder, desc)
        results.append(_check_fk(folder, desc, cfg))
    results.append(_check_limits(desc))
    for r in results:
        logger.info("%s: %s (%s)", r.name, "ok" if r.passed else "FAILED", r.detail)
    return ModelCheckReport(folder, tuple(results))
