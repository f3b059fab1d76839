"""Export of validated trajectories (csv, libfranka, ros2, json) with a manifest."""

from __future__ import annotations

from franka_icem.export.exporter import ExportResult, FileTransaction, export_trajectory
from franka_icem.export.manifest import (
    MANIFEST_FORMAT,
    build_manifest,
    load_manifest,
    manifest_path,
    verify_manifest,
)

__all__ = [
    "MANIFEST_FORMAT",
    "ExportResult",
    "FileTransaction",
    "build_manifest",
    "export_trajectory",
    "load_manifest",
    "manifest_path",
    "verify_manifest",
]
