"""From a plan (or an existing trajectory file) to a validated export: IK, retiming, validation."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from franka_icem.cartesian_plan import CartesianPlan, check_same_plan, load_plan
from franka_icem.errors import ConfigError, FrankaIcemError
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.paths import trajectories_dir
from franka_icem.timing.config import RetimeConfig
from franka_icem.trajectory_io import default_suffix, read_trajectory
from franka_icem.validation import SceneBox, ValidationConfig, validate_trajectory

from .exporter import ExportResult, export_trajectory

__all__ = [
    "PlanToTrajectoryUnavailable",
    "default_output",
    "export_from_file",
    "export_from_plan",
    "ik_obstacles",
    "newest_plan",
    "trajectory_from_plan",
]

logger = logging.getLogger(__name__)

PLAN_SUFFIX = ".plan.json"


class PlanToTrajectoryUnavailable(FrankaIcemError):
    """The IK or time-parameterisation stage this installation needs is missing."""


def newest_plan(directory: str | Path | None = None) -> Path:
    """The most recently modified ``*.plan.json`` under ``directory`` (default ``trajectories/``).

    Raises:
        ConfigError: when there is none.
    """
    root = Path(directory) if directory is not None else trajectories_dir()
    plans = sorted(root.rglob(f"*{PLAN_SUFFIX}"), key=lambda p: (p.stat().st_mtime, str(p)))
    if not plans:
        raise ConfigError(
            f"no plan (*{PLAN_SUFFIX}) under {str(root)!r}; run 'franka-icem plan' first or pass "
            "--plan / --trajectory"
        )
    return plans[-1]


def default_output(source: Path, fmt: str) -> Path:
    """``trajectories/NAME.<fmt suffix>`` for a source ``NAME.plan.json`` or ``NAME.<ext>``."""
    name = source.name
    stem = name[: -len(PLAN_SUFFIX)] if name.endswith(PLAN_SUFFIX) else source.stem
    tag = {"csv": "", "libfranka": ".libfranka", "ros2": ".ros2", "json": ".trajectory"}[fmt]
    return source.parent / f"{stem}{tag}{default_suffix(fmt)}"


def ik_obstacles(boxes: Sequence[SceneBox]) -> tuple[Any, ...]:
    """Table and shelf boxes for the IK (objects are what it must reach, not avoid)."""
    import pinocchio as pin

    from franka_icem.ik.obstacles import BoxObstacle

    out = []
    for b in boxes:
        if b.kind == "object":
            continue
        x, y, z, w = (float(v) for v in pin.Quaternion(b.rotation).coeffs())
        out.append(BoxObstacle(name=b.name, pos=tuple(b.position.tolist()),
                               half_size=tuple(b.half_extents.tolist()),
                               quat=(w, x, y, z)))
    return tuple(out)


def trajectory_from_plan(
    plan: CartesianPlan, start_q: Any = None, obstacles: Sequence[SceneBox] | None = None,
    retime_config: RetimeConfig | None = None,
) -> tuple[JointTrajectory, dict[str, Any]]:
    """IK (:func:`franka_icem.ik.plan_to_path.plan_to_joint_path`) then time parameterisation
    (:func:`franka_icem.timing.retime.retime`) of a plan.

    Args:
        plan: the plan.
        start_q: (7,) [rad] the robot's configuration (default: the IK's, the ready pose).
        obstacles: scene boxes; tables and shelves are passed to the IK (default: its table).
        retime_config: time parameterisation settings (default ``RetimeConfig()``: the plan's
            own timing, slowed only where a limit binds).

    Returns:
        (trajectory, provenance for the manifest).

    Raises:
        PlanToTrajectoryUnavailable: when the IK or retiming stage is not installed.
        IKError, TimeParameterizationError: when a stage fails.
    """
    try:
        from franka_icem.ik.plan_to_path import plan_to_joint_path
        from franka_icem.timing.retime import retime
    except ImportError as exc:  # pragma: no cover - both stages ship with the package
        raise PlanToTrajectoryUnavailable(
            "exporting from a plan needs the IK (franka_icem.ik.plan_to_path) and time "
            f"parameterisation (franka_icem.timing.retime) stages, which are missing ({exc}); "
            "export an existing trajectory with --trajectory instead"
        ) from exc
    boxes = None if obstacles is None else ik_obstacles(obstacles)
    path = plan_to_joint_path(plan, start_q=start_q, obstacles=boxes)
    traj = retime(path, retime_config)
    return traj, {"ik": dict(path.metadata), "retime": dict(traj.metadata)}


def _scene(twin: str | Path | None, obstacles: Sequence[SceneBox] | None,
           plan: CartesianPlan | None) -> Sequence[SceneBox] | None:
    if twin is not None and obstacles is not None:
        raise ConfigError("give either a twin file or obstacles, not both")
    from franka_icem.validation.scene import obstacles_from_plan, obstacles_from_twin

    if twin is not None:
        return obstacles_from_twin(twin, plan)
    if obstacles is None and plan is not None:
        return obstacles_from_plan(plan)
    return obstacles


def export_from_plan(
    plan_path: str | Path | None,
    fmt: str,
    out: str | Path | None = None,
    config: ValidationConfig | None = None,
    force: bool = False,
    obstacles: Sequence[SceneBox] | None = None,
    twin: str | Path | None = None,
    retime_config: RetimeConfig | None = None,
) -> ExportResult:
    """Plan file -> IK -> retiming -> validation (with the plan checks) -> export.

    Args:
        plan_path: the plan; None takes the newest under ``trajectories/``.
        fmt: export format.
        out: output path (default: beside the plan, see :func:`default_output`).
        config: validation settings.
        force: export even when validation fails (marked as failed in the manifest).
        obstacles: scene boxes (default: a table at z = 0).
        twin: a twin config file to take the scene from instead (objects placed from the plan's
            episode metadata). Without ``obstacles`` and ``twin``, the scene recorded in the
            plan's metadata is used when there is one, else a table top at z = 0.
        retime_config: time parameterisation settings (default: the plan's own timing).

    Raises:
        ValidationFailed: when validation fails and ``force`` is False.
    """
    path = Path(plan_path) if plan_path is not None else newest_plan()
    plan = load_plan(path)
    cfg = config or ValidationConfig()
    boxes = _scene(twin, obstacles, plan)
    traj, provenance = trajectory_from_plan(plan, start_q=cfg.start_q, obstacles=boxes,
                                            retime_config=retime_config)
    report = validate_trajectory(traj, cfg, plan=plan, obstacles=boxes)
    target = Path(out) if out is not None else default_output(path, fmt)
    return export_trajectory(traj, fmt, target, report, force=force, source_plan=path,
                             plan_sha256=plan.sha256(),
                             provenance={**provenance, "twin": None if twin is None else str(twin)})


def export_from_file(
    trajectory_path: str | Path,
    fmt: str,
    out: str | Path | None = None,
    config: ValidationConfig | None = None,
    force: bool = False,
    obstacles: Sequence[SceneBox] | None = None,
    plan_path: str | Path | None = None,
    twin: str | Path | None = None,
) -> ExportResult:
    """Re-export an existing trajectory file (any format) after validating it.

    Raises:
        TrajectoryFormatError: when the file does not read strictly as a trajectory.
        ConfigError: when ``plan_path`` is not the plan the trajectory records it was made from
            (its ``plan_sha256``, for a csv file from the export manifest beside it), or the
            output is the input.
        ValidationFailed: when validation fails and ``force`` is False.
    """
    src = Path(trajectory_path)
    traj = read_trajectory(src)
    plan = load_plan(plan_path) if plan_path is not None else None
    if plan is not None:
        check_same_plan(traj.metadata.get("plan_sha256"), plan, repr(str(plan_path)))
    report = validate_trajectory(traj, config, plan=plan, obstacles=_scene(twin, obstacles, plan))
    target = Path(out) if out is not None else default_output(src, fmt)
    if target.resolve() == src.resolve():
        raise ConfigError(f"output {str(target)!r} is the input file; choose another with -o")
    return export_trajectory(traj, fmt, target, report, force=force,
                             source_plan=None if plan_path is None else Path(plan_path),
                             source_trajectory=src,
                             plan_sha256=None if plan is None else plan.sha256())
