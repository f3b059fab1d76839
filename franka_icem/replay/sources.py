"""Find what a trajectory file was made from: its plan (task, episode, TCP path) and its twin.

A trajectory file links back to its plan through

1. the export manifest beside it (``NAME.manifest.json``: ``source_plan.path`` and
   ``source_plan.plan_sha256``; its ``trajectory.metadata`` also restores the provenance a CSV
   cannot hold), or
2. the plan the exporter writes it beside: ``NAME.plan.json`` for ``NAME.csv``,
   ``NAME.libfranka.csv``, ``NAME.ros2.yaml`` or ``NAME.trajectory.json``.

Either is accepted only when the trajectory's ``plan_sha256`` (when it records one) matches.
``--plan`` overrides both. The twin comes from the plan's ``metadata["twin_file"]`` (checked
against ``twin_sha256`` and the twin description recorded in the plan, which is used when the file
is gone or changed) unless ``--twin`` is given.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from franka_icem.cartesian_plan import CartesianPlan, load_plan
from franka_icem.errors import ConfigError
from franka_icem.io_utils import sha256_file
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.trajectory_io import read_trajectory
from franka_icem.twin.config import TwinConfig, default_twin, load_twin

__all__ = ["PLAN_SUFFIX", "ReplayInputs", "find_plan", "load_replay_inputs", "twin_for_plan",
           "twin_from_record"]

logger = logging.getLogger(__name__)

PLAN_SUFFIX = ".plan.json"
_TRAJECTORY_TAGS = (".libfranka.csv", ".ros2.yaml", ".ros2.yml", ".trajectory.json", ".csv", ".json", ".yaml")
_DEFAULT_MARK = "(default)"
_VOLATILE_TWIN_FIELDS = ("source", "source_sha256")
_UNPLANNED_TWIN_FIELDS = ("robustness",)
"""Twin fields the planner never reads (the robustness envelope): a plan recorded before such a
field existed, or with another value of it, was still made in the same scene."""


@dataclass(frozen=True)
class ReplayInputs:
    """Everything a replay needs, and where it came from.

    Attributes:
        trajectory: the trajectory (metadata completed from the manifest when the file lacks it).
        plan: the plan it was made from.
        twin: the twin description of the plan's scene.
        trajectory_path: the trajectory file (None when given in memory).
        plan_path: the plan file.
        twin_path: the twin file.
        notes: how plan and twin were found, and anything that did not match.
    """

    trajectory: JointTrajectory
    plan: CartesianPlan
    twin: TwinConfig
    trajectory_path: Path | None
    plan_path: Path
    twin_path: Path | None
    notes: tuple[str, ...] = ()

    def source(self) -> dict[str, Any]:
        """Provenance for the report."""
        return {
            "trajectory": None if self.trajectory_path is None else str(self.trajectory_path),
            "trajectory_sha256": None if self.trajectory_path is None else sha256_file(self.trajectory_path),
            "plan": str(self.plan_path),
            "plan_sha256": self.plan.sha256(),
            "twin": None if self.twin_path is None else str(self.twin_path),
            "twin_sha256": None if self.twin_path is None else sha256_file(self.twin_path),
            "notes": list(self.notes),
        }


def _manifest(trajectory_path: Path) -> dict[str, Any] | None:
    from franka_icem.export.manifest import load_manifest, manifest_path

    path = manifest_path(trajectory_path)
    if not path.is_file():
        return None
    return load_manifest(path)


def _stem(path: Path) -> str:
    name = path.name
    for tag in _TRAJECTORY_TAGS:
        if name.lower().endswith(tag):
            return name[: -len(tag)]
    return path.stem


def find_plan(trajectory_path: str | Path, traj: JointTrajectory) -> tuple[Path, list[str]]:
    """The plan file a trajectory file was made from (see the module docstring).

    Returns:
        (plan path, notes on how it was found).

    Raises:
        ConfigError: when no plan can be found or the one found is not the trajectory's.
    """
    path = Path(trajectory_path)
    want = traj.metadata.get("plan_sha256")
    tried: list[str] = []
    manifest = _manifest(path)
    if manifest is not None:
        src = manifest.get("source_plan") or {}
        want = want or src.get("plan_sha256")
        if src.get("path"):
            recorded = Path(src["path"])
            for cand in (recorded, path.parent / recorded, path.parent / recorded.name):
                tried.append(str(cand))
                if cand.is_file():
                    _check_hash(cand, want)
                    return cand, [f"plan {cand} from the export manifest"]
    cand = path.parent / f"{_stem(path)}{PLAN_SUFFIX}"
    tried.append(str(cand))
    if cand.is_file():
        if want is None:
            return cand, [f"plan {cand} found beside the trajectory; the trajectory records no plan hash "
                          "to check it against"]
        _check_hash(cand, want)
        return cand, [f"plan {cand} found beside the trajectory (hash matches)"]
    raise ConfigError(f"cannot find the plan of {str(path)!r} (no export manifest naming it; tried "
                      f"{', '.join(tried)}); pass it with --plan")


def _check_hash(plan_path: Path, want: str | None) -> None:
    if want is None:
        return
    got = load_plan(plan_path).sha256()
    if got != want:
        raise ConfigError(f"plan {str(plan_path)!r} is not the one the trajectory was made from "
                          f"(plan_sha256 {got[:12]}..., the trajectory records {want[:12]}...); pass the "
                          "right one with --plan")


def _twin_dict(cfg: TwinConfig) -> dict[str, Any]:
    data = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    for key in _VOLATILE_TWIN_FIELDS:
        data.pop(key, None)
    return dict(data)


def _twin_differences(cfg: TwinConfig, recorded: Any) -> list[str]:
    if not isinstance(recorded, dict):
        return []
    skip = (*_VOLATILE_TWIN_FIELDS, *_UNPLANNED_TWIN_FIELDS)
    rec = {k: v for k, v in recorded.items() if k not in skip}
    now = {k: v for k, v in _twin_dict(cfg).items() if k not in skip}
    return sorted(k for k in set(now) | set(rec) if now.get(k) != rec.get(k))


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def twin_from_record(data: dict[str, Any]) -> TwinConfig:
    """The twin description a plan recorded (``metadata["twin"]``, the planner's
    ``asdict(TwinConfig)``), checked like a twin file.

    Raises:
        ConfigError: when the record is not a twin description or fails the twin's checks.
    """
    from franka_icem.scene.config import RobustnessEnvelope
    from franka_icem.tasks import get_task
    from franka_icem.twin.config import (
        GoalConfig,
        GripperConfig,
        ObjectConfig,
        PhysicsConfig,
        SamplingConfig,
        ShelfConfig,
        ShelfLayer,
        TableConfig,
        check_twin,
    )

    if not isinstance(data, dict):
        raise ConfigError(f"the plan's recorded twin must be a JSON object, got {type(data).__name__}")
    d = _tuples(data)
    try:
        shelf = d.get("shelf")
        cfg = TwinConfig(
            task=str(d["task"]),
            table=TableConfig(**d["table"]),
            gripper=GripperConfig(**d["gripper"]),
            objects=tuple(ObjectConfig(**o) for o in d["objects"]),
            goals=None if d.get("goals") is None else GoalConfig(**d["goals"]),
            sampling=SamplingConfig(**d.get("sampling", {})),
            physics=PhysicsConfig(**d.get("physics", {})),
            shelf=None if shelf is None else ShelfConfig(
                layers=tuple(ShelfLayer(**layer) for layer in shelf["layers"]),
                **{k: v for k, v in shelf.items() if k != "layers"}),
            robustness=RobustnessEnvelope(**d.get("robustness", {})),
            description=str(d.get("description", "")),
        )
    except (KeyError, TypeError, ValueError, ConfigError) as exc:
        raise ConfigError(f"the plan's recorded twin is not a twin description: {exc}") from exc
    check_twin(cfg, origin="the plan's recorded twin")
    get_task(cfg.task).check_config(cfg, origin="the plan's recorded twin")
    return cfg


def twin_for_plan(plan: CartesianPlan, twin: str | Path | None = None,
                  plan_path: str | Path | None = None) -> tuple[TwinConfig, Path | None, list[str]]:
    """The twin description a plan was made in.

    Order: an explicit ``twin`` file (used even when it differs from the plan's, with a note);
    the plan's ``twin_file`` (``scenes/<task>.toml (default)`` for the default twin) when it
    exists and still matches the plan's ``twin_sha256`` and recorded copy ``metadata["twin"]``;
    otherwise that recorded copy (with a note); a plan that records neither gets the task's
    default twin (with a note).

    Args:
        plan: the plan.
        twin: an explicit twin file (``--twin``).
        plan_path: where the plan was read from (a relative ``twin_file`` is also tried there).

    Returns:
        (twin config, its file or None for the recorded copy, notes).

    Raises:
        ConfigError: when the plan's twin file changed or is missing and the plan holds no copy,
            or the twin is for another task.
    """
    notes: list[str] = []
    recorded_hash = plan.metadata.get("twin_sha256")
    recorded = plan.metadata.get("twin")
    if twin is not None:
        cfg = load_twin(twin)
        if recorded_hash and sha256_file(twin) != recorded_hash:
            notes.append(f"twin {twin} differs from the file the plan was made in (twin_sha256)")
        diff = _twin_differences(cfg, recorded)
        if diff:
            notes.append(f"twin {twin} differs from the plan's recorded twin in: {', '.join(diff)}")
        return _check_task(cfg, plan, str(twin)), Path(twin), notes
    name = plan.metadata.get("twin_file")
    problem: str | None = None
    found: Path | None = None
    if name and str(name).endswith(_DEFAULT_MARK):
        found = default_twin(plan.task).source
    elif name:
        cands = [Path(str(name))]
        if plan_path is not None:
            cands += [Path(plan_path).parent / str(name), Path(plan_path).parent / Path(str(name)).name]
        found = next((c for c in cands if c.is_file()), None)
        if found is None:
            tried = ", ".join(map(str, cands))
            problem = f"the plan's twin file {str(name)!r} does not exist (tried {tried})"
    if found is not None:
        cfg = load_twin(found)
        diff = _twin_differences(cfg, recorded)
        if recorded_hash and sha256_file(found) != recorded_hash:
            problem = f"twin file {str(found)!r} changed since the plan was made (sha256 differs)"
        elif diff:
            problem = (f"twin file {str(found)!r} differs from the twin the plan was made in "
                       f"({', '.join(diff)})")
        else:
            notes.append(f"twin {found} from the plan")
            return _check_task(cfg, plan, str(found)), found, notes
    if isinstance(recorded, dict):
        cfg = twin_from_record(recorded)
        if problem:
            notes.append(problem)
        notes.append("using the twin description recorded in the plan")
        return _check_task(cfg, plan, "the plan's recorded twin"), None, notes
    if problem:
        raise ConfigError(f"{problem}, and the plan holds no copy of its twin; pass --twin")
    cfg = default_twin(plan.task)
    notes.append(f"the plan names no twin; using the default twin of {plan.task!r}")
    return _check_task(cfg, plan, "default twin"), cfg.source, notes


def _check_task(cfg: TwinConfig, plan: CartesianPlan, origin: str) -> TwinConfig:
    if cfg.task != plan.task:
        raise ConfigError(f"{origin} describes task {cfg.task!r}, the plan is for {plan.task!r}")
    return cfg


def load_replay_inputs(
    trajectory_path: str | Path,
    plan: str | Path | None = None,
    twin: str | Path | None = None,
    fmt: str | None = None,
) -> ReplayInputs:
    """Read a trajectory file (any exported format) and find its plan and twin.

    Args:
        trajectory_path: csv, libfranka, ros2 or json file.
        plan: the plan file (default: found from the manifest or beside the file).
        twin: the twin file (default: the plan's).
        fmt: the file's format (default: detected).

    Raises:
        TrajectoryFormatError: when the file does not read as a trajectory.
        ConfigError: when the plan or twin cannot be found or do not match.
    """
    path = Path(trajectory_path)
    traj = read_trajectory(path, fmt)
    notes: list[str] = []
    manifest = _manifest(path)
    if manifest is not None:
        md = (manifest.get("trajectory") or {}).get("metadata") or {}
        missing = {k: v for k, v in md.items() if k not in traj.metadata}
        if missing:
            traj = dataclasses.replace(traj, metadata={**traj.metadata, **missing})
            notes.append(f"trajectory metadata ({', '.join(sorted(missing))}) taken from the export manifest")
    if plan is not None:
        plan_path = Path(plan)
        notes.append(f"plan {plan_path} given explicitly")
    else:
        plan_path, found = find_plan(path, traj)
        notes += found
    plan_obj = load_plan(plan_path)
    cfg, twin_path, twin_notes = twin_for_plan(plan_obj, twin, plan_path)
    notes += twin_notes
    return ReplayInputs(trajectory=traj, plan=plan_obj, twin=cfg, trajectory_path=path, plan_path=plan_path,
                        twin_path=twin_path, notes=tuple(notes))
