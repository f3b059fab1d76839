"""Run one episode of an experiment and turn its outcome into a results row.

:func:`run_episode` is what every backend executes (in a pool worker, a Ray task or the calling
process). It never raises for a failing episode: an exception inside planning, export or replay
becomes a row with ``status = "error"`` and the message, so one bad episode cannot stop a grid.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import logging
import platform
import subprocess
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.experiments.grid import EpisodeSpec
from franka_icem.versions import software_versions

__all__ = ["episode_output_dir", "episode_row", "replay_fields", "run_episode"]

log = logging.getLogger(__name__)


def episode_output_dir(artifacts_dir: Path, spec: EpisodeSpec) -> Path:
    """``<artifacts_dir>/<task>_seed<S>_<episode_id>``: where a pipeline episode writes its files."""
    return Path(artifacts_dir) / f"{spec.task}_seed{spec.seed}_{spec.episode_id}"


@functools.lru_cache(maxsize=1)
def _git_commit() -> str:
    """The commit of the franka-icem checkout this process imports, or '' (not a git checkout)."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return ""
    commit = out.stdout.strip() if out.returncode == 0 else ""
    if commit:
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=False)
        if dirty.returncode == 0 and dirty.stdout.strip():
            commit += "+dirty"
    return commit


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def episode_row(spec: EpisodeSpec) -> dict[str, Any]:
    """The identity, configuration and provenance columns of an episode's row (no outcome)."""
    cfg = spec.config
    return {
        "episode_id": spec.episode_id,
        "cell_id": spec.cell_id,
        "experiment": spec.experiment,
        "label": spec.label,
        "mode": spec.mode,
        "task": spec.task,
        "planner": spec.planner,
        "reward": spec.reward,
        "transfer_from": spec.transfer_from or "",
        "seed": spec.seed,
        "samples": cfg.samples,
        "elites": cfg.elites,
        "iterations": cfg.iterations,
        "horizon": cfg.horizon,
        "max_steps": spec.max_steps,
        "settle_steps": spec.settle_steps,
        "threads": cfg.threads,
        "twin": spec.twin or "",
        "config_json": json.dumps(spec.to_dict(), sort_keys=True, separators=(",", ":")),
        "host": platform.node(),
        "git_commit": _git_commit(),
        "versions_json": json.dumps(software_versions(), sort_keys=True, separators=(",", ":")),
    }


def _plan_fields(plan: Any, first_success: int | None) -> dict[str, Any]:
    meta = plan.metadata
    errors = [float(e) for e in meta["final_object_error"]]
    return {
        "success": bool(plan.success),
        "steps": int(meta["steps"]),
        "first_success_step": first_success if first_success is not None else "",
        "final_error_max_m": max(errors),
        "final_errors_m": json.dumps(errors),
        "planning_time_s": float(meta["planning_time_s"]),
        "physics_steps": int(meta["physics_steps"]),
        "rollouts": int(meta["rollouts"]),
    }


def _fetch_fields(result: Any) -> dict[str, Any]:
    """The outcome columns of a :class:`~franka_icem.fetch.FetchPlanResult` (gym's success after
    the last step; ``first_success_step`` the first step the test held)."""
    return {
        "success": bool(result.success),
        "steps": int(result.actions.shape[0]),
        "first_success_step": result.first_success_step if result.first_success_step is not None else "",
        "final_error_max_m": float(result.final_distance),
        "final_errors_m": json.dumps([float(result.final_distance)]),
        "planning_time_s": float(result.planning_time),
        "physics_steps": int(result.physics_steps),
        "rollouts": int(result.rollouts),
    }


def _pipeline_fields(result: Any) -> dict[str, Any]:
    """The FR3 columns of a PipelineResult (empty where a stage did not run)."""
    out: dict[str, Any] = {
        "validated": result.validated if result.twin_success else "",
        "export_error": result.export_error or "",
        "fr3_success": "",  # set from the replay, when there is one
    }
    if result.export is not None:
        out["validation_violations"] = len(result.export.report.violations)
    if result.replay is not None:
        out.update(replay_fields(result.replay))
    return out


def replay_fields(replay: Any) -> dict[str, Any]:
    """The FR3 replay columns of a results row, from a :class:`~franka_icem.replay.ReplayReport`."""
    errors = [float(e) for e in replay.object_errors]
    out: dict[str, Any] = {
        "fr3_success": bool(replay.passed),
        "fr3_reasons": "; ".join(replay.reasons),
        "fr3_task_success": bool(replay.success),
        "fr3_object_error_max_m": max(errors) if errors else "",
        "fr3_object_errors_m": json.dumps(errors),
        "tcp_tracking_max_m": float(replay.tcp_tracking_max),
        "tcp_tracking_rms_m": float(replay.tcp_tracking_rms),
        "unplanned_contacts": int(replay.num_unplanned_contacts),
        "fr3_duration_s": float(replay.duration),
    }
    rec = replay.recording
    if rec is not None and rec.num_rows:
        out["tcp_tracking_median_m"] = float(np.median(np.linalg.norm(rec.tcp - rec.tcp_ref, axis=1)))
    return out


def run_episode(spec: EpisodeSpec, artifacts_dir: str | Path | None = None) -> dict[str, Any]:
    """Run one episode and return its results row (see :mod:`franka_icem.experiments.results`).

    Args:
        spec: the episode, with the planner's ``threads`` already set.
        artifacts_dir: where ``pipeline`` episodes write their plan, trajectory, manifest and
            replay files (a subdirectory per episode, :func:`episode_output_dir`). Plan mode
            writes nothing.

    Returns:
        The row: ``status`` is ``"ok"``, or ``"error"`` with ``error`` set when the episode raised.
    """
    from franka_icem.planners import MPCProgress

    row = episode_row(spec)
    row["started_at"] = _now()
    first_success: list[int] = []

    def on_progress(p: MPCProgress) -> None:
        if p.success and not first_success:
            first_success.append(p.step)

    t0 = time.perf_counter()
    try:
        if spec.mode == "pipeline":
            from franka_icem.pipeline import PipelineConfig, run_pipeline

            if artifacts_dir is None:
                raise ValueError("pipeline episodes need an artifacts directory")
            out = episode_output_dir(Path(artifacts_dir), spec)
            result = run_pipeline(spec.request(), PipelineConfig(out_dir=out, video=False, plots=False),
                                  progress=on_progress)
            row.update(_plan_fields(result.plan.plan, first_success[0] if first_success else None))
            row.update(_pipeline_fields(result))
            row["artifacts"] = str(out)
        elif spec.is_fetch:
            from franka_icem.fetch import plan_fetch

            fetched = plan_fetch(spec.fetch_request(), progress=on_progress)
            row.update(_fetch_fields(fetched))
        else:
            from franka_icem.plan_task import plan_task

            planned = plan_task(spec.request(), progress=on_progress)
            row.update(_plan_fields(planned.plan, first_success[0] if first_success else None))
        row["status"] = "ok"
    except Exception as exc:  # an episode that raises is a row, not the end of the grid
        log.warning("episode %s (%s seed %d) raised: %s", spec.episode_id, spec.task, spec.seed, exc)
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}{where}"
    row["wall_time_s"] = time.perf_counter() - t0
    row["finished_at"] = _now()
    return row
