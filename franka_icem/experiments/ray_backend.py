"""Run experiment episodes as Ray tasks, on a local Ray instance or a cluster.

Ray is an optional dependency (``pip install 'franka-icem[cluster]'``); it is imported only when
this backend runs. Each episode is one task that asks for ``num_cpus = threads``; the rows come
back to the calling process, which writes them exactly as the local pool does, so a results file
may be started locally and resumed on a cluster (or the other way round).

On a cluster every node needs the same franka-icem installed (``git_commit`` and
``versions_json`` in each row show what ran where), and for ``pipeline`` mode the artifacts
directory must be on a file system the nodes share. A local instance started here runs the
checkout this process imports (its directory is put on the workers' ``PYTHONPATH``).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.experiments.episode import run_episode
from franka_icem.experiments.grid import EpisodeSpec

__all__ = ["import_ray", "run_on_ray"]

log = logging.getLogger(__name__)

_INSTALL_HINT = "pip install 'franka-icem[cluster]'"


def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        ConfigError: if Ray is not installed (the message says how to install it).
    """
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(f"--ray / --ray-address need Ray, which is not installed: {_INSTALL_HINT}") from exc
    return ray


def _local_runtime_env() -> dict[str, Any]:
    """Workers of a local instance import the same franka_icem as this process."""
    import franka_icem

    root = str(Path(franka_icem.__file__).resolve().parent.parent)
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
    return {"env_vars": {"PYTHONPATH": path}}


def run_on_ray(
    pending: Sequence[EpisodeSpec],
    threads: int,
    artifacts_dir: Path | None,
    emit: Callable[[dict[str, Any]], None],
    address: str | None = None,
    workers: int = 0,
) -> None:
    """Run ``pending`` as Ray tasks and pass each row to ``emit`` as it arrives.

    Args:
        pending: the episodes (planner ``threads`` already set).
        threads: CPUs each task asks for.
        artifacts_dir: output directory of pipeline episodes (shared by the nodes).
        emit: called in this process with each finished row.
        address: a cluster address (``auto``, ``ray://head:10001``), or None for a local
            instance. An already initialised Ray session is used as it is.
        workers: for a local instance started here, run at most this many episodes at once
            (it gets ``workers * threads`` CPUs; 0: all cores).

    Raises:
        ConfigError: if Ray is missing or cannot connect.
    """
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True,
                                  "logging_level": logging.WARNING}
        if address is None:
            kwargs["runtime_env"] = _local_runtime_env()
            if workers:
                kwargs["num_cpus"] = workers * threads
        try:
            ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = address or "a local instance"
            raise ConfigError(f"cannot start or reach Ray at {where!r}: {exc}") from exc
        started = True
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus and threads > cpus:
            raise ConfigError(f"each episode asks for {threads} CPUs but the Ray cluster has {cpus:g}")
        task = ray.remote(num_cpus=threads)(run_episode)
        refs = [task.remote(spec, str(artifacts_dir) if artifacts_dir else None) for spec in pending]
        clean = False
        try:
            while refs:
                done, refs = ray.wait(refs, num_returns=1)
                for ref in done:
                    emit(ray.get(ref))
            clean = True
        finally:
            if not clean:
                for ref in refs:
                    ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()
