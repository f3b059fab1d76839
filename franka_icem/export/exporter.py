"""export_trajectory: write a validated trajectory and its manifest, all or nothing.

Every file (trajectory, sidecar, manifest) is first written to a temporary file in the target
directory and flushed to disk; the temporaries are read back and compared with the trajectory
(so the file holds exactly what was validated, to the printed precision); their hashes go into
the manifest; only then are they renamed into place, the manifest last. If anything fails or is
interrupted, the temporaries are removed and files that already existed are restored, so no
half-written export is ever left behind.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.errors import OutputFileError, TrajectoryFormatError, ValidationFailed
from franka_icem.io_utils import check_output_file, sha256_file, temp_file_beside
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.trajectory_io import output_paths, read_timeline, render_trajectory, timeline_from_trajectory
from franka_icem.trajectory_io.libfranka_format import read_libfranka
from franka_icem.validation.report import ValidationReport

from .manifest import build_manifest, manifest_path

__all__ = ["ExportResult", "FileTransaction", "export_trajectory"]

logger = logging.getLogger(__name__)

ROUND_TRIP_TOLERANCE = 1e-11
"""Largest difference [rad, rad/s, rad/s^2] between a written file read back and the trajectory."""


@dataclass(frozen=True)
class ExportResult:
    """What an export wrote.

    Attributes:
        files: the trajectory files (for ``libfranka`` the CSV and its sidecar).
        manifest: the manifest beside them.
        report: the validation report the export was judged by.
        forced: True when the trajectory failed validation and was written with ``force``.
    """

    files: tuple[Path, ...]
    manifest: Path
    report: ValidationReport
    forced: bool

    @property
    def passed(self) -> bool:
        """Whether the exported trajectory passed validation."""
        return self.report.passed


class FileTransaction:
    """Write several files so that either all of them appear or none changes.

    Use :meth:`stage` for each file, then :meth:`commit`; leaving the ``with`` block without a
    commit (an exception, ``KeyboardInterrupt``) removes every temporary file.
    """

    def __init__(self) -> None:
        self._staged: dict[Path, Path] = {}  # final -> temporary

    def __enter__(self) -> FileTransaction:
        return self

    def __exit__(self, *exc: object) -> None:
        self.abort()

    def stage(self, path: Path, data: bytes) -> Path:
        """Write ``data`` to a temporary file beside ``path`` (flushed to disk); return it.

        The temporary gets the permissions the umask gives a new file, so the committed file is
        as readable as any other file the user writes.

        Raises:
            OutputFileError: when ``path`` cannot be written (a directory, read-only, a
                read-only directory) or the write fails.
        """
        check_output_file(path)
        try:
            fd, tmp = temp_file_beside(path)
            self._staged[path] = tmp
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            if isinstance(exc, OutputFileError):
                raise
            raise OutputFileError(f"cannot write output file {str(path)!r}: {exc.strerror or exc}") from exc
        return tmp

    @property
    def staged(self) -> dict[Path, Path]:
        """Final path -> temporary path of the staged files."""
        return dict(self._staged)

    def commit(self) -> None:
        """Rename every temporary into place (in staging order); on failure undo all renames."""
        backups: dict[Path, Path] = {}
        done: list[Path] = []
        try:
            for final, tmp in self._staged.items():
                if final.exists():
                    fd, bak_name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".bak",
                                                    dir=final.parent)
                    os.close(fd)
                    try:
                        os.replace(final, bak_name)
                    except BaseException:  # the old file stays; the reserved name goes
                        Path(bak_name).unlink(missing_ok=True)
                        raise
                    backups[final] = Path(bak_name)
                os.replace(tmp, final)
                done.append(final)
            _fsync_dirs({p.parent for p in self._staged})
        except BaseException:
            for final in done:
                final.unlink(missing_ok=True)
            for final, backup in backups.items():
                os.replace(backup, final)
            raise
        finally:
            for backup in backups.values():
                backup.unlink(missing_ok=True)
        self._staged.clear()

    def abort(self) -> None:
        """Remove the temporaries that were not committed."""
        for tmp in self._staged.values():
            tmp.unlink(missing_ok=True)
        self._staged.clear()


def _fsync_dirs(dirs: set[Path]) -> None:
    for d in dirs:
        try:
            fd = os.open(d, os.O_RDONLY)
        except OSError:  # pragma: no cover - platforms without directory fds
            continue
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _check_round_trip(traj: JointTrajectory, fmt: str, staged: dict[Path, Path], out: Path) -> float:
    """Read the staged files back and compare them with ``traj``; return the largest error."""
    tmp = staged[out]
    if fmt == "libfranka":
        side = staged[output_paths(out, fmt)[1]]
        back = read_libfranka(tmp, sidecar=side)
    else:
        back = read_timeline(tmp, fmt)
    want = timeline_from_trajectory(traj)
    problems = []
    if back.num_rows != want.num_rows or back.segment_rows() != want.segment_rows():
        problems.append(f"{back.num_rows} rows / segments {back.segment_rows()} read back, "
                        f"{want.num_rows} / {want.segment_rows()} written")
    if back.gripper_actions != want.gripper_actions:
        problems.append("gripper actions differ")
    err = 0.0
    if not problems:
        pairs = [(back.q, want.q)]
        if back.dq is not None and want.dq is not None:
            pairs.append((back.dq, want.dq))
        if back.ddq is not None and want.ddq is not None:
            pairs.append((back.ddq, want.ddq))
        for a, b in pairs:
            same_nan = np.isnan(a) == np.isnan(b)
            if not np.all(same_nan):
                problems.append("NaN in different places")
                break
            diff = np.abs(np.where(np.isnan(a), 0.0, a) - np.where(np.isnan(b), 0.0, b))
            err = max(err, float(np.max(diff)))
        if err > ROUND_TRIP_TOLERANCE:
            problems.append(f"values differ by up to {err:.3g}")
    if problems:
        raise TrajectoryFormatError(
            f"export of {out} does not read back as the trajectory that was validated: "
            + "; ".join(problems)
        )
    return err


def export_trajectory(
    traj: JointTrajectory,
    fmt: str,
    out: str | Path,
    report: ValidationReport,
    force: bool = False,
    source_plan: str | Path | None = None,
    *,
    source_trajectory: str | Path | None = None,
    plan_sha256: str | None = None,
    provenance: dict[str, Any] | None = None,
) -> ExportResult:
    """Write ``traj`` as ``fmt`` to ``out`` with a manifest, atomically.

    Args:
        traj: the trajectory ``report`` was computed on.
        fmt: ``csv``, ``libfranka``, ``ros2`` or ``json``.
        out: the trajectory file to write; the manifest goes to ``OUT.manifest.json``.
        report: its validation report.
        force: write even when ``report`` failed (the manifest says so).
        source_plan: the plan file the trajectory came from (hashed into the manifest).
        source_trajectory: the trajectory file it was read from, when re-exporting.
        plan_sha256: the plan's canonical hash.
        provenance: more settings for the manifest (IK, retiming).

    Returns:
        What was written.

    Raises:
        ValidationFailed: when ``report`` failed and ``force`` is False (nothing is written).
        TrajectoryFormatError: on an unknown format, or when the written bytes do not read back
            as ``traj`` (nothing is written).
        OutputFileError: when a target is a directory or read-only, or writing fails (nothing
            is written; files that existed are kept).
    """
    out = Path(out)
    if not report.passed and not force:
        raise ValidationFailed(
            f"trajectory fails validation ({', '.join(f'{k}: {n}' for k, n in report.counts().items())}); "
            "not exported (use force to write it anyway, marked as failed)",
            report,
        )
    files = render_trajectory(traj, out, fmt)
    man_path = manifest_path(out)
    for path in (*files, man_path):  # refuse an unwritable target before writing anything
        check_output_file(path)
    with FileTransaction() as tx:
        for path, data in files.items():
            tx.stage(path, data)
        staged = tx.staged
        err = _check_round_trip(traj, fmt, staged, out)
        digests = {tmp: sha256_file(tmp) for tmp in staged.values()}
        manifest = build_manifest(
            traj, fmt, digests, {tmp: final for final, tmp in staged.items()}, report,
            forced=not report.passed,
            source_plan=None if source_plan is None else Path(source_plan),
            source_trajectory=None if source_trajectory is None else Path(source_trajectory),
            plan_sha256=plan_sha256,
            extra={**(provenance or {}), "round_trip_max_error": err},
        )
        tx.stage(man_path, (json.dumps(manifest, indent=1) + "\n").encode())
        tx.commit()
    if not report.passed:
        logger.warning("exported %s although it FAILED validation (forced)", out)
    return ExportResult(files=tuple(files), manifest=man_path, report=report, forced=not report.passed)
