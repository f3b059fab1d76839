"""The export manifest as a reader sees it: where it lies and the metadata it keeps for a file.

The ``csv`` format has no place for the trajectory's metadata (the IK's gripper events, the plan
hash); ``franka-icem export`` records it in ``NAME.manifest.json`` beside the file. Readers take it
from there, but only when the manifest lists the file with its current sha256, so that a
manifest of another export or of an edited file never lends its provenance to the file.

The manifest itself is written by :mod:`franka_icem.export.manifest`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from franka_icem.errors import FrankaIcemError, TrajectoryFormatError
from franka_icem.io_utils import load_json_input, sha256_file

__all__ = ["MANIFEST_FORMAT", "manifest_metadata", "manifest_path"]

MANIFEST_FORMAT = "franka-icem/export-manifest/1"


def manifest_path(out: str | Path) -> Path:
    """``NAME.manifest.json`` beside the exported file ``NAME`` (e.g. ``stack.csv.manifest.json``)."""
    out = Path(out)
    return out.with_name(out.name + ".manifest.json")


def manifest_metadata(path: str | Path) -> tuple[dict[str, Any], str | None]:
    """The trajectory metadata the export manifest beside ``path`` recorded for it.

    Returns:
        (metadata, note): the metadata (empty when there is no usable manifest) and a note for
        the reader's notes when a manifest exists but is not used (None otherwise).
    """
    path = Path(path)
    man = manifest_path(path)
    if not man.exists():
        return {}, None
    try:
        data = load_json_input(man, "manifest")
    except FrankaIcemError as exc:
        return {}, f"manifest beside the file not used: {exc}"
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        return {}, f"{man} is not a franka-icem export manifest; metadata not taken from it"
    files = data.get("files")
    entry = None
    if isinstance(files, list):
        entry = next((f for f in files if isinstance(f, dict) and f.get("path") == path.name), None)
    if entry is None:
        return {}, f"{man} does not list {path.name}; metadata not taken from it"
    try:
        digest = sha256_file(path)
    except OSError as exc:  # pragma: no cover - the file was just read
        raise TrajectoryFormatError(f"cannot read trajectory file {str(path)!r}: {exc}") from exc
    if entry.get("sha256") != digest:
        return {}, (f"{path.name} differs from the file {man.name} lists (sha256); metadata not "
                    "taken from the manifest")
    trajectory = data.get("trajectory")
    metadata = trajectory.get("metadata") if isinstance(trajectory, dict) else None
    if not isinstance(metadata, dict):
        return {}, f"{man} records no trajectory metadata"
    return metadata, None
