"""The whole product in one call: plan in the twin -> export (IK, retiming, validation) -> replay
on the 7-DoF FR3 in the same scene -> optionally, the robustness score over perturbed tables.

This is the library function behind ``franka-icem pipeline``; each stage is the same function
its own command calls, so a pipeline run and the stage-by-stage commands give the same files.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from franka_icem.cartesian_plan import save_plan
from franka_icem.errors import ConfigError, FrankaIcemError, ValidationFailed
from franka_icem.plan_task import PlanResult, TaskPlanConfig, plan_task
from franka_icem.planners import MPCProgress

if TYPE_CHECKING:
    from franka_icem.export.exporter import ExportResult
    from franka_icem.replay.report import ReplayReport
    from franka_icem.robustness import RobustnessReport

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
        attempts: plans to try for the same episode (planner seeds ``seed``, ``seed + 1``, ...)
            until one succeeds in the twin, validates and succeeds on the FR3 replay; the
            replay is the filter that tells a plan which only works in the twin. Attempt k > 1
            writes its files with the suffix ``_try<k>``.
        robustness: trials of the robustness score of a trajectory that passed the FR3 replay
            (:func:`franka_icem.robustness.score_robustness`; 0: not scored). The score is
            written into the export manifest.
        min_robustness: with ``robustness``, an attempt whose score is below this fails (and the
            next attempt plans again); None: the score is only reported.
        robustness_seed: seed of the robustness draws.
        robustness_workers: worker processes of the robustness trials (0: one per core).
    """

    out_dir: Path
    fmt: str = "csv"
    video: bool = True
    plots: bool = True
    video_speed: float = 2.0
    video_fps: int = 15
    video_size: tuple[int, int] = (480, 368)
    attempts: int = 1
    robustness: int = 0
    min_robustness: float | None = None
    robustness_seed: int = 0
    robustness_workers: int = 0

    def __post_init__(self) -> None:
        if self.attempts < 1:
            raise ConfigError(f"attempts must be >= 1, got {self.attempts}")
        if self.robustness < 0:
            raise ConfigError(f"robustness must be a number of trials >= 0, got {self.robustness}")
        if self.min_robustness is not None:
            if not 0.0 <= self.min_robustness <= 1.0:
                raise ConfigError(f"min_robustness must be a success rate in [0, 1], got "
                                  f"{self.min_robustness!r}")
            if self.robustness == 0:
                raise ConfigError("min_robustness needs robustness trials (robustness >= 1)")


@dataclass(frozen=True)
class PipelineResult:
    """Outcome of every stage that ran (later stages are None when an earlier one failed).

    Attributes:
        plan: the planning result.
        plan_path: where the plan was written.
        export: the export result (None if planning failed or export raised).
        export_error: the reason the export stopped, if it did.
        replay: the FR3 replay report (None if there was nothing to replay).
        robustness: the robustness score (None unless asked for and the replay passed).
        min_robustness: the score an attempt had to reach, if any.
        files: every file written (by every attempt).
        attempt: which attempt this is (1-based).
        earlier: one line per earlier attempt that failed, saying where and why.
    """

    plan: PlanResult
    plan_path: Path
    export: ExportResult | None = None
    export_error: str | None = None
    replay: ReplayReport | None = None
    robustness: RobustnessReport | None = None
    min_robustness: float | None = None
    files: list[Path] = field(default_factory=list)
    attempt: int = 1
    earlier: tuple[str, ...] = ()

    @property
    def failed_stage(self) -> str | None:
        """Where this attempt stopped (``planning``, ``validation``, ``the FR3 replay``,
        ``robustness``), or None."""
        if not self.twin_success:
            return "planning"
        if not self.validated:
            return "validation"
        if not self.fr3_success:
            return "the FR3 replay"
        if not self.robust_enough:
            return "robustness"
        return None

    @property
    def robust_enough(self) -> bool:
        """The robustness score reached ``min_robustness`` (True when there is no such bound)."""
        if self.min_robustness is None:
            return True
        return self.robustness is not None and self.robustness.rate >= self.min_robustness

    def outcome(self) -> str:
        """One line: what happened to this attempt."""
        seed = self.plan.plan.metadata.get("planner_seed")
        stage = self.failed_stage
        if stage is None:
            return f"attempt {self.attempt} (planner seed {seed}): succeeded on the FR3 replay"
        if stage == "robustness" and self.robustness is not None:
            why = (f"score {self.robustness.successes}/{self.robustness.trials} below "
                   f"{self.min_robustness:.0%}")
        else:
            why = (self.export_error if stage == "validation" and self.export_error else
                   "; ".join(self.replay.reasons[:1]) if stage == "the FR3 replay" and self.replay else
                   f"no success in {self.plan.plan.num_steps} steps")
        return f"attempt {self.attempt} (planner seed {seed}): failed at {stage}: {why}"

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
        return self.failed_stage is None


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
        The result of every stage that ran, of the first attempt that passed or else of the
        last one. Planning that does not succeed stops an attempt (nothing to export); a
        trajectory that fails validation is not replayed.
    """

    def announce(name: str) -> None:
        log.info("pipeline stage: %s", name)
        if stage is not None:
            stage(name)

    req = request.resolved()
    base = req.planner_seed if req.planner_seed is not None else req.seed
    earlier: list[str] = []
    files: list[Path] = []
    result: PipelineResult | None = None
    scene: Any = None
    name = ""
    for k in range(config.attempts):
        if k:
            announce(f"attempt {k + 1}")
        attempt_req = dataclasses.replace(req, planner_seed=base + k)
        name = f"{req.task}_seed{req.seed}" + (f"_try{k + 1}" if k else "")
        result, scene = _attempt(attempt_req, config, name, progress, announce)
        files.extend(result.files)
        result = dataclasses.replace(result, files=list(files), attempt=k + 1, earlier=tuple(earlier))
        if result.passed:
            break
        earlier.append(result.outcome())
        log.info("pipeline: %s", earlier[-1])
    assert result is not None
    if result.replay is not None and scene is not None:
        files.extend(_artefacts(result, scene, config, name, announce))
        result = dataclasses.replace(result, files=list(files))
    return result


def _attempt(
    req: TaskPlanConfig,
    config: PipelineConfig,
    name: str,
    progress: Callable[[MPCProgress], None] | None,
    announce: Callable[[str], None],
) -> tuple[PipelineResult, Any]:
    """One plan -> export -> replay attempt, files named ``name``; and the replay scene."""
    from franka_icem.export.pipeline import default_output, export_from_plan

    out = Path(config.out_dir)
    announce("plan")
    planned = plan_task(req, progress=progress)
    plan_path = save_plan(planned.plan, out / f"{name}.plan.json")
    files = [plan_path]
    if not planned.plan.success:
        return PipelineResult(plan=planned, plan_path=plan_path, files=files), None

    announce("export")
    try:
        exported = export_from_plan(plan_path, config.fmt, default_output(plan_path, config.fmt))
    except ValidationFailed as exc:
        return PipelineResult(plan=planned, plan_path=plan_path, export=None,
                              export_error=f"validation failed: {exc}", files=files), None
    except FrankaIcemError as exc:
        return PipelineResult(plan=planned, plan_path=plan_path, export=None,
                              export_error=str(exc), files=files), None
    files.extend(exported.files)
    files.append(exported.manifest)

    announce("replay")
    from franka_icem.replay import replay_file

    report, scene = replay_file(exported.files[0], plan=plan_path)
    result = PipelineResult(plan=planned, plan_path=plan_path, export=exported, replay=report,
                            min_robustness=config.min_robustness, files=files)
    if config.robustness and report.passed:
        announce("robustness")
        result = dataclasses.replace(result, robustness=_robustness(exported.files[0], plan_path, config))
    return result, scene


def _robustness(trajectory: Path, plan_path: Path, config: PipelineConfig) -> RobustnessReport:
    """The robustness score of the exported file, recorded in its manifest."""
    from franka_icem.export.manifest import record_in_manifest
    from franka_icem.robustness import score_file

    report = score_file(trajectory, plan=plan_path, trials=config.robustness, seed=config.robustness_seed,
                        workers=config.robustness_workers)
    record_in_manifest(trajectory, "robustness", report.summary())
    log.info("pipeline: robustness %d/%d", report.successes, report.trials)
    return report


def _artefacts(result: PipelineResult, scene: Any, config: PipelineConfig, name: str,
               announce: Callable[[str], None]) -> list[Path]:
    """The replay video and plots of the attempt the pipeline returns."""
    assert result.replay is not None
    out = Path(config.out_dir)
    files: list[Path] = []
    if config.video:
        announce("video")
        from franka_icem.replay.video import VideoConfig, render_replay_video

        vcfg = VideoConfig(fps=config.video_fps, width=config.video_size[0],
                           height=config.video_size[1], speed=config.video_speed)
        files.append(Path(render_replay_video(result.replay, scene, out / f"{name}.replay.mp4", vcfg)))
    if config.plots:
        announce("plots")
        from franka_icem.replay.plots import write_plots

        files.extend(Path(p) for p in write_plots(result.replay, out / f"{name}_plots"))
    return files
