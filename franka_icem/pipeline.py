"""The whole product in one call: plan in the twin -> export (IK, retiming, validation) -> replay
on the 7-DoF FR3 in the same scene.

This is the library function behind ``franka-icem pipeline``; each stage is the same function
its own command calls, so a pipeline run and the stage-by-stage commands give the same files.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from franka_icem.cartesian_plan import save_plan
from franka_icem.errors import FrankaIcemError, ValidationFailed
from franka_icem.plan_task import PlanResult, TaskPlanConfig, plan_task
from franka_icem.planners import MPCProgress

if TYPE_CHECKING:
    from franka_icem.export.exporter import ExportResult
    from franka_icem.replay.report import ReplayReport

__all__ = ["PipelineConfig", "PipelineResult", "run_pipeline"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PipelineConfig:
    """What ``run_pipeline`` does besides planning.

    Attributes:
        out_dir: directory for the plan, the exported trajectory, its manifest and the replay
            artefacts.
        fmt: export format (``csv``, ``libfranka``, ``ros2`` or ``json``).
        video: render the FR3 replay into ``<out_dir>/<name>.replay.mp4``.
        video_speed: playback speed of the video (2 = twice real time).
        video_fps: video frame rate.
        video_size: (width, height) in pixels, multiples of 16.
        plots: write replay plots into ``<out_dir>/<name>_plots/``.
    """

    out_dir: Path
    fmt: str = "csv"
    video: bool = True
    plots: bool = True
    video_speed: float = 2.0
    video_fps: int = 15
    video_size: tuple[int, int] = (480, 368)


@dataclass(frozen=True)
class PipelineResult:
    """Outcome of every stage that ran (later stages are None when an earlier one failed).

    Attributes:
        plan: the planning result.
        plan_path: where the plan was written.
        export: the export result (None if planning failed or export raised).
        export_error: the reason the export stopped, if it did.
        replay: the FR3 replay report (None if there was nothing to replay).
        files: every file written.
    """

    plan: PlanResult
    plan_path: Path
    export: ExportResult | None = None
    export_error: str | None = None
    replay: ReplayReport | None = None
    files: list[Path] = field(default_factory=list)

    @property
    def twin_success(self) -> bool:
        """The task succeeded in the twin."""
        return bool(self.plan.plan.success)

    @property
    def validated(self) -> bool:
        """The exported trajectory passed validation."""
        return self.export is not None and self.export.passed

    @property
    def fr3_success(self) -> bool:
        """The FR3 replay succeeded and nothing unsafe happened."""
        return self.replay is not None and self.replay.passed

    @property
    def passed(self) -> bool:
        """Every stage succeeded."""
        return self.twin_success and self.validated and self.fr3_success


def run_pipeline(
    request: TaskPlanConfig,
    config: PipelineConfig,
    progress: Callable[[MPCProgress], None] | None = None,
    stage: Callable[[str], None] | None = None,
) -> PipelineResult:
    """Plan, export and replay one task.

    Args:
        request: the planning request (task, planner, seed, twin, ...).
        config: output directory, export format, video and plots.
        progress: called after every planning step.
        stage: called with the name of each stage as it starts.

    Returns:
        The result of every stage that ran. Planning that does not succeed stops the pipeline
        (nothing to export); a trajectory that fails validation is not replayed.
    """
    from franka_icem.export.pipeline import default_output, export_from_plan

    def announce(name: str) -> None:
        log.info("pipeline stage: %s", name)
        if stage is not None:
            stage(name)

    req = request.resolved()
    name = f"{req.task}_seed{req.seed}"
    out = Path(config.out_dir)
    announce("plan")
    planned = plan_task(req, progress=progress)
    plan_path = save_plan(planned.plan, out / f"{name}.plan.json")
    files = [plan_path]
    if not planned.plan.success:
        return PipelineResult(plan=planned, plan_path=plan_path, files=files)

    announce("export")
    try:
        exported = export_from_plan(plan_path, config.fmt, default_output(plan_path, config.fmt))
    except ValidationFailed as exc:
        return PipelineResult(plan=planned, plan_path=plan_path, export=None,
                              export_error=f"validation failed: {exc}", files=files)
    except FrankaIcemError as exc:
        return PipelineResult(plan=planned, plan_path=plan_path, export=None,
                              export_error=str(exc), files=files)
    files.extend(exported.files)
    files.append(exported.manifest)

    announce("replay")
    from franka_icem.replay import replay_file

    report, scene = replay_file(exported.files[0], plan=plan_path)
    if config.video:
        announce("video")
        from franka_icem.replay.video import VideoConfig, render_replay_video

        vcfg = VideoConfig(fps=config.video_fps, width=config.video_size[0],
                           height=config.video_size[1], speed=config.video_speed)
        files.append(Path(render_replay_video(report, scene, out / f"{name}.replay.mp4", vcfg)))
    if config.plots:
        announce("plots")
        from franka_icem.replay.plots import write_plots

        files.extend(Path(p) for p in write_plots(report, out / f"{name}_plots"))
    return PipelineResult(plan=planned, plan_path=plan_path, export=exported, replay=report,
                          files=files)

