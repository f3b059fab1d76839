"""validate_trajectory: run every check family on a trajectory and collect the report.

The validator is a second, independent stack: it reads positions as the robot would receive
them, takes derivatives by finite differences, uses pinocchio on our URDF for kinematics and
dynamics and coal for collisions, and never calls the generator's code (mink, MuJoCo, toppra,
the IK or the time parameterisation).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.errors import FrankaIcemError
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.trajectory_io import Timeline, read_timeline, timeline_from_trajectory
from franka_icem.validation.config import ValidationConfig
from franka_icem.validation.context import CheckContext
from franka_icem.validation.kinematic_checks import (
    check_commanded,
    check_gripper_timing,
    check_joint_limits,
    check_rest_and_continuity,
    check_structure,
)
from franka_icem.validation.obstacles import SceneBox, default_scene_boxes
from franka_icem.validation.report import CheckResult, ValidationReport, Violation

__all__ = ["validate_file", "validate_timeline", "validate_trajectory"]

logger = logging.getLogger(__name__)


def validate_trajectory(
    traj: JointTrajectory,
    config: ValidationConfig | None = None,
    plan: CartesianPlan | None = None,
    obstacles: Sequence[SceneBox] | None = None,
) -> ValidationReport:
    """Check a trajectory against everything the FR3 would reject or that could hurt it.

    Args:
        traj: the trajectory, laid out on the 1 kHz timeline with hold rows during gripper
            actions (the times in the report are on that timeline, as in the exported files).
        config: limits, margins, tolerances and check toggles (default: conservative).
        plan: the Cartesian plan the trajectory should follow (enables the plan checks).
        obstacles: boxes the arm must not touch; None: a table top at z = 0; () for none.

    Returns:
        The report; ``report.passed`` is True only when no error was found.
    """
    return validate_timeline(timeline_from_trajectory(traj), config, plan, obstacles)


def validate_file(
    path: str | Path,
    config: ValidationConfig | None = None,
    fmt: str | None = None,
    plan: CartesianPlan | None = None,
    obstacles: Sequence[SceneBox] | None = None,
) -> ValidationReport:
    """Validate a trajectory file of any supported format (see :func:`read_timeline`).

    Raises:
        TrajectoryFormatError: when the file's structure cannot be read at all.
    """
    return validate_timeline(read_timeline(path, fmt), config, plan, obstacles)


def validate_timeline(
    tl: Timeline,
    config: ValidationConfig | None = None,
    plan: CartesianPlan | None = None,
    obstacles: Sequence[SceneBox] | None = None,
) -> ValidationReport:
    """Validate rows as a file holds them (see :func:`validate_trajectory`)."""
    cfg = config or ValidationConfig()
    boxes = tuple(default_scene_boxes() if obstacles is None else obstacles)
    times = tl.nominal_time()
    runner = _CheckRunner(cfg, times)

    for text in tl.notes:
        runner.warnings.append(Violation(kind="reader_note", joint=None, time=float(times[0]), value=0.0,
                                         bound=0.0, severity="warning", detail=text))

    structure = check_structure(tl, cfg)
    seven = tl.q.shape[1] == 7
    finite = all(arr is None or bool(np.all(np.isfinite(arr))) for arr in (tl.q, tl.dq, tl.ddq))

    def kinematics() -> list[Violation]:
        out = list(structure)
        if seven:
            out += check_joint_limits(tl, cfg)
            out += check_rest_and_continuity(tl, cfg)
            out += check_gripper_timing(tl, cfg)
            out += check_commanded(tl, cfg)
        return out

    runner.run("kinematics", kinematics)
    model_skip = None if seven and finite else (
        "needs 7 joints" if not seven else "non-finite samples")

    ctx = CheckContext(tl, cfg, boxes, plan=plan)
    _run_model_checks(runner, ctx, plan, boxes, model_skip)
    errors, warnings, checks = runner.errors, runner.warnings, runner.checks

    for note in ctx.notes:
        (errors if note.severity == "error" else warnings).append(note)
    kept, suppressed = _cap(errors, cfg.max_violations_per_check)
    kept_w, suppressed_w = _cap(warnings, cfg.max_violations_per_check)
    duration = float(times[-1] - times[0])
    return ValidationReport(
        violations=tuple(kept),
        warnings=tuple(kept_w),
        checks=tuple(checks),
        source=tl.source,
        num_samples=tl.num_rows,
        duration=duration,
        suppressed=suppressed,
        suppressed_warnings=suppressed_w,
        config={**cfg.to_dict(), "obstacles": [b.to_dict() for b in boxes]},
    )


@dataclass
class _CheckRunner:
    """Runs the validator's checks in turn: skip rules, timing, and the errors and warnings
    they find (a check that cannot run is a ``check_unavailable`` error at the first row's
    nominal time)."""

    cfg: ValidationConfig
    times: NDArray[np.float64]
    errors: list[Violation] = field(default_factory=list)
    warnings: list[Violation] = field(default_factory=list)
    checks: list[CheckResult] = field(default_factory=list)

    def run(self, name: str, func: Callable[[], list[Violation]], skip: str | None = None) -> None:
        """Runs check ``name`` unless the config disables it or ``skip`` gives a reason."""
        if not self.cfg.enabled(name):
            self.checks.append(CheckResult(name, "skipped", "disabled"))
            return
        if skip is not None:
            self.checks.append(CheckResult(name, "skipped", skip))
            return
        start = time.perf_counter()
        try:
            found = func()
        except (FrankaIcemError, ImportError) as exc:
            logger.info("check %s could not run: %s", name, exc)
            self.errors.append(Violation(kind="check_unavailable", joint=None, time=float(self.times[0]),
                                         value=0.0, bound=0.0, detail=f"{name}: {exc}"))
            self.checks.append(CheckResult(name, "failed", f"could not run: {exc}",
                                           time.perf_counter() - start))
            return
        seconds = time.perf_counter() - start
        errs = [v for v in found if v.severity == "error"]
        self.errors.extend(errs)
        self.warnings.extend(v for v in found if v.severity == "warning")
        self.checks.append(CheckResult(name, "failed" if errs else "passed", "", seconds))


def _run_model_checks(runner: _CheckRunner, ctx: CheckContext, plan: CartesianPlan | None,
                      boxes: Sequence[SceneBox], model_skip: str | None) -> None:
    """The checks on the robot model: torques, self and obstacle collisions, the Cartesian
    path, and the plan (each imported only when it runs)."""

    def dynamics() -> list[Violation]:
        from franka_icem.validation.dynamics_checks import check_torques

        return check_torques(ctx)

    def self_collision() -> list[Violation]:
        from franka_icem.validation.collision_checks import check_self_collision

        return check_self_collision(ctx)

    def obstacle_collision() -> list[Violation]:
        from franka_icem.validation.collision_checks import check_obstacle_collision

        return check_obstacle_collision(ctx)

    def cartesian() -> list[Violation]:
        from franka_icem.validation.cartesian_checks import check_cartesian

        return check_cartesian(ctx)

    def plan_checks() -> list[Violation]:
        from franka_icem.validation.plan_checks import check_plan

        if plan is None:  # pragma: no cover - guarded by the skip below
            return []
        return check_plan(ctx, plan)

    runner.run("dynamics", dynamics, model_skip)
    runner.run("self_collision", self_collision, model_skip)
    runner.run("obstacles", obstacle_collision,
               model_skip or (None if boxes else "no obstacles given"))
    runner.run("cartesian", cartesian, model_skip)
    runner.run("plan", plan_checks, model_skip or (None if plan is not None else "no plan given"))


def _cap(found: list[Violation], limit: int) -> tuple[list[Violation], dict[str, int]]:
    found = sorted(found, key=lambda v: (v.time, v.kind, v.joint or ""))
    per: dict[tuple[str, str | None], int] = {}
    kept: list[Violation] = []
    suppressed: dict[str, int] = {}
    for v in found:
        key = (v.kind, v.joint)
        per[key] = per.get(key, 0) + 1
        if per[key] <= limit:
            kept.append(v)
        else:
            suppressed[v.kind] = suppressed.get(v.kind, 0) + 1
    return kept, suppressed
