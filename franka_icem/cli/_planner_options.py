"""Planning options shared by ``franka-icem plan`` and ``franka-icem pipeline``, and the one
function that turns them into a :class:`~franka_icem.plan_task.TaskPlanConfig`."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from franka_icem.planners import PLANNER_NAMES
from franka_icem.planners.config_file import load_planner_config, parse_planner_settings
from franka_icem.tasks import TASK_NAMES, check_task_name

if TYPE_CHECKING:
    from franka_icem.plan_task import TaskPlanConfig

TaskOption = Annotated[str, typer.Option("--task", "-t", help=f"Task: {', '.join(TASK_NAMES)}.")]
PlannerOption = Annotated[str | None, typer.Option(
    "--planner", "-p",
    help=f"Planner: {', '.join(PLANNER_NAMES)} (default: the task's, see `franka-icem tasks`).")]
TransferOption = Annotated[str | None, typer.Option(
    "--transfer-from",
    help="Upstream transfer library for icem-tl: a task name, an .npz path, or matched:<upstream> "
         "(e.g. matched:pick_and_place for stack: the upstream task solved on this episode's own "
         "object 0 and goal 0, cached under trajectories/transfer/matched/).")]
RewardOption = Annotated[str | None, typer.Option(
    "--reward", help="Reward kind: dense, sparse; staged (default), redesigned (the paper's "
                     "exact form), redesigned_smooth for stack/shelf.")]
SamplesOption = Annotated[int | None, typer.Option("--samples", help="Population size N.")]
ElitesOption = Annotated[int | None, typer.Option("--elites", help="Elite set size K.")]
HorizonOption = Annotated[int | None, typer.Option("--horizon", help="Planning horizon [control steps].")]
IterationsOption = Annotated[int | None, typer.Option("--iterations", help="CEM iterations per step.")]
RobustOption = Annotated[int | None, typer.Option(
    "--robust", min=1,
    help="Robust planning: score every candidate over K start states, the twin's own and K-1 "
         "with the objects moved by about a millimetre (mean return; robust_score=quantile "
         "via --set); 1 plans on the twin's state alone. Costs K times the physics "
         "(default: the task's, see `franka-icem tasks`).")]
ThreadsOption = Annotated[int | None, typer.Option("--threads", help="Physics threads (0 = all cores).")]
PlannerConfigOption = Annotated[Path | None, typer.Option(
    "--planner-config", help="TOML file with a [planner] table (CLI options win).")]
SetOption = Annotated[list[str] | None, typer.Option(
    "--set",
    help="Any planner setting as KEY=VALUE, repeatable: e.g. fraction_elites_reused=0.3, "
         "keep_elites=false, transfer.elite_split=[6,10,4], transfer.alignment=clamp; "
         "preset=reference sets the iCEM reference's choices (docs/planners.md).")]
MaxStepsOption = Annotated[int | None, typer.Option(
    "--max-steps", help="Episode limit [control steps] (default: the task's; stack and shelf1 250, "
    "stack3 and shelf2 400).")]
SeedOption = Annotated[int, typer.Option("--seed", help="Episode and planner seed.")]
TwinOption = Annotated[Path | None, typer.Option(
    "--twin", help="Twin description (TOML); default scenes/<task>.toml.")]


def planning_request(
    task: str,
    planner: str | None = None,
    transfer_from: str | None = None,
    reward: str | None = None,
    planner_config: Path | None = None,
    settings: list[str] | None = None,
    seed: int = 0,
    twin: Path | None = None,
    max_steps: int | None = None,
    **overrides: int | float | None,
) -> TaskPlanConfig:
    """The validated request: the task's defaults, then the TOML file, then ``--set``, then the
    explicit options (``overrides``: PlannerConfig fields; None means not given)."""
    from franka_icem.plan_task import TASK_DEFAULTS, TaskPlanConfig

    check_task_name(task)
    config = TASK_DEFAULTS[task].config
    if planner_config is not None:
        config = load_planner_config(planner_config, config)
    config = parse_planner_settings(list(settings or []), config)
    given = {k: v for k, v in overrides.items() if v is not None}
    if given:
        config = config.replace(**given)
    return TaskPlanConfig(task=task, planner=planner, reward=reward, transfer_from=transfer_from,
                          config=config, seed=seed, twin=twin, max_steps=max_steps).resolved()
