"""Transfer libraries: what a solved upstream run hands to iCEM+TL downstream.

A library holds, for every control step of one upstream episode, the final elite set (best
first), their returns and the sampling distribution (mean, std). It is stored as ``.npz`` with a
JSON header, by default under ``trajectories/transfer/<task>.npz``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, TrajectoryFormatError
from franka_icem.io_utils import atomic_write_bytes
from franka_icem.paths import project_root, trajectories_dir

__all__ = [
    "TRANSFER_FORMAT",
    "TransferLibrary",
    "TransferRecorder",
    "fit_horizon",
    "load_transfer_library",
    "resolve_transfer_library",
    "save_transfer_library",
    "workspace_hash",
]

TRANSFER_FORMAT = "franka-icem/transfer-library/1"

Array = NDArray[np.float64]


def workspace_hash(signature: dict[str, Any]) -> str:
    """Short hash of a workspace signature (action scale, control period, bounds, table).

    Two scenes whose signatures hash alike share the action semantics, so action sequences
    transfer between them.
    """
    text = json.dumps(signature, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def fit_horizon(x: Array, horizon: int) -> Array:
    """Cut or extend (repeating the last step) the time axis -2 of ``x`` to ``horizon``."""
    h = x.shape[-2]
    if h == horizon:
        return x
    if h > horizon:
        return x[..., :horizon, :]
    pad = np.repeat(x[..., -1:, :], horizon - h, axis=-2)
    return np.concatenate([x, pad], axis=-2)


@dataclass(frozen=True)
class TransferLibrary:
    """Per-step elites and sampling distributions of one upstream episode.

    Attributes:
        task: upstream task name.
        workspace: the upstream scene's workspace signature (see :func:`workspace_hash`).
        elites: (T, K, h, d) final elite sequences of each step, best first.
        elite_returns: (T, K) their returns under the upstream reward.
        mean: (T, h, d) sampling mean after the last iteration of each step.
        std: (T, h, d) sampling std after the last iteration of each step.
        success: whether the upstream episode succeeded.
        metadata: seed, planner config, versions.
    """

    task: str
    workspace: dict[str, Any]
    elites: Array
    elite_returns: Array
    mean: Array
    std: Array
    success: bool
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        e = np.asarray(self.elites, dtype=np.float64)
        if e.ndim != 4 or e.shape[0] < 1:
            raise TrajectoryFormatError(f"elites must have shape (T, K, h, d), got {e.shape}")
        t, k, h, d = e.shape
        shapes = {"elite_returns": (t, k), "mean": (t, h, d), "std": (t, h, d)}
        for name, shape in shapes.items():
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != shape:
                raise TrajectoryFormatError(f"{name} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "elites", e)

    @property
    def num_steps(self) -> int:
        """T, the upstream episode length actually run."""
        return int(self.elites.shape[0])

    @property
    def workspace_id(self) -> str:
        """:func:`workspace_hash` of :attr:`workspace`."""
        return workspace_hash(self.workspace)

    def step_index(self, t: int, alignment: str, downstream_length: int | None = None) -> int | None:
        """Which upstream step serves downstream step ``t`` (None: no transfer at ``t``)."""
        last = self.num_steps - 1
        if alignment == "clamp":
            return min(t, last)
        if alignment == "stop":
            return t if t <= last else None
        if alignment == "phase":
            if not downstream_length:
                raise ConfigError("transfer alignment 'phase' needs the downstream episode length")
            return min(last, round(t * self.num_steps / downstream_length))
        raise ConfigError(f"unknown transfer alignment {alignment!r}; valid: clamp, stop, phase")


class TransferRecorder:
    """Collects a planner's per-step elites and distributions during an MPC run."""

    def __init__(self) -> None:
        self._elites: list[Array] = []
        self._returns: list[Array] = []
        self._mean: list[Array] = []
        self._std: list[Array] = []

    def record(self, elites: Array, returns: Array, mean: Array, std: Array) -> None:
        """Append one control step (elites best first)."""
        order = np.argsort(-returns, kind="stable")
        self._elites.append(np.asarray(elites)[order].copy())
        self._returns.append(np.asarray(returns)[order].copy())
        self._mean.append(np.asarray(mean).copy())
        self._std.append(np.asarray(std).copy())

    def __len__(self) -> int:
        return len(self._elites)

    def library(
        self, task: str, workspace: dict[str, Any], success: bool, metadata: dict[str, Any]
    ) -> TransferLibrary:
        """The recorded steps as a :class:`TransferLibrary`."""
        if not self._elites:
            raise ConfigError("no planner steps were recorded; nothing to build a library from")
        k = min(e.shape[0] for e in self._elites)
        return TransferLibrary(
            task=task,
            workspace=workspace,
            elites=np.stack([e[:k] for e in self._elites]),
            elite_returns=np.stack([r[:k] for r in self._returns]),
            mean=np.stack(self._mean),
            std=np.stack(self._std),
            success=success,
            metadata=metadata,
        )


def save_transfer_library(lib: TransferLibrary, path: str | Path) -> Path:
    """Write ``lib`` as ``.npz`` atomically."""
    header = {
        "format": TRANSFER_FORMAT,
        "task": lib.task,
        "workspace": lib.workspace,
        "success": lib.success,
        "metadata": lib.metadata,
    }
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        header=np.array(json.dumps(header, default=float)),
        elites=lib.elites.astype(np.float32),
        elite_returns=lib.elite_returns,
        mean=lib.mean.astype(np.float32),
        std=lib.std.astype(np.float32),
    )
    return atomic_write_bytes(path, buf.getvalue())


def load_transfer_library(path: str | Path) -> TransferLibrary:
    """Read a library written by :func:`save_transfer_library`.

    Raises:
        TrajectoryFormatError: if the file is missing or not a transfer library.
    """
    path = Path(path)
    if not path.is_file():
        raise TrajectoryFormatError(f"transfer library {str(path)!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            arrays = {k: np.asarray(data[k], dtype=np.float64) for k in
                      ("elites", "elite_returns", "mean", "std")}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, RecursionError) as exc:
        raise TrajectoryFormatError(f"{str(path)!r} is not a transfer library: {exc}") from exc
    if not isinstance(header, dict):
        raise TrajectoryFormatError(f"{str(path)!r} is not a transfer library: its header is not a mapping")
    if header.get("format") != TRANSFER_FORMAT:
        raise TrajectoryFormatError(
            f"{str(path)!r} has format {header.get('format')!r}, expected {TRANSFER_FORMAT!r}"
        )
    return TransferLibrary(
        task=header["task"],
        workspace=header["workspace"],
        success=bool(header["success"]),
        metadata=header.get("metadata", {}),
        **arrays,
    )


def library_search_path() -> list[Path]:
    """Directories searched for a library given by task name, in order."""
    return [trajectories_dir() / "transfer", project_root() / "trajectories" / "transfer"]


def _is_path(name_or_path: str | Path) -> bool:
    """Whether a ``--transfer-from`` value is clearly a path: a ``Path``, a name ending in
    ``.npz``, or one that contains a directory separator."""
    if isinstance(name_or_path, Path):
        return True
    seps = {os.sep, os.altsep or os.sep, "/"}
    return name_or_path.lower().endswith(".npz") or any(sep in name_or_path for sep in seps)


def resolve_transfer_library(name_or_path: str | Path) -> Path:
    """Turn a library name (``pick_and_place``) or a path into an existing library file.

    A value that ends in ``.npz`` or contains a separator is a path; anything else is the name
    of a library in :func:`library_search_path` (the shipped ones), even when a file or folder
    of that name is in the working directory (e.g. the output folder of an earlier
    ``pipeline --task push -o push``).

    Raises:
        ConfigError: if no such library exists, saying whether it was read as a path or a name
            (for a name: where it looked and which libraries it found).
    """
    if _is_path(name_or_path):
        candidate = Path(name_or_path)
        if candidate.is_file():
            return candidate
        problem = "is a directory" if candidate.is_dir() else "does not exist"
        raise ConfigError(
            f"transfer library file {str(candidate)!r} {problem} (read as a path because it "
            "ends in .npz or contains a separator; give a library name such as 'push' for a "
            "shipped one)"
        )
    found: list[str] = []
    for directory in library_search_path():
        path = directory / f"{name_or_path}.npz"
        if path.is_file():
            return path
        if directory.is_dir():
            found.extend(p.stem for p in sorted(directory.glob("*.npz")))
    where = ", ".join(str(d) for d in library_search_path())
    have = ", ".join(sorted(set(found))) or "none"
    raise ConfigError(
        f"no transfer library for {str(name_or_path)!r} (read as a library name; looked for "
        f"{name_or_path}.npz in {where}); available: {have}. Build one with `franka-icem "
        "transfer build --task TASK`, or give a file path ending in .npz."
    )
