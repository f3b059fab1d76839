"""Plan a task in its digital twin: TwinEnv + Task + planner -> CartesianPlan.

This is the library function behind ``franka-icem plan``. The twin's own ``MjData`` is the
"real" system; the planner simulates candidate futures on the same model from its exact state.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.contact_rules import CLEARANCE, HandEvent, grasp_windows
from franka_icem.errors import ConfigError
from franka_icem.matched_transfer import (
    MatchedLibrary,
    MatchedSource,
    is_matched,
    matched_identity,
    matched_library,
    parse_matched,
    upstream_twin,
)
from franka_icem.planners import (
    PLANNER_NAMES,
    MPCProgress,
    Planner,
    PlannerConfig,
    RolloutProblem,
    SimView,
    TransferConfig,
    TransferLibrary,
    TransferRecorder,
    load_transfer_library,
    make_planner,
    resolve_transfer_library,
    run_mpc,
)
from franka_icem.planners.config import MAX_EPISODE_STEPS
from franka_icem.planners.mpc import MPCResult
from franka_icem.planners.transfer import workspace_hash
from franka_icem.tasks import Episode, Task, check_task_name, get_task
from franka_icem.tasks.base import object_distances
from franka_icem.tasks.sampling import check_seed
from franka_icem.twin.config import TwinConfig, default_twin, load_twin
from franka_icem.twin.contact_monitor import ContactMonitor, ContactRecord
from franka_icem.twin.env import TwinEnv
from franka_icem.versions import software_versions

__all__ = [
    "TASK_DEFAULTS",
    "PlanResult",
    "TaskDefaults",
    "TaskPlanConfig",
    "TwinRun",
    "make_twin_problem",
    "matched_source_identity",
    "matched_upstream_request",
    "plan_task",
    "twin_workspace",
]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TaskDefaults:
    """The defaults ``franka-icem plan --task T`` uses when an option is not given.

    Attributes:
        planner: planner name.
        reward: reward kind.
        transfer_from: upstream library (task name) for ``icem-tl``, else None.
        config: planner settings.
        max_steps: episode limit [control steps] (None: the task's episode length).
    """

    planner: str
    reward: str
    transfer_from: str | None
    config: PlannerConfig
    max_steps: int | None = None


TASK_DEFAULTS: dict[str, TaskDefaults] = {
    "reach": TaskDefaults("icem", "dense", None, PlannerConfig(horizon=15)),
    # push and slide succeed or fail on where one contact sends the object: their plans are ranked
    # over 4 scenario worlds (robust planning; docs/planners.md)
    "push": TaskDefaults("icem", "flat", None, PlannerConfig(robust_trials=4)),
    # slide is chaotic: a 1 mm shift of the puck moves where it stops by 2-62 mm. Its K = 10
    # takes the elite quotas as shares of K (3 shifted + 5 transferred + 2 fresh): the "counts"
    # cut (3 + 7 + 0) keeps every fresh sample out of the elite set while the 35-step push library
    # lasts, which is the whole strike, and left the puck 59-102 mm off the lateral goals of
    # seeds 1, 5 and 8; scaled: 2.3, 33.1 and 6.4 mm (docs/planners.md)
    "slide": TaskDefaults("icem-tl", "dense", "push", PlannerConfig(
        elites=10, robust_trials=4, transfer=TransferConfig(elite_split_mode="scaled"))),
    "pick_and_place": TaskDefaults("icem", "careful", None, PlannerConfig()),
    "stack": TaskDefaults("icem-tl", "staged", "pick_and_place", PlannerConfig(elites=20), 250),
    "stack3": TaskDefaults("icem-tl", "staged", "pick_and_place", PlannerConfig(elites=20), 400),
    "shelf1": TaskDefaults("icem", "staged", None, PlannerConfig(elites=20), 250),
    "shelf2": TaskDefaults("icem-tl", "staged", "shelf1", PlannerConfig(elites=20), 400),
}
"""Per-task defaults (the paper: iCEM+TL with the redesigned reward for Stack and Shelf).

The long tasks keep the paper's 1000-step episodes (``Task.default_episode_length``, what an
experiment runs with unless it sets ``max_steps``), but ``plan`` and ``pipeline`` stop earlier by
default: 250 steps is 10 s in the twin, and every stack and shelf1 success measured took fewer
than 130 (failures would otherwise plan for ~8 minutes)."""


@dataclass(frozen=True)
class TaskPlanConfig:
    """Everything one planning run needs.

    Attributes:
        task: task name.
        planner: ``rs``, ``cem``, ``icem`` or ``icem-tl`` (None: the task's default).
        reward: reward kind (None: the task's default).
        transfer_from: upstream library, a task name or a ``.npz`` path, or
            ``matched:<upstream>`` (e.g. ``matched:pick_and_place`` for stack): the upstream
            task solved on this episode's own object 0 and goal 0, built and cached per episode
            (:mod:`franka_icem.matched_transfer`; icem-tl only; None: the task's default).
        config: planner settings (None: the task's default).
        seed: episode seed (where objects and goals are), and the planner's seed unless
            ``planner_seed`` is given.
        twin: twin description file (None: ``scenes/<task>.toml``).
        max_steps: episode limit [control steps] (None: the task's default length).
        record_transfer: record per-step elites to build a transfer library.
        settle_steps: after the first success, keep planning until success has held for this
            many further consecutive steps (objects pulled further in and at rest).
        rest_time: [s] after the last planned step the twin brings the TCP to rest and holds
            still this long more, and the plan succeeds only if the task's success test holds
            then: the FR3 replay judges the same way (``ReplayConfig.settle_time``), so a
            puck that slides on past its goal or a block that topples is no twin success.
            These steps are part of the plan (``metadata["rest_steps"]``). 0: judge at the
            last planned step.
        planner_seed: seed of the planner's random numbers (None: ``seed``); another planner
            seed is another plan for the same episode.
        success_margin: [m] with ``rest_time`` > 0, MPC stops only on a success whose objects
            lie within the task's success threshold less this margin once at rest, so a plan
            does not end at the edge of the threshold, where the FR3's few millimetres of
            difference decide (pick_and_place seed 1 stopped 49.9 mm from its goal in the twin
            and ended 55.3 mm off on the FR3). 0 (the default): off. Measured in session 9
            together with other changes, not adopted as a default (docs/results.md, issue 14).
            The plan's own success is the task's test either way.
    """

    task: str
    planner: str | None = None
    reward: str | None = None
    transfer_from: str | None = None
    config: PlannerConfig | None = None
    seed: int = 0
    twin: Path | None = None
    max_steps: int | None = None
    record_transfer: bool = False
    settle_steps: int = 5
    rest_time: float = 0.5
    planner_seed: int | None = None
    success_margin: float = 0.0

    def resolved(self) -> TaskPlanConfig:
        """A copy with every None replaced by the task's default (validated)."""
        check_task_name(self.task)
        d = TASK_DEFAULTS[self.task]
        planner = self.planner or d.planner
        if planner not in PLANNER_NAMES:
            raise ConfigError(f"unknown planner {planner!r}; valid: {', '.join(PLANNER_NAMES)}")
        transfer = self.transfer_from if self.transfer_from is not None else d.transfer_from
        if planner != "icem-tl":
            transfer = None
        elif transfer is None:
            raise ConfigError(
                f"planner 'icem-tl' needs --transfer-from for task {self.task!r} "
                "(an upstream task name, a library path or matched:<upstream>)"
            )
        elif is_matched(transfer):
            parse_matched(transfer, self.task)
        if self.settle_steps < 0:
            raise ConfigError(f"settle_steps must be >= 0, got {self.settle_steps}")
        if not (np.isfinite(self.rest_time) and 0.0 <= self.rest_time <= 5.0):
            raise ConfigError(f"rest_time must be a number of seconds in [0, 5], got {self.rest_time!r}")
        if self.max_steps is not None and not 1 <= self.max_steps <= MAX_EPISODE_STEPS:
            raise ConfigError(f"max_steps must be >= 1 and <= {MAX_EPISODE_STEPS} [control steps], "
                              f"got {self.max_steps}")
        if not (np.isfinite(self.success_margin) and 0.0 <= self.success_margin < 0.05):
            raise ConfigError(f"success_margin must be in [0, 0.05) m, got {self.success_margin!r}")
        check_seed(self.seed, "seed")
        if self.planner_seed is not None:
            check_seed(self.planner_seed, "planner_seed")
        return TaskPlanConfig(
            task=self.task,
            planner=planner,
            reward=self.reward or d.reward,
            transfer_from=transfer,
            config=self.config or d.config,
            seed=self.seed,
            twin=self.twin,
            max_steps=self.max_steps if self.max_steps is not None else d.max_steps,
            record_transfer=self.record_transfer,
            settle_steps=self.settle_steps,
            rest_time=self.rest_time,
            planner_seed=self.planner_seed,
            success_margin=self.success_margin,
        )


@dataclass(frozen=True)
class PlanResult:
    """A plan and what produced it.

    Attributes:
        plan: the executed Cartesian plan.
        episode: the episode that was solved (or not).
        library: the recorded transfer library (``record_transfer`` only).
        physics_steps_per_s: planner throughput.
    """

    plan: CartesianPlan
    episode: Episode
    library: TransferLibrary | None = None
    physics_steps_per_s: float = 0.0
    extras: dict[str, Any] = field(default_factory=dict)


def twin_workspace(cfg: TwinConfig) -> dict[str, Any]:
    """The twin's action semantics and TCP bounds: what a transfer library records. Action
    sequences transfer between two twins whose signatures agree but for the bounds
    (:func:`same_action_semantics`)."""
    ph = cfg.physics
    motion: dict[str, Any] = {}
    if ph.tcp_limits:
        motion = {"tcp_max_speed": list(ph.tcp_max_speed), "tcp_max_accel": list(ph.tcp_max_accel),
                  "tcp_mass": list(ph.tcp_mass), "tcp_force": list(ph.tcp_force)}
    return {
        **motion,
        "action_scale": cfg.physics.action_scale,
        "control_dt": cfg.physics.control_dt,
        "gripper_mode": cfg.physics.gripper_mode,
        "gripper_gain": cfg.physics.gripper_gain,
        "gripper_blocking": cfg.physics.gripper_blocking,
        "bounds_low": list(cfg.gripper.bounds_low),
        "bounds_high": list(cfg.gripper.bounds_high),
    }


WORKSPACE_BOUNDS = ("bounds_low", "bounds_high")
"""The keys of :func:`twin_workspace` that may differ between an upstream library and the twin
it is used in: the twin clips the TCP to its own bounds, the action semantics are the rest."""

GRIPPER_KEYS = ("gripper_mode", "gripper_gain", "gripper_blocking")
"""The keys of :func:`twin_workspace` that give ``a[3]`` its meaning. They may differ where one
of the two hands is ``closed`` (reach, push, slide: Fetch's ``block_gripper``), whose twin
ignores ``a[3]``: the TCP channels still mean the same, and ``a[3]`` either meant nothing
upstream (a Push library's ``a[3]`` is what its planner sampled and the twin ignored, kept as
recorded, as the paper's Fetch Push elites were) or means nothing downstream."""


def same_action_semantics(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether action sequences recorded in workspace ``a`` move the TCP as they do in ``b``:
    every key of :func:`twin_workspace` but the workspace bounds is equal, and the gripper keys
    too unless one of the two hands is ``closed`` (:data:`GRIPPER_KEYS`)."""
    closed = "closed" in (a.get("gripper_mode"), b.get("gripper_mode"))
    ignored = WORKSPACE_BOUNDS + (GRIPPER_KEYS if closed else ())
    return workspace_hash({k: v for k, v in a.items() if k not in ignored}) == \
        workspace_hash({k: v for k, v in b.items() if k not in ignored})


def gripper_semantics(library: dict[str, Any], twin: dict[str, Any]) -> str | None:
    """How a library's ``a[3]`` reads in this twin where the two hands differ (None where they
    agree): what the plan's metadata records beside the library."""
    if all(library.get(k) == twin.get(k) for k in GRIPPER_KEYS):
        return None
    if twin.get("gripper_mode") == "closed":
        return "this twin's hand is closed: the library's a[3] is ignored"
    return ("the library was recorded with the hand closed: its a[3] is what its planner sampled "
            "and its twin ignored, kept as recorded")


def make_twin_problem(env: TwinEnv, task: Task, episode: Episode, reward: str) -> RolloutProblem:
    """The planner's view of a twin episode: model, action mapping and batched reward."""
    task._check_kind(reward)

    def apply_action(sim: SimView, action: Array) -> None:
        env.apply_action(sim.qpos, sim.qvel, sim.ctrl, sim.state("act"), action)

    def reward_fn(qpos: Array, qvel: Array, actions: Array) -> Array:
        return task.reward(env.decode(qpos, qvel), episode, reward)

    return RolloutProblem(
        model=env.model,
        action_to_ctrl=None,
        reward=reward_fn,
        action_low=env.action_low,
        action_high=env.action_high,
        substeps=env.substeps,
        name=f"{task.name}/{reward}",
        perturb=env.perturb_states,
        apply_action=apply_action,
    )


_MAX_STOP_STEPS = 25
"""Control steps (1 s) the twin may take to bring a moving TCP to rest after the plan."""


class TwinRun:
    """The twin's own MjData as the MPC system: records the executed plan and applies the shared
    contact rules to it (:mod:`franka_icem.contact_rules`).

    Args:
        env: the twin, reset to ``episode``.
        task: the task.
        episode: the episode being planned.
    """

    def __init__(self, env: TwinEnv, task: Task, episode: Episode, rest_time: float = 0.0,
                 success_margin: float = 0.0) -> None:
        self.env, self.task, self.episode = env, task, episode
        self.rest_time = rest_time
        self.success_margin = success_margin
        self.last_action: Array | None = None
        self.tcp: list[Array] = [env.tcp.copy()]
        self.width: list[float] = [env.finger_width]
        self.objects: list[Array] = [self._objects()]
        self.applied: list[float] = []
        self.contacts = ContactMonitor(env.model, task.name, episode.n_objects)
        self.hand_events: list[HandEvent] = []

    def _objects(self) -> Array:
        s = self.env.state()
        return np.concatenate([s.objects_pos, s.objects_quat], axis=-1).reshape(-1, 7)

    def get_state(self) -> Array:
        """The twin's full integration state."""
        return self.env.get_state()

    def step(self, action: Array) -> None:
        """Step the twin one control step, measuring every physics step."""
        step = len(self.applied)
        env = self.env

        def measure(data: Any) -> None:
            self.contacts.update(data, step, held=env.objects_held(data.qpos))

        command = self.env.gripper_command
        env.step(action, after_substep=measure)
        self.last_action = np.array(action, dtype=np.float64)
        self.applied.append(self.env.gripper_command)
        if self.applied[-1] != command:  # a hand call: what lies between the fingers is its target
            between = np.flatnonzero(env.objects_between_fingers(env.data.qpos))
            closes = self.applied[-1] < command
            self.hand_events.append(HandEvent(index=step, closes=closes, opens=not closes,
                                              target=int(between[0]) if closes and between.size else None))
        self.tcp.append(self.env.tcp.copy())
        self.width.append(self.env.finger_width)
        self.objects.append(self._objects())

    def is_success(self) -> bool:
        """The task's success test on the current state."""
        return bool(self.task.success(self.env.state(), self.episode))

    def rest_gripper(self) -> float:
        """The gripper command to hold while coming to rest: the one the twin last applied (a
        requested open that the blocking hand or the grasp rule kept from the fingers must not
        open them now); without the blocking hand, the last action's."""
        env = self.env
        if env.gripper_blocking or env.gripper_closed:
            return self.applied[-1] if self.applied else env.gripper_command
        return float(self.last_action[3]) if self.last_action is not None else 1.0

    def confirm_success(self) -> bool:
        """Would the plan end here as a twin success? Brings the twin to rest as after the last
        planned step (:meth:`come_to_rest` for ``rest_time``), applies the success test and the
        contact rules, and restores the twin and the records exactly (``run_mpc`` asks this
        before it stops, so MPC plans on instead of stopping on a state that fails once the
        robot stops: a block that tips off the tower, a contact while braking, or a block at
        rest but outside the threshold less ``success_margin``)."""
        if self.rest_time <= 0.0:
            return True
        env = self.env
        state = env.get_state()
        records: tuple[list[Any], ...] = (self.tcp, self.width, self.objects, self.applied, self.hand_events)
        lengths = [len(items) for items in records]
        monitor = self.contacts.snapshot()
        last = self.last_action
        try:
            self.come_to_rest(self.rest_gripper(), self.rest_time)
            ok = self.is_success() and self._inside_margin() and self.verdict().passed
        finally:
            env.set_state(state)
            for items, n in zip(records, lengths, strict=True):
                del items[n:]
            self.contacts.restore(monitor)
            self.last_action = last
        return ok

    def _inside_margin(self) -> bool:
        """Every object within the success threshold less ``success_margin`` of its goal."""
        if self.success_margin <= 0.0:
            return True
        errors = object_distances(self.env.state(), self.episode.goals)
        return bool(np.all(errors <= self.task.success_config.threshold - self.success_margin))

    def failed(self) -> bool:
        """Whether the hand housing came inside the clearance of an object it did not hold: no
        later step can make the run a twin success, so ``run_mpc`` stops there instead of
        planning on to the episode limit. (A finger touch is not final: a later grasp of the
        same object can make it the approach of that grasp.)"""
        return not self.contacts.exempt and self.contacts.distance < CLEARANCE

    def verdict(self) -> ContactRecord:
        """The contact rules over everything stepped so far: the hand housing's clearance and the
        finger contacts, judged against the grasp windows of the run's hand calls."""
        return self.contacts.record(grasp_windows(self.hand_events, len(self.applied)))

    def come_to_rest(self, gripper: float, rest_time: float) -> Array:
        """Hold still after the last planned step, as the FR3 does after the trajectory.

        Zero TCP motion is requested (the twin decelerates within its limits) with the gripper
        command ``gripper``, until the TCP is at rest, then for ``rest_time`` more (the FR3
        replay's ``settle_time``); the steps are recorded like planned ones.

        Returns:
            (k, 4) the actions stepped.
        """
        action = np.array([0.0, 0.0, 0.0, gripper])
        env = self.env
        rest = env.gripper_settle_speed
        steps: list[Array] = []
        for _ in range(_MAX_STOP_STEPS):
            if np.linalg.norm(env.data.qvel[env.slide_dof_idx]) < rest:
                break
            self.step(action)
            steps.append(action)
        for _ in range(int(np.ceil(rest_time / env.control_dt - 1e-9))):
            self.step(action)
            steps.append(action)
        return np.asarray(steps, dtype=np.float64).reshape(-1, 4)


def _scenario_outcome(planner: Planner, env: TwinEnv, task: Task, episode: Episode,
                      tail: Array) -> dict[str, Any] | None:
    """With robust planning: in how many of the planner's scenario worlds the executed plan, run
    open loop from the perturbed start and brought to rest like the twin, solves the task (an
    estimate of how the plan fares on a table that differs by a millimetre). None without."""
    worlds = planner.worlds
    if worlds is None:
        return None
    for action in tail:
        worlds = planner.rollout.advance(worlds, action)
    states = env.decode_states(worlds)
    solved = np.asarray(task.success(states, episode), dtype=bool).reshape(-1)
    return {"trials": planner.config.robust_trials, "worlds": int(solved.size),
            "worlds_solved": int(solved.sum())}


def _jsonable(value: Any) -> Any:
    """``value`` as plain JSON types (tuples to lists, paths and others to strings)."""
    return json.loads(json.dumps(value, default=str))


def _file_hash(path: Path | None) -> str | None:
    if path is None:
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def plan_task(
    request: TaskPlanConfig, progress: Callable[[MPCProgress], None] | None = None, *,
    twin_config: TwinConfig | None = None, episode: Episode | None = None,
) -> PlanResult:
    """Run MPC in the twin until success or the episode limit.

    Args:
        request: what to plan (None fields take the task's defaults).
        progress: called after every control step.
        twin_config: the twin to plan in, instead of reading ``request.twin`` (or the task's
            default file); it must be a twin of ``request.task``.
        episode: the episode to plan (set with ``TwinEnv.reset_to``), instead of the one drawn
            from ``request.seed``; it must be an episode of ``request.task``. The seed still
            seeds the planner (unless ``planner_seed`` is given).

    Returns:
        The plan (saved by the caller), the episode and, if asked, the transfer library.

    Raises:
        ConfigError: unknown task/planner/reward, a missing transfer library or one recorded in
            another workspace, a twin or episode of another task.
    """
    req = request.resolved()
    assert req.config is not None and req.planner is not None and req.reward is not None
    cfg, env, episode = _twin_and_episode(req, twin_config, episode)
    task = env.task
    problem = make_twin_problem(env, task, episode, req.reward)
    max_steps = req.max_steps or task.default_episode_length
    workspace = twin_workspace(cfg)

    library, library_path, source = _transfer_library(req, cfg, episode, workspace)
    planner = make_planner(
        req.planner, problem, req.config,
        seed=req.seed if req.planner_seed is None else req.planner_seed,
        library=library, episode_length=max_steps
    )
    system = TwinRun(env, task, episode, rest_time=req.rest_time, success_margin=req.success_margin)
    recorder = TransferRecorder() if req.record_transfer else None
    log.info("planning %s with %s (%s reward), seed %d", req.task, req.planner, req.reward, req.seed)
    t0 = time.perf_counter()
    result = run_mpc(system, planner, max_steps, progress=progress, recorder=recorder,
                     settle_steps=req.settle_steps, hold_while_settling=(3,))
    wall = time.perf_counter() - t0
    tail = _come_to_rest(system, req.rest_time)
    actions = np.concatenate([result.actions, tail])
    task_success = system.is_success() if req.rest_time > 0.0 else result.success
    # the shared rules (franka_icem.contact_rules): a plan whose hand housing came within the
    # clearance of an object it does not hold, or whose finger touched an object outside a grasp,
    # fails on the FR3, so it is no twin success either
    contacts = system.verdict()
    success = task_success and contacts.passed
    robust = _scenario_outcome(planner, env, task, episode, tail)
    if task_success and not contacts.passed:
        log.info("task solved, but %s: no twin success", contacts.describe())

    metadata = _plan_metadata(
        req, cfg, workspace, episode, result, library_path=library_path, tail=tail,
        task_success=task_success, contacts=contacts, robust=robust,
        final_errors=_final_errors(env, episode), max_steps=max_steps, wall=wall,
        transfer=source, twin_given=twin_config is not None)
    plan = CartesianPlan(
        tcp=np.asarray(system.tcp),
        # with the blocking hand, the command the twin applied (a command issued while the hand
        # was busy never reached it): each change is one hand call, as the FR3 will make it
        gripper=(np.asarray(system.applied) if env.gripper_blocking or env.gripper_closed
                 else actions[:, 3]),
        gripper_width=np.asarray(system.width),
        actions=actions,
        dt=env.control_dt,
        task=req.task,
        success=success,
        metadata=metadata,
        objects=np.asarray(system.objects) if episode.n_objects else None,
    )
    lib = None
    if recorder is not None and len(recorder):
        lib = recorder.library(
            req.task, workspace, success,
            {"seed": req.seed, "planner": req.planner, "reward": req.reward,
             "planner_config": req.config.to_dict(), "software": software_versions()},
        )
    return PlanResult(
        plan=plan,
        episode=episode,
        library=lib,
        physics_steps_per_s=result.physics_steps / max(result.planning_time, 1e-9),
    )


def _twin_and_episode(req: TaskPlanConfig, twin_config: TwinConfig | None,
                      episode: Episode | None) -> tuple[TwinConfig, TwinEnv, Episode]:
    """The twin description, the twin and the episode of a request: ``twin_config`` or the
    request's file, ``episode`` (set with ``reset_to``) or the one drawn from the seed.

    Raises:
        ConfigError: for a twin or episode of another task than the request's.
    """
    if twin_config is not None and twin_config.task != req.task:
        raise ConfigError(f"plan_task got a twin for task {twin_config.task!r} to plan task "
                          f"{req.task!r}")
    if episode is not None and episode.task != req.task:
        raise ConfigError(f"plan_task got an episode of task {episode.task!r} to plan task "
                          f"{req.task!r}")
    if twin_config is not None:
        cfg = twin_config
    else:
        cfg = load_twin(req.twin) if req.twin is not None else default_twin(req.task)
    env = TwinEnv(cfg, get_task(req.task))
    if episode is None:
        episode = env.reset(req.seed)
    else:
        env.reset_to(episode)
    return cfg, env, episode


MATCHED_ELITES = 20
"""Elites recorded per step by a matched upstream run (``transfer build``'s default)."""


def matched_upstream_request(source: MatchedSource, seed: int, threads: int = 0) -> TaskPlanConfig:
    """The request that solves a matched source's upstream episode: the upstream task's default
    planner, reward, settings and episode limit, as ``franka-icem transfer build`` plans it
    (K = :data:`MATCHED_ELITES`), seeded with the downstream episode's ``seed``; independent of
    the downstream planner's settings, so all cells of one seed share one library."""
    d = TASK_DEFAULTS[source.upstream]
    return TaskPlanConfig(
        task=source.upstream, planner=d.planner, reward=d.reward,
        config=d.config.replace(elites=MATCHED_ELITES, threads=threads), seed=seed,
        max_steps=d.max_steps, record_transfer=True,
    ).resolved()


def _request_identity(req: TaskPlanConfig) -> dict[str, Any]:
    """What of a resolved upstream request decides its library, without the seed."""
    assert req.config is not None
    return {"task": req.task, "planner": req.planner, "reward": req.reward,
            "planner_config": req.config.identity(), "max_steps": req.max_steps,
            "settle_steps": req.settle_steps, "rest_time": req.rest_time,
            "success_margin": req.success_margin}


def matched_source_identity(request: TaskPlanConfig) -> str:
    """sha256 of what a ``matched:<upstream>`` request's libraries depend on besides the seed
    (:func:`~franka_icem.matched_transfer.matched_identity`): the experiments' input hash of a
    matched source, the same for every seed of a cell.

    Raises:
        ConfigError: if the request does not name a matched source for its task.
    """
    req = request.resolved()
    if req.transfer_from is None or not is_matched(req.transfer_from):
        raise ConfigError(f"transfer_from {req.transfer_from!r} is not a matched source")
    source = parse_matched(req.transfer_from, req.task)
    cfg = load_twin(req.twin) if req.twin is not None else default_twin(req.task)
    identity = matched_identity(source, upstream_twin(cfg, source),
                                _request_identity(matched_upstream_request(source, 0)))
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _matched_library(req: TaskPlanConfig, cfg: TwinConfig, episode: Episode) -> MatchedLibrary:
    """The matched library of this episode: cached, or planned now by :func:`plan_task`."""
    assert req.transfer_from is not None and req.config is not None
    source = parse_matched(req.transfer_from, req.task)
    up_req = matched_upstream_request(source, req.seed, threads=req.config.threads)

    def build(twin: TwinConfig, up_episode: Episode) -> TransferLibrary:
        result = plan_task(up_req, twin_config=twin, episode=up_episode)
        assert result.library is not None  # record_transfer: at least one step is recorded
        return result.library

    return matched_library(source, cfg, episode, build=build, request=_request_identity(up_req),
                           seed=req.seed)


def _transfer_library(
    req: TaskPlanConfig, cfg: TwinConfig, episode: Episode, workspace: dict[str, Any],
) -> tuple[TransferLibrary | None, Path | None, dict[str, Any] | None]:
    """(the transfer library icem-tl starts from, its file, where it came from for the plan's
    metadata); (None, None, None) for other planners. A ``matched:<upstream>`` source is read
    from its cache or built now for this episode (:func:`_matched_library`).

    Raises:
        ConfigError: for a library recorded in another workspace than this twin's.
    """
    if req.planner != "icem-tl":
        return None, None, None
    assert req.transfer_from is not None
    if is_matched(req.transfer_from):
        matched = _matched_library(req, cfg, episode)
        library, library_path, source = matched.library, matched.path, matched.describe()
    else:
        library_path = resolve_transfer_library(req.transfer_from)
        library = load_transfer_library(library_path)
        source = {"kind": "library", "library": str(library_path)}
    if not same_action_semantics(library.workspace, workspace):
        raise ConfigError(
            f"transfer library {str(library_path)!r} was recorded in another workspace "
            f"({library.workspace}) than this twin ({workspace}); rebuild it for this twin"
        )
    if any(library.workspace.get(k) != workspace[k] for k in WORKSPACE_BOUNDS):  # other TCP bounds
        source = {**source, "workspace_bounds": {k: library.workspace.get(k) for k in WORKSPACE_BOUNDS}}
        log.info("transfer library %s was recorded within TCP bounds %s .. %s; this twin's are %s .. %s",
                    library_path, library.workspace.get("bounds_low"), library.workspace.get("bounds_high"),
                    workspace["bounds_low"], workspace["bounds_high"])
    gripper = gripper_semantics(library.workspace, workspace)
    if gripper is not None:  # a closed hand on one side
        source = {**source, "gripper": {"library": library.workspace.get("gripper_mode"),
                                        "twin": workspace["gripper_mode"], "a3": gripper}}
        log.info("transfer library %s: %s", library_path, gripper)
    return library, library_path, source


def _come_to_rest(system: TwinRun, rest_time: float) -> Array:
    """The actions of the rest after the episode (none for ``rest_time`` 0): the FR3 stops after
    the trajectory and is judged 0.5 s later, and the twin does the same."""
    return system.come_to_rest(system.rest_gripper(), rest_time) if rest_time > 0.0 else np.zeros((0, 4))


def _final_errors(env: TwinEnv, episode: Episode) -> Array:
    """[m] distance of each object (of the TCP, without objects) from its goal, now."""
    final = env.state()
    if episode.n_objects:
        return np.linalg.norm(final.objects_pos - episode.goals, axis=-1)
    return np.linalg.norm(final.tcp - episode.goals, axis=-1)


def _plan_metadata(
    req: TaskPlanConfig, cfg: TwinConfig, workspace: dict[str, Any], episode: Episode,
    result: MPCResult, *, library_path: Path | None, tail: Array, task_success: bool,
    contacts: ContactRecord, robust: dict[str, Any] | None, final_errors: Array, max_steps: int,
    wall: float, transfer: dict[str, Any] | None = None, twin_given: bool = False,
) -> dict[str, Any]:
    """The plan's metadata: the request, the twin, the episode, the outcome and its cost.

    ``transfer`` says where icem-tl's library came from (``kind`` ``library`` or ``matched``,
    the file; for a matched one its key, whether it was built now, the upstream outcome and what
    it was matched to); ``twin_given``: the twin came as a description, not from a file."""
    assert req.config is not None
    twin_file = req.twin
    if twin_given:
        origin = f"{cfg.description} (from {cfg.source})" if cfg.source else cfg.description
        twin_fields: dict[str, Any] = {"twin_file": origin, "twin_sha256": cfg.source_sha256}
    else:
        twin_fields = {"twin_file": str(twin_file) if twin_file else f"scenes/{req.task}.toml (default)",
                       "twin_sha256": _file_hash(twin_file)}
    metadata: dict[str, Any] = {
        "seed": req.seed,
        "planner_seed": req.seed if req.planner_seed is None else req.planner_seed,
        "planner": req.planner,
        "planner_config": req.config.to_dict(),
        "reward": req.reward,
        "transfer_from": str(library_path) if library_path else None,
        "transfer": _jsonable(transfer) if transfer is not None else None,
        **twin_fields,
        "twin": _jsonable(asdict(cfg)),
        "workspace": workspace,
        "episode": episode.to_dict(),
        "steps": result.steps,
        "rest_steps": int(tail.shape[0]),
        "success_margin": req.success_margin,
        "success_before_rest": result.success,
        "unconfirmed_stops": result.unconfirmed_stops,
        "failed_at": result.failed_at,
        "task_success": task_success,
        "contact_rules": contacts.to_dict(),
        "robust": robust,
        "final_object_error": final_errors.tolist(),
        "max_steps": max_steps,
        "wall_time_s": wall,
        "planning_time_s": result.planning_time,
        "physics_steps": result.physics_steps,
        "rollouts": result.rollouts,
        "software": software_versions(),
    }
    return metadata
