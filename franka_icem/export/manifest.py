"""The export manifest: what was exported, from what, under which limits, and the verdict."""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any

from franka_icem.errors import TrajectoryFormatError
from franka_icem.io_utils import atomic_write_text, load_json_input, sha256_file
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.limits import FR3_LIMITS
from franka_icem.timing.retime import timing_summary
from franka_icem.trajectory_io import timeline_from_trajectory
from franka_icem.trajectory_io._plain import plain
from franka_icem.trajectory_io.manifest_metadata import MANIFEST_FORMAT, manifest_path
from franka_icem.validation.report import ValidationReport
from franka_icem.versions import software_versions

__all__ = ["MANIFEST_FORMAT", "build_manifest", "load_manifest", "manifest_path", "record_in_manifest",
           "robot_model_info", "verify_manifest"]


def robot_model_info() -> dict[str, Any]:
    """Path and sha256 of the URDF the validator used, or why there is none."""
    try:
        from franka_icem.robot import fr3_urdf_path
    except ImportError as exc:
        return {"urdf": None, "error": f"robot model unavailable: {exc}"}
    try:
        urdf = Path(fr3_urdf_path())
    except Exception as exc:
        return {"urdf": None, "error": f"robot model unavailable: {exc}"}
    return {"urdf": str(urdf), "urdf_sha256": sha256_file(urdf) if urdf.is_file() else None}


def build_manifest(
    traj: JointTrajectory,
    fmt: str,
    files: dict[Path, str],
    final_paths: dict[Path, Path],
    report: ValidationReport,
    forced: bool,
    source_plan: Path | None = None,
    source_trajectory: Path | None = None,
    plan_sha256: str | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The manifest as a JSON-ready dictionary.

    Args:
        traj: the exported trajectory.
        fmt: export format.
        files: sha256 of each written file, keyed by its temporary path.
        final_paths: final path of each temporary file.
        report: the validation report of ``traj``.
        forced: whether ``--force`` wrote a trajectory that failed validation.
        source_plan: the plan file the trajectory was made from.
        source_trajectory: the trajectory file that was re-exported.
        plan_sha256: canonical hash of the plan (:meth:`CartesianPlan.sha256`).
        extra: further provenance (IK / retiming settings).
    """
    tl = timeline_from_trajectory(traj)
    out_dir = next(iter(final_paths.values())).parent
    return {
        "format": MANIFEST_FORMAT,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "status": "validated" if report.passed else "FAILED_VALIDATION_FORCED",
        "validation_passed": report.passed,
        "forced": forced,
        "export_format": fmt,
        "files": [
            {"path": str(final_paths[tmp].relative_to(out_dir)), "sha256": digest,
             "bytes": tmp.stat().st_size}
            for tmp, digest in files.items()
        ],
        "trajectory": {
            "num_segments": len(traj.segments),
            "num_rows": tl.num_rows,
            "duration": float(tl.t[-1] - tl.t[0]),
            "sample_period": 0.001,
            "initial_gripper_width": traj.initial_gripper_width,
            "gripper_actions": [a.to_dict() for a in traj.gripper_actions],
            "start_q": traj.start_q.tolist(),
            "metadata": plain(traj.metadata),
        },
        "timing": timing_summary(traj.metadata),
        "source_plan": None if source_plan is None else {
            "path": str(source_plan),
            "file_sha256": sha256_file(source_plan),
            "plan_sha256": plan_sha256,
        },
        "source_trajectory": None if source_trajectory is None else {
            "path": str(source_trajectory), "file_sha256": sha256_file(source_trajectory),
        },
        "robot_model": robot_model_info(),
        "limits": {
            "raw": FR3_LIMITS.to_dict(),
            "used": report.config.get("limits_used"),
        },
        "margins": {k: report.config.get(k) for k in ("margin", "position_padding", "torque_margin",
                                                      "cartesian_margin")},
        "validation_config": {k: v for k, v in report.config.items() if k != "limits_used"},
        "validation": report.summary_dict(),
        "software": software_versions(),
        "provenance": plain(extra or {}),
    }


def load_manifest(path: str | Path) -> dict[str, Any]:
    """Read a manifest.

    Raises:
        TrajectoryFormatError: when it is missing or not a manifest.
    """
    path = Path(path)
    data = load_json_input(path, "manifest")
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise TrajectoryFormatError(f"{path}: not a franka-icem export manifest")
    return data


def verify_manifest(path: str | Path) -> list[str]:
    """Check every file listed in a manifest against its sha256.

    Returns:
        Problems found (empty when every file is present and matches).
    """
    path = Path(path)
    data = load_manifest(path)
    problems = []
    for entry in data["files"]:
        f = path.parent / entry["path"]
        if not f.is_file():
            problems.append(f"{f}: missing")
        elif sha256_file(f) != entry["sha256"]:
            problems.append(f"{f}: sha256 differs from the manifest")
    return problems


def record_in_manifest(trajectory_path: str | Path, key: str, value: dict[str, Any]) -> Path | None:
    """Add a later finding (e.g. the robustness score) to the manifest of an exported file.

    The manifest is rewritten atomically with ``value`` under ``key`` (replacing an earlier one)
    and a ``recorded`` time; the exported files themselves are untouched.

    Returns:
        The manifest's path, or None when the file has no manifest or the manifest does not list
        this file with its current sha256 (a finding about other bytes is not recorded).

    Raises:
        TrajectoryFormatError: when the manifest exists but is not a manifest.
    """
    trajectory_path = Path(trajectory_path)
    path = manifest_path(trajectory_path)
    if not path.is_file():
        return None
    data = load_manifest(path)
    digest = sha256_file(trajectory_path)
    listed = {entry.get("path"): entry.get("sha256") for entry in data.get("files", [])}
    if listed.get(trajectory_path.name) != digest:
        return None
    data[key] = {**plain(value), "recorded": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")}
    atomic_write_text(path, json.dumps(data, indent=1) + "\n", "export manifest")
    return path
