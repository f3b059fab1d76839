"""Experiment definitions: a grid of planning episodes, from TOML or from CLI options.

An experiment file is a TOML document whose top-level keys give the *base* of every episode and
whose ``[[cell]]`` tables (optional) each describe one group of episodes on top of that base::

    name = "sample_size"
    mode = "plan"                  # or "pipeline"
    seeds = "0-9"                  # "0-4,7", [0, 1, 2] or 3
    planner = "icem-tl"
    elites = 20
    samples = [40, 100, 300]       # a list is an axis: one episode per value
    max_steps = { stack = 150, slide = 50 }   # a table: a value (or list) per task

    [settings]                     # any PlannerConfig field; [settings.transfer] for transfer.*
    iterations = 3

    [[cell]]
    task = "stack"
    transfer_from = "pick_and_place"
    label = "Stack <- P&P, N={samples}"

    [[cell]]
    task = "slide"
    transfer_from = "push"

Every list-valued key (in the base or in a cell, after the cell has replaced the base's keys) is
an axis; the episodes of a cell are the cartesian product of its axes and its seeds. Any axis key
but ``task`` may instead be a table with one value or list per task (every task of the cell must
have an entry). Without ``[[cell]]`` tables the base is the only cell. Unknown keys are errors
that list the valid ones.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import logging
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError
from franka_icem.fetch import FETCH_TASK_NAMES, FetchPlanConfig, fetch_assets_dir, get_fetch_task
from franka_icem.io_utils import load_toml_input, sha256_file
from franka_icem.matched_transfer import is_matched
from franka_icem.paths import scenes_dir
from franka_icem.plan_task import TASK_DEFAULTS, TaskPlanConfig, matched_source_identity
from franka_icem.planners import PLANNER_NAMES, PlannerConfig, resolve_transfer_library
from franka_icem.planners.config_file import planner_config_from_dict
from franka_icem.tasks import TASK_NAMES, TASKS, check_task_name
from franka_icem.toml_reader import TomlTable

__all__ = [
    "AXIS_KEYS",
    "MODES",
    "EpisodeSpec",
    "ExperimentSpec",
    "experiment_from_dict",
    "load_experiment",
    "parse_seeds",
    "planner_display_name",
]

log = logging.getLogger(__name__)

MODES = ("plan", "pipeline")
"""Episode modes: ``plan`` runs the planner in the twin; ``pipeline`` also exports, validates and
replays the plan on the FR3."""

AXIS_KEYS = (
    "task", "planner", "reward", "transfer_from", "samples", "elites", "iterations", "horizon",
    "max_steps", "settle_steps", "rest_time",
)
"""Keys that may be a single value or a list (an axis)."""

_STR_AXES = ("task", "planner", "reward", "transfer_from")
_INT_AXES = ("samples", "elites", "iterations", "horizon", "max_steps", "settle_steps")
_FLOAT_AXES = ("rest_time",)
_PLANNER_AXES = ("samples", "elites", "iterations", "horizon")
_CELL_KEYS = (*AXIS_KEYS, "seeds", "label", "twin", "settings")

_PLANNER_NAMES_SHOWN = {"rs": "RS", "cem": "CEM", "icem": "iCEM", "icem-tl": "iCEM+TL"}


def planner_display_name(planner: str) -> str:
    """``icem-tl`` -> ``iCEM+TL`` (the paper's names)."""
    return _PLANNER_NAMES_SHOWN.get(planner, planner)


def _canonical_hash(data: Mapping[str, Any], length: int = 16) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


@dataclass(frozen=True)
class EpisodeSpec:
    """One fully resolved planning episode of an experiment.

    Attributes:
        experiment: name of the experiment it belongs to.
        label: the cell's label (for reports; not part of :attr:`episode_id`).
        mode: ``plan`` or ``pipeline``.
        task: task name.
        planner: planner name.
        reward: reward kind.
        transfer_from: upstream library (task name or ``.npz`` path) for ``icem-tl``, else None.
        seed: episode and planner seed.
        max_steps: episode limit [control steps].
        settle_steps: further steps after the first success (see ``TaskPlanConfig``).
        rest_time: [s] the twin holds still this long after the plan before its success test
            (see ``TaskPlanConfig``).
        twin: twin description file, or None for ``scenes/<task>.toml``.
        config: planner settings; ``threads`` is set by the runner and is not part of the
            identity (batched rollouts give the same result on any thread count).
        inputs_sha256: sha256 of the files the episode reads: ``twin`` (the given file or the
            task's default scene) and, for ``icem-tl``, ``transfer`` (the library). Part of the
            identity, so an edited scene or a rebuilt library makes new episodes.
    """

    experiment: str
    label: str
    mode: str
    task: str
    planner: str
    reward: str
    transfer_from: str | None
    seed: int
    max_steps: int
    settle_steps: int
    twin: str | None
    config: PlannerConfig
    rest_time: float = TaskPlanConfig.rest_time
    inputs_sha256: Mapping[str, str] = field(default_factory=dict)

    def identity(self) -> dict[str, Any]:
        """Everything that determines the episode's outcome (what :attr:`episode_id` hashes).

        The planner settings are :meth:`PlannerConfig.identity`: without the thread count, and
        without options added later where they hold the value every earlier episode ran with,
        so an episode planned before they existed keeps its id."""
        config = self.config.identity()
        return {
            "mode": self.mode, "task": self.task, "planner": self.planner, "reward": self.reward,
            "transfer_from": self.transfer_from, "seed": self.seed, "max_steps": self.max_steps,
            "settle_steps": self.settle_steps, "rest_time": self.rest_time, "planner_config": config,
            "inputs_sha256": dict(sorted(self.inputs_sha256.items())),
        }

    @property
    def episode_id(self) -> str:
        """Stable 16-hex-digit hash of :meth:`identity`: the same episode gets the same id in any
        run, so a results file can be resumed exactly."""
        return _canonical_hash(self.identity())

    @property
    def cell_id(self) -> str:
        """Hash of :meth:`identity` without the seed: episodes that differ only by seed share it."""
        ident = self.identity()
        ident.pop("seed")
        return _canonical_hash(ident)

    def with_threads(self, threads: int) -> EpisodeSpec:
        """A copy whose planner uses ``threads`` physics threads."""
        return dataclasses.replace(self, config=self.config.replace(threads=threads))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy of every field (the results file's ``config_json``)."""
        return {"experiment": self.experiment, "label": self.label, **self.identity(),
                "twin": self.twin, "threads": self.config.threads}

    @property
    def is_fetch(self) -> bool:
        """Whether this is a Fetch benchmark episode (``franka_icem.fetch``), not a twin task."""
        return self.task in FETCH_TASK_NAMES

    def fetch_request(self) -> FetchPlanConfig:
        """The :class:`~franka_icem.fetch.FetchPlanConfig` that runs this (Fetch) episode."""
        return FetchPlanConfig(task=self.task, planner=self.planner, reward=self.reward,
                               config=self.config, seed=self.seed, max_steps=self.max_steps,
                               transfer_from=self.transfer_from)

    def request(self) -> TaskPlanConfig:
        """The :class:`~franka_icem.plan_task.TaskPlanConfig` that runs this episode."""
        return TaskPlanConfig(
            task=self.task, planner=self.planner, reward=self.reward,
            transfer_from=self.transfer_from, config=self.config, seed=self.seed,
            twin=Path(self.twin) if self.twin is not None else None, max_steps=self.max_steps,
            settle_steps=self.settle_steps, rest_time=self.rest_time,
        )


_SEED_ITEM = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+)\s*)?$")


def parse_seeds(value: Any) -> tuple[int, ...]:
    """Seeds from ``3``, ``[0, 1, 2]``, ``"0-9"`` or ``"0-4,7,9"`` (ranges include both ends).

    Raises:
        ConfigError: for a negative seed, a reversed range, a repeated seed or anything else.
    """
    seeds: list[int] = []
    if isinstance(value, bool):
        raise ConfigError(f"seeds must be integers or ranges like '0-9', got {value!r}")
    if isinstance(value, int):
        seeds = [value]
    elif isinstance(value, str):
        for item in value.split(","):
            m = _SEED_ITEM.match(item)
            if m is None:
                raise ConfigError(
                    f"bad seed range {value!r}: expected integers and ranges like '0-9' or '0-4,7'")
            lo = int(m.group(1))
            hi = int(m.group(2)) if m.group(2) is not None else lo
            if hi < lo:
                raise ConfigError(f"bad seed range {item.strip()!r} in {value!r}: the end is below the start")
            seeds.extend(range(lo, hi + 1))
    elif isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        seeds = list(value)
    else:
        raise ConfigError(
            f"seeds must be an integer, a list of integers or a range like '0-9', got {value!r}")
    if not seeds:
        raise ConfigError(f"seeds {value!r} name no seed")
    if min(seeds) < 0:
        raise ConfigError(f"seeds must be >= 0, got {value!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds {value!r} repeat a seed")
    return tuple(seeds)


def _check_keys(table: Mapping[str, Any], valid: Sequence[str], where: str) -> None:
    for key in table:
        if key not in valid:
            raise ConfigError(f"unknown key {key!r} in {where}; valid keys: {', '.join(sorted(valid))}")


def _axis_values(key: str, value: Any, where: str) -> list[Any]:
    """A key's value as the list of its axis values, type-checked."""
    values = value if isinstance(value, list) else [value]
    if not values:
        raise ConfigError(f"{where}: {key} is an empty list")
    for v in values:
        if key in _STR_AXES:
            if not isinstance(v, str) or not v:
                raise ConfigError(f"{where}: {key} must be a non-empty string or a list of them, got {v!r}")
        elif key in _FLOAT_AXES:
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise ConfigError(f"{where}: {key} must be a number or a list of numbers, got {v!r}")
        elif not isinstance(v, int) or isinstance(v, bool):
            raise ConfigError(f"{where}: {key} must be an integer or a list of integers, got {v!r}")
    if len(set(values)) != len(values):
        raise ConfigError(f"{where}: {key} repeats a value: {value!r}")
    return values


def _check_table(table: Mapping[str, Any], where: str) -> None:
    """Type checks of one base or cell table (before merging)."""
    for key, value in table.items():
        if key in AXIS_KEYS and key != "task" and isinstance(value, dict):
            for task, per_task in value.items():
                _check_any_task(task, f"{where}: {key} names ")
                _axis_values(key, per_task, f"{where}: {key}.{task}")
        elif key in AXIS_KEYS:
            _axis_values(key, value, where)
        elif key == "seeds":
            parse_seeds(value)
        elif key in ("label", "twin", "name", "description", "mode") and not isinstance(value, str):
            raise ConfigError(f"{where}: {key} must be a string, got {value!r}")
        elif key == "settings" and not isinstance(value, dict):
            raise ConfigError(f"{where}: settings must be a table of planner settings, got {value!r}")


def _check_any_task(task: str, prefix: str) -> None:
    """A twin task or a Fetch task (``fetch_push``, ...)."""
    if task not in FETCH_TASK_NAMES:
        check_task_name(task, prefix)


def _merge_settings(base: Mapping[str, Any], cell: Mapping[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in base.items() if k != "transfer"}
    out.update({k: v for k, v in cell.items() if k != "transfer"})
    transfer = {**base.get("transfer", {}), **cell.get("transfer", {})}
    if transfer:
        out["transfer"] = transfer
    return out


@dataclass(frozen=True)
class ExperimentSpec:
    """An experiment: a named grid of episodes.

    Attributes:
        name: experiment name (recorded in every row).
        description: free text.
        mode: ``plan`` or ``pipeline``.
        base: the top-level keys (see the module docstring).
        cells: the ``[[cell]]`` tables (empty: the base is the only cell).
        source: the file it was read from, if any.
    """

    name: str
    mode: str = "plan"
    description: str = ""
    base: Mapping[str, Any] = field(default_factory=dict)
    cells: tuple[Mapping[str, Any], ...] = ()
    source: Path | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"unknown mode {self.mode!r}; valid: {', '.join(MODES)}")
        if not self.name:
            raise ConfigError("an experiment needs a non-empty name")
        _check_keys(self.base, _CELL_KEYS, self._where())
        _check_table(self.base, self._where())
        for i, cell in enumerate(self.cells):
            if not isinstance(cell, dict):
                raise ConfigError(f"{self._where()}: cell {i + 1} must be a table")
            _check_keys(cell, _CELL_KEYS, self._where(i))
            _check_table(cell, self._where(i))

    def _where(self, cell: int | None = None) -> str:
        src = str(self.source) if self.source is not None else f"experiment {self.name!r}"
        return src if cell is None else f"{src} [[cell]] {cell + 1}"

    def with_overrides(self, mode: str | None = None, **keys: Any) -> ExperimentSpec:
        """A copy in which each given key (None: not given) replaces that key in the base and in
        every cell; ``settings`` entries are merged into every cell's settings instead. ``task``
        narrows instead: a cell naming its own tasks keeps those among the given ones, and is
        dropped when none is."""
        given = {k: v for k, v in keys.items() if v is not None}
        _check_keys(given, _CELL_KEYS, "the command-line overrides")
        settings = given.pop("settings", None)
        base = {**self.base, **given}
        only = given.pop("task", None)
        wanted = [only] if isinstance(only, str) else list(only) if only is not None else None
        cells = []
        for cell in self.cells:
            c = {k: v for k, v in cell.items() if k not in given}
            if wanted is not None and "task" in c:  # a cell's own tasks: keep the ones asked for
                own = [c["task"]] if isinstance(c["task"], str) else list(c["task"])
                keep = [t for t in own if t in wanted]
                if not keep:
                    continue
                c["task"] = keep
            if settings:
                c["settings"] = _merge_settings(c.get("settings", {}), settings)
            cells.append(c)
        if settings:
            base["settings"] = _merge_settings(base.get("settings", {}), settings)
        if self.cells and not cells:
            raise ConfigError(f"{self._where()}: no cell runs task(s) {', '.join(wanted or [])}")
        return dataclasses.replace(self, mode=mode or self.mode, base=base, cells=tuple(cells))

    def episodes(self) -> tuple[EpisodeSpec, ...]:
        """Every episode of the grid, in definition order (cells, then axes, then seeds).

        Episodes that resolve to the same configuration (e.g. ``planner = ["icem", "icem-tl"]``
        with two ``transfer_from`` values gives plain iCEM twice) are kept once.

        Raises:
            ConfigError: for an unknown task, planner or reward, a missing transfer library, an
                invalid planner setting, an empty grid, or one episode under two labels.
        """
        out: dict[str, EpisodeSpec] = {}
        cells = self.cells or ({},)
        for i, cell in enumerate(cells):
            where = self._where(i if self.cells else None)
            merged = {**self.base, **cell}
            merged["settings"] = _merge_settings(self.base.get("settings", {}), cell.get("settings", {}))
            for ep in self._expand_cell(merged, where):
                prev = out.get(ep.episode_id)
                if prev is None:
                    out[ep.episode_id] = ep
                elif prev.label != ep.label:
                    raise ConfigError(
                        f"{where}: {ep.task} seed {ep.seed} ({ep.planner}, {ep.reward}) is already in the "
                        f"grid under the label {prev.label!r}; it cannot also be {ep.label!r}")
        if not out:
            raise ConfigError(f"{self._where()}: the grid has no episodes")
        return tuple(out.values())

    def _expand_cell(self, merged: dict[str, Any], where: str) -> list[EpisodeSpec]:
        if "task" not in merged:
            raise ConfigError(f"{where}: no task given; set task = ... (valid: "
                              f"{', '.join((*TASK_NAMES, *FETCH_TASK_NAMES))})")
        seeds = parse_seeds(merged.get("seeds", 0))
        episodes = []
        for task in _axis_values("task", merged["task"], where):
            axes: dict[str, list[Any]] = {"task": [task]}
            for key in AXIS_KEYS[1:]:
                if key not in merged:
                    continue
                value = merged[key]
                if isinstance(value, dict):  # one value (or list) per task
                    if task not in value:
                        raise ConfigError(f"{where}: {key} has no entry for task {task!r}; it has "
                                          f"{', '.join(sorted(value))}")
                    value = value[task]
                axes[key] = _axis_values(key, value, where)
            names = list(axes)
            for combo in itertools.product(*(axes[k] for k in names)):
                values = dict(zip(names, combo, strict=True))
                for seed in seeds:
                    episodes.append(self._resolve(values, merged, seed, where))
        return episodes

    def _resolve(self, values: dict[str, Any], merged: dict[str, Any], seed: int, where: str) -> EpisodeSpec:
        """One episode: the planning request of ``values`` (one value per axis) on top of the
        cell's ``merged`` keys, the hashes of its input files, and its label."""
        task = values["task"]
        if task in FETCH_TASK_NAMES:
            return self._resolve_fetch(values, merged, seed, where)
        req = _episode_request(values, merged, seed, where)
        assert req.planner is not None and req.reward is not None and req.config is not None
        inputs: dict[str, str] = {}
        twin, twin_file = self._twin_file(merged.get("twin"), task, where)
        if req.transfer_from is not None:
            try:
                inputs["transfer"] = _transfer_input(req, twin)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from exc
        steps = req.max_steps if req.max_steps is not None else TASKS[task].default_episode_length
        inputs["twin"] = _sha256(twin_file)
        fields = {
            "task": task, "planner": req.planner, "reward": req.reward,
            "transfer_from": req.transfer_from, "samples": req.config.samples,
            "elites": req.config.elites, "iterations": req.config.iterations,
            "horizon": req.config.horizon, "max_steps": steps, "settle_steps": req.settle_steps,
            "planner_name": planner_display_name(req.planner),
        }
        return EpisodeSpec(
            experiment=self.name, label=_episode_label(merged.get("label"), fields, where),
            mode=self.mode, task=task, planner=req.planner,
            reward=req.reward, transfer_from=req.transfer_from, seed=seed, max_steps=steps,
            settle_steps=req.settle_steps, twin=twin, config=req.config.replace(threads=0),
            rest_time=req.rest_time, inputs_sha256=inputs,
        )

    def _resolve_fetch(self, values: dict[str, Any], merged: dict[str, Any], seed: int,
                       where: str) -> EpisodeSpec:
        """A Fetch episode (plan mode only; gym's 50 steps, scored after the last one)."""
        task = values["task"]
        if self.mode != "plan":
            raise ConfigError(f"{where}: Fetch tasks run in mode 'plan' only, not {self.mode!r}")
        planner = values.get("planner", "icem")
        try:
            config = planner_config_from_dict(merged.get("settings", {}), PlannerConfig(), where="settings")
            given = {k: values[k] for k in _PLANNER_AXES if k in values}
            if given:
                config = config.replace(**given)
            transfer = values.get("transfer_from") if planner == "icem-tl" else None
            req = FetchPlanConfig(task=task, planner=planner, reward=values.get("reward", "dense"),
                                  config=config, seed=seed,
                                  max_steps=values.get("max_steps", get_fetch_task(task).max_episode_steps),
                                  transfer_from=transfer)
            assets = fetch_assets_dir()
            inputs = {f"model:{name}": _sha256(assets / name)
                      for name in (get_fetch_task(task).xml, "robot.xml", "shared.xml")}
            if transfer is not None:
                inputs["transfer"] = _sha256(resolve_transfer_library(transfer))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from exc
        fields = {
            "task": task, "planner": planner, "reward": req.reward, "transfer_from": transfer,
            "samples": config.samples, "elites": config.elites, "iterations": config.iterations,
            "horizon": config.horizon, "max_steps": req.max_steps, "settle_steps": 0,
            "planner_name": planner_display_name(planner),
        }
        return EpisodeSpec(
            experiment=self.name, label=_episode_label(merged.get("label"), fields, where),
            mode=self.mode, task=task, planner=planner, reward=req.reward, transfer_from=transfer,
            seed=seed, max_steps=req.max_steps, settle_steps=0, twin=None,
            config=config.replace(threads=0), rest_time=0.0, inputs_sha256=inputs,
        )

    def _twin_file(self, twin: str | None, task: str, where: str) -> tuple[str | None, Path]:
        """(the twin as recorded: None or a path, relative ones resolved against the experiment
        file's directory; the twin file that will be read, which must exist)."""
        if twin is not None and self.source is not None and not Path(twin).is_absolute():
            twin = str((self.source.parent / twin).resolve())
        twin_file = Path(twin) if twin is not None else scenes_dir() / f"{task}.toml"
        if not twin_file.is_file():
            raise ConfigError(f"{where}: twin file {str(twin_file)!r} does not exist")
        return twin, twin_file


def _episode_request(values: Mapping[str, Any], merged: Mapping[str, Any], seed: int,
                     where: str) -> TaskPlanConfig:
    """The resolved planning request of one episode (task, planner and reward checked; the
    settings on top of the task's planner defaults, then the planner axes)."""
    task = values["task"]
    check_task_name(task, f"{where}: ")
    planner = values.get("planner")
    if planner is not None and planner not in PLANNER_NAMES:
        raise ConfigError(f"{where}: unknown planner {planner!r}; valid: {', '.join(PLANNER_NAMES)}")
    try:
        config = planner_config_from_dict(merged.get("settings", {}), TASK_DEFAULTS[task].config,
                                          where="settings")
        given = {k: values[k] for k in _PLANNER_AXES if k in values}
        if given:
            config = config.replace(**given)
        req = TaskPlanConfig(
            task=task, planner=planner, reward=values.get("reward"),
            transfer_from=values.get("transfer_from"), config=config, seed=seed,
            max_steps=values.get("max_steps"),
            settle_steps=values.get("settle_steps", TaskPlanConfig.settle_steps),
            rest_time=float(values.get("rest_time", TaskPlanConfig.rest_time)),
        ).resolved()
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from exc
    assert req.planner is not None and req.reward is not None and req.config is not None
    kinds = TASKS[task].reward_kinds
    if req.reward not in kinds:
        raise ConfigError(f"{where}: task {task!r} has no reward kind {req.reward!r}; valid kinds: "
                          f"{', '.join(kinds)}")
    return req


def _transfer_input(req: TaskPlanConfig, twin: str | None) -> str:
    """The input hash of an episode's transfer source: the library file's sha256, or for
    ``matched:<upstream>`` the hash of what its per-episode libraries depend on besides the seed
    (the same for every seed, so a cell's episodes share a ``cell_id``; the libraries are built
    when the episodes run)."""
    assert req.transfer_from is not None
    if is_matched(req.transfer_from):
        return "matched:" + matched_source_identity(
            dataclasses.replace(req, twin=Path(twin) if twin is not None else None))
    return _sha256(resolve_transfer_library(req.transfer_from))


def _episode_label(label: str | None, fields: Mapping[str, Any], where: str) -> str:
    """The cell's label template filled with the episode's ``fields`` (None: the default label)."""
    if label is None:
        return _default_label(fields)
    try:
        return label.format(**fields)
    except (KeyError, IndexError, ValueError) as exc:
        raise ConfigError(f"{where}: label {label!r} uses an unknown placeholder ({exc}); valid: "
                          + ", ".join("{" + k + "}" for k in fields)) from None


@functools.lru_cache(maxsize=64)
def _sha256_cached(path: str, mtime_ns: int, size: int) -> str:
    return sha256_file(path)


def _sha256(path: Path) -> str:
    st = path.stat()
    return _sha256_cached(str(path.resolve()), st.st_mtime_ns, st.st_size)


def _default_label(fields: Mapping[str, Any]) -> str:
    """``iCEM+TL <- push, dense, N=40 K=10`` (everything but task and seed)."""
    name = fields["planner_name"]
    if fields["transfer_from"]:
        name += f" <- {Path(fields['transfer_from']).stem}"
    return f"{name}, {fields['reward']}, N={fields['samples']} K={fields['elites']}"


def experiment_from_dict(data: Mapping[str, Any], source: Path | None = None) -> ExperimentSpec:
    """Build an experiment from a parsed TOML document (see the module docstring).

    Raises:
        ConfigError: for an unknown key, a wrong type or an invalid value.
    """
    root = TomlTable(data, "", str(source) if source is not None else "the experiment")
    name = root.string("name", default=source.stem if source is not None else "")
    mode = root.string("mode", default="plan")
    description = root.string("description", default="")
    cells = root.raw("cell", required=False)
    if cells is not None and not isinstance(cells, list):
        raise root.fail("cell", cells, "expected an array of tables ([[cell]])")
    base = root.known(_CELL_KEYS)  # the axes, seeds, label, twin and settings: ExperimentSpec checks them
    root.finish()
    return ExperimentSpec(name=name, mode=mode, description=description, base=base,
                          cells=tuple(cells or ()), source=source)


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Read an experiment file.

    Raises:
        ConfigError: if the file is missing, not TOML, or not a valid experiment.
    """
    path = Path(path)
    data = load_toml_input(path, "experiment file")
    return experiment_from_dict(data, path)
