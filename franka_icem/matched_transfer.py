"""A matched transfer source: the upstream library recorded on the downstream episode's own scene.

The shipped libraries (``trajectories/transfer/<task>.npz``) come from one upstream episode with
its own block positions, and the actions are relative TCP moves, so their elites push the hand
toward where *that* episode's block was. A matched source (``transfer_from =
"matched:pick_and_place"``) instead solves the upstream task on the downstream episode itself:

- the upstream twin is the downstream twin with only object 0 and the upstream task
  (:func:`upstream_twin`): same physics, table, hand, workspace, shelf, so the same action
  semantics by construction;
- the upstream episode starts object 0 where the downstream's object 0 starts, with the
  downstream's goal 0 and gripper start (:func:`upstream_episode`), set with
  ``TwinEnv.reset_to``;
- the library is cached per episode under :func:`matched_cache_dir`, named
  ``<downstream>_seed<k>_<upstream>_<key>.npz``, the key a hash of everything it depends on
  (:func:`matched_key`), written atomically and reused when present (:func:`matched_library`).

The planning itself is passed in (``build``): :mod:`franka_icem.plan_task` plans the upstream
episode with the upstream task's default planner and reward. docs/planners.md ("Matched transfer
source") says what the paper states, what it leaves open and what we chose.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError, TrajectoryFormatError
from franka_icem.paths import trajectories_dir
from franka_icem.planners.transfer import (
    TransferLibrary,
    load_transfer_library,
    save_transfer_library,
)
from franka_icem.tasks import Episode, get_task
from franka_icem.twin.config import GoalConfig, TwinConfig, check_twin
from franka_icem.versions import software_versions

__all__ = [
    "MATCHED_PREFIX",
    "MATCHED_RECIPE",
    "MATCHED_UPSTREAMS",
    "MatchedLibrary",
    "MatchedSource",
    "is_matched",
    "matched_cache_dir",
    "matched_identity",
    "matched_key",
    "matched_library",
    "parse_matched",
    "upstream_episode",
    "upstream_twin",
]

log = logging.getLogger(__name__)

MATCHED_PREFIX = "matched:"
"""``transfer_from`` values that start with this name a matched source, e.g.
``matched:pick_and_place``."""

MATCHED_UPSTREAMS: dict[str, tuple[str, ...]] = {
    "stack": ("pick_and_place",),
    "stack3": ("pick_and_place",),
    "shelf1": ("pick_and_place",),
    "shelf2": ("pick_and_place", "shelf1"),
}
"""Downstream task -> the one-object upstream tasks a matched source can be built from."""

MATCHED_RECIPE = 1
"""Version of the derivation (:func:`upstream_twin`, :func:`upstream_episode`); part of every
cache key, raised whenever the derivation changes so old cached libraries are not reused."""


@dataclass(frozen=True)
class MatchedSource:
    """A parsed ``matched:<upstream>`` value for one downstream task.

    Attributes:
        downstream: the downstream task name.
        upstream: the upstream task name (one object).
    """

    downstream: str
    upstream: str

    @property
    def spelling(self) -> str:
        """The ``transfer_from`` value, ``matched:<upstream>``."""
        return f"{MATCHED_PREFIX}{self.upstream}"


def is_matched(value: str | Path | None) -> bool:
    """Whether a ``transfer_from`` value names a matched source (a string ``matched:...``)."""
    return isinstance(value, str) and value.startswith(MATCHED_PREFIX)


def _valid_spellings() -> str:
    return "; ".join(f"{task}: " + ", ".join(MATCHED_PREFIX + u for u in ups)
                     for task, ups in MATCHED_UPSTREAMS.items())


def parse_matched(value: str, downstream: str) -> MatchedSource:
    """Parse ``matched:<upstream>`` for the downstream task ``downstream``.

    Raises:
        ConfigError: naming the value and listing the valid spellings, for a downstream task
            without matched sources or an upstream that is not one of its sources.
    """
    if not is_matched(value):
        raise ConfigError(f"transfer_from {value!r} is not a matched source; valid: "
                          f"{_valid_spellings()}")
    upstream = value[len(MATCHED_PREFIX):]
    valid = MATCHED_UPSTREAMS.get(downstream)
    if valid is None:
        raise ConfigError(f"transfer_from {value!r}: task {downstream!r} has no matched transfer "
                          f"source; matched sources exist for {_valid_spellings()}")
    if upstream not in valid:
        raise ConfigError(f"transfer_from {value!r}: unknown matched source for task "
                          f"{downstream!r}; valid: " + ", ".join(MATCHED_PREFIX + u for u in valid))
    return MatchedSource(downstream=downstream, upstream=upstream)


def upstream_twin(cfg: TwinConfig, source: MatchedSource) -> TwinConfig:
    """The twin the upstream episode is planned in: the downstream twin ``cfg`` with only its
    object 0 and the upstream task.

    Physics (timestep, substeps, TCP limits, gripper), table, hand start and workspace and the
    shelf stay the downstream's, so an upstream action means what it means downstream. An
    upstream task with a [goals] table (pick_and_place) keeps the downstream's goal region, or
    gets the gripper's xy workspace where the downstream has none (the shelf tasks); the region
    is only checked, never sampled, since the episode is set (:func:`upstream_episode`).

    Raises:
        ConfigError: if ``cfg`` is not the downstream task's twin or the derived twin fails the
            upstream task's checks.
    """
    if cfg.task != source.downstream:
        raise ConfigError(f"the matched source {source.spelling!r} of task {source.downstream!r} "
                          f"needs a {source.downstream!r} twin, got one for {cfg.task!r}")
    task = get_task(source.upstream)
    goals: GoalConfig | None = None
    if task.uses_goal_table:
        if cfg.goals is not None:
            fixed = cfg.goals.fixed[:1] if cfg.goals.fixed is not None else None
            goals = dataclasses.replace(cfg.goals, height=(0.0, 0.0), air_probability=0.0,
                                        fixed=fixed)
        else:
            lo, hi = cfg.gripper.bounds_low, cfg.gripper.bounds_high
            goals = GoalConfig(low=(lo[0], lo[1]), high=(hi[0], hi[1]))
    derived = dataclasses.replace(
        cfg, task=source.upstream, objects=cfg.objects[:1], goals=goals,
        description=f"{source.upstream} on the {source.downstream} twin (matched transfer source)")
    origin = f"the {source.upstream} twin derived from {cfg.source or 'the ' + cfg.task + ' twin'}"
    check_twin(derived, origin)
    task.check_config(derived, origin)
    return derived


def upstream_episode(episode: Episode, source: MatchedSource) -> Episode:
    """The upstream episode matched to a downstream ``episode``: object 0's start and size, goal
    0 (and its shelf layer), the gripper start and width of the downstream episode.

    Raises:
        ConfigError: if ``episode`` is not one of the downstream task's.
    """
    if episode.task != source.downstream:
        raise ConfigError(f"the matched source {source.spelling!r} needs a {source.downstream!r} "
                          f"episode, got one of {episode.task!r}")
    matched_from = {"task": episode.task, "seed": episode.seed}
    goal = episode.goals[:1]
    if get_task(source.upstream).needs_shelf:
        layers = episode.layers[:1]
        extras: dict[str, Any] = {"boards": episode.extras.get("boards", [])}
    else:
        layers = ()
        rest = float(episode.object_start[0, 2])  # object 0 stands on the table at the start
        extras = {"goal_in_air": [bool(goal[0, 2] > rest + 1e-6)]}
    return Episode(
        task=source.upstream, seed=episode.seed, gripper_start=episode.gripper_start,
        gripper_start_width=episode.gripper_start_width, object_start=episode.object_start[:1],
        object_size=episode.object_size[:1], goals=goal, layers=layers,
        extras={**extras, "matched_from": matched_from},
    )


def _twin_identity(cfg: TwinConfig) -> dict[str, Any]:
    """The twin's content (its dataclasses; the file's path left out, its sha256 kept)."""
    out = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    out.pop("source", None)
    return dict(out)


def _hash(data: Mapping[str, Any]) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def matched_identity(source: MatchedSource, twin: TwinConfig,
                     request: Mapping[str, Any]) -> dict[str, Any]:
    """What a matched library of ``source`` depends on besides the episode: the recipe, the
    source, the derived upstream ``twin`` and the upstream planning ``request`` (planner, reward,
    planner settings, limits; without the seed). The same for every seed of an experiment cell,
    so experiments hash it into the episode's inputs."""
    return {"recipe": MATCHED_RECIPE, "downstream": source.downstream,
            "upstream": source.upstream, "twin": _twin_identity(twin), "request": dict(request)}


def matched_key(identity: Mapping[str, Any], episode: Episode, seed: int) -> str:
    """The cache key (16 hex digits) of one matched library: :func:`matched_identity`, the
    upstream episode (starts, sizes, goal, gripper start), the upstream planner's ``seed`` and
    the versions of franka-icem and MuJoCo (which decide the physics)."""
    versions = software_versions()
    return _hash({**identity, "episode": episode.to_dict(), "seed": seed,
                  "versions": {k: versions.get(k) for k in ("franka-icem", "mujoco")}})[:16]


def matched_cache_dir() -> Path:
    """``trajectories/transfer/matched/`` under :func:`~franka_icem.paths.trajectories_dir`."""
    return trajectories_dir() / "transfer" / "matched"


@dataclass(frozen=True)
class MatchedLibrary:
    """A matched transfer library and where it came from.

    Attributes:
        library: the library (``metadata["matched"]`` says what it was matched to).
        path: its cache file.
        key: the cache key (:func:`matched_key`).
        built: True if it was planned now, False if read from the cache.
    """

    library: TransferLibrary
    path: Path
    key: str
    built: bool

    @property
    def upstream_success(self) -> bool:
        """Whether the upstream episode was solved."""
        return self.library.success

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary for plan metadata."""
        return {"kind": "matched", "library": str(self.path), "key": self.key,
                "built": self.built, "upstream_success": self.upstream_success,
                **self.library.metadata.get("matched", {})}


@contextlib.contextmanager
def _build_lock(path: Path) -> Iterator[None]:
    """An exclusive lock beside ``path`` while its library is looked for and built, so that
    parallel episodes of one seed (an experiment's cells) plan the upstream once; without
    ``fcntl`` (Windows) no lock: each builds and the atomic writes leave one identical file."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.parent / f".{path.name}.lock", "a+b") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _cached(path: Path, key: str) -> TransferLibrary | None:
    """The library at ``path`` if it is a readable matched library with ``key``, else None."""
    if not path.is_file():
        return None
    try:
        lib = load_transfer_library(path)
    except TrajectoryFormatError as exc:
        log.warning("matched transfer library %s is unreadable (%s); rebuilding it", path, exc)
        return None
    if lib.metadata.get("matched", {}).get("key") != key:
        log.warning("matched transfer library %s has another key; rebuilding it", path)
        return None
    return lib


def matched_library(
    source: MatchedSource,
    cfg: TwinConfig,
    episode: Episode,
    *,
    build: Callable[[TwinConfig, Episode], TransferLibrary],
    request: Mapping[str, Any],
    seed: int,
    cache_dir: Path | None = None,
) -> MatchedLibrary:
    """The matched library of a downstream episode: read from the cache, or planned and cached.

    Args:
        source: the parsed ``matched:<upstream>``.
        cfg: the downstream twin.
        episode: the downstream episode.
        build: plans the upstream episode in the upstream twin with ``record_transfer`` and
            returns its library (called only when the cache has none).
        request: the upstream planning request's identity (planner, reward, settings, limits;
            without the seed), part of the key.
        seed: the upstream planner's seed, part of the key.
        cache_dir: where libraries are cached (None: :func:`matched_cache_dir`).

    Returns:
        The library; a failed upstream run is cached and returned too (its elites still carry
        the approach to this block), with a warning and ``upstream_success`` False.
    """
    twin = upstream_twin(cfg, source)
    up = upstream_episode(episode, source)
    key = matched_key(matched_identity(source, twin, request), up, seed)
    seed_name = episode.seed if episode.seed is not None else "none"
    name = f"{source.downstream}_seed{seed_name}_{source.upstream}_{key}.npz"
    path = (cache_dir or matched_cache_dir()) / name
    with _build_lock(path):
        lib = _cached(path, key)
        built = lib is None
        if lib is None:
            log.info("building the matched %s library for %s seed %s (%s)", source.upstream,
                     source.downstream, episode.seed, path)
            planned = build(twin, up)
            matched = {
                "key": key, "downstream_task": source.downstream, "downstream_seed": episode.seed,
                "upstream_task": source.upstream, "spelling": source.spelling,
                "object_start": up.object_start[0].tolist(), "goal": up.goals[0].tolist(),
                "gripper_start": up.gripper_start.tolist(), "recipe": MATCHED_RECIPE,
            }
            lib = dataclasses.replace(planned, metadata={**planned.metadata, "matched": matched})
            save_transfer_library(lib, path)
    if not lib.success:
        log.warning("the matched upstream %s run for %s seed %s did not succeed; using its "
                    "library anyway (%d steps of elites)", source.upstream, source.downstream,
                    episode.seed, lib.num_steps)
    return MatchedLibrary(library=lib, path=path, key=key, built=built)
