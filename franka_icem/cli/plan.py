"""``franka-icem plan``: MPC in the digital twin, writing a CartesianPlan."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from franka_icem.cartesian_plan import save_plan
from franka_icem.cli._app import app, console, handle_errors
from franka_icem.errors import ConfigError
from franka_icem.paths import trajectories_dir
from franka_icem.planners import PLANNER_NAMES, MPCProgress, PlannerConfig
from franka_icem.planners.config_file import load_planner_config, parse_planner_settings
from franka_icem.tasks import TASK_NAMES

PLANNER_HELP = f"Planner: {', '.join(PLANNER_NAMES)} (default: the task's, see `franka-icem tasks`)."


def planner_overrides(
    base: PlannerConfig,
    samples: int | None,
    elites: int | None,
    horizon: int | None,
    iterations: int | None,
    momentum: float | None,
    init_std: float | None,
    beta: float | None,
    gamma: float | None,
    threads: int | None,
) -> PlannerConfig:
    """``base`` with the CLI options that were given."""
    changes = {
        k: v
        for k, v in {
            "samples": samples,
            "elites": elites,
            "horizon": horizon,
            "iterations": iterations,
            "momentum": momentum,
            "init_std": init_std,
            "noise_beta": beta,
            "population_decay": gamma,
            "threads": threads,
        }.items()
        if v is not None
    }
    if horizon is not None and horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {horizon}")
    return base.replace(**changes) if changes else base


def default_plan_path(task: str, seed: int) -> Path:
    """``trajectories/<task>_seed<S>_<timestamp>.plan.json``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return trajectories_dir() / f"{task}_seed{seed}_{stamp}.plan.json"


@app.command()
@handle_errors
def plan(
    task: str = typer.Option(..., "--task", "-t", help=f"Task: {', '.join(TASK_NAMES)}."),
    planner: str | None = typer.Option(None, "--planner", "-p", help=PLANNER_HELP),
    transfer_from: str | None = typer.Option(
        None, "--transfer-from", help="Upstream transfer library for icem-tl: a task name or an .npz path."
    ),
    reward: str | None = typer.Option(
        None, "--reward", help="Reward kind: dense, redesigned (stack/shelf), sparse."
    ),
    samples: int | None = typer.Option(None, "--samples", help="Population size N."),
    elites: int | None = typer.Option(None, "--elites", help="Elite set size K."),
    horizon: int | None = typer.Option(None, "--horizon", help="Planning horizon [control steps]."),
    iterations: int | None = typer.Option(None, "--iterations", help="CEM iterations per step."),
    momentum: float | None = typer.Option(None, "--momentum", help="Momentum alpha in [0, 1)."),
    init_std: float | None = typer.Option(None, "--init-std", help="Initial std (fraction of range)."),
    beta: float | None = typer.Option(None, "--beta", help="Colored-noise exponent (0 = white)."),
    gamma: float | None = typer.Option(None, "--gamma", help="Population decay factor (>= 1)."),
    threads: int | None = typer.Option(None, "--threads", help="Physics threads (0 = all cores)."),
    planner_config: Path | None = typer.Option(
        None, "--planner-config", help="TOML file with a [planner] table (CLI options win)."
    ),
    settings: list[str] = typer.Option(
        [], "--set",
        help="Any planner setting as KEY=VALUE, repeatable: e.g. fraction_elites_reused=0.3, "
             "keep_elites=false, transfer.elite_split=[6,10,4], transfer.alignment=clamp.",
    ),
    max_steps: int | None = typer.Option(
        None, "--max-steps", help="Episode limit [control steps] (default: the task's)."
    ),
    seed: int = typer.Option(0, "--seed", help="Episode and planner seed."),
    twin: Path | None = typer.Option(
        None, "--twin", help="Twin description (TOML); default scenes/<task>.toml."
    ),
    output: Path | None = typer.Option(
        None, "-o", "--output", help="Plan file (default trajectories/<task>_seed<S>_<time>.plan.json)."
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Plan a task in its digital twin by MPC until success or the episode limit.

    Writes a CartesianPlan (TCP path + gripper commands per control step in the FR3 base frame).
    Exits 1 when the task was not solved (the plan is still written, marked as failed).
    """
    from franka_icem.plan_task import TASK_DEFAULTS, TaskPlanConfig, plan_task

    if task not in TASK_NAMES:
        raise ConfigError(f"unknown task {task!r}; valid: {', '.join(TASK_NAMES)}")
    base = TASK_DEFAULTS[task].config
    if planner_config is not None:
        base = load_planner_config(planner_config, base)
    base = parse_planner_settings(settings, base)
    config = planner_overrides(base, samples, elites, horizon, iterations, momentum, init_std,
                               beta, gamma, threads)
    request = TaskPlanConfig(task=task, planner=planner, reward=reward, transfer_from=transfer_from,
                             config=config, seed=seed, twin=twin, max_steps=max_steps).resolved()
    console.print(
        f"[bold]plan[/] {task} (seed {seed}) with [cyan]{request.planner}[/], reward "
        f"{request.reward}" + (f", transfer from {request.transfer_from}" if request.transfer_from else "")
    )
    with Progress(
        TextColumn("step {task.completed:>4.0f}/{task.total:.0f}"),
        BarColumn(),
        TextColumn("best return {task.fields[ret]:>9.2f}"),
        TextColumn("{task.fields[rate]:>7.0f} rollouts/s"),
        TimeElapsedColumn(),
        console=console,
        disable=quiet,
        transient=False,
    ) as bar:
        job = bar.add_task("plan", total=request.max_steps or 0, ret=0.0, rate=0.0)

        def on_progress(p: MPCProgress) -> None:
            bar.update(job, completed=p.step, total=p.max_steps, ret=p.best_return,
                       rate=p.rollouts_per_s)

        result = plan_task(request, progress=on_progress)
    path = save_plan(result.plan, output or default_plan_path(task, seed))
    meta = result.plan.metadata
    verdict = "[green]succeeded[/]" if result.plan.success else "[red]did not succeed[/]"
    console.print(
        f"{verdict} after {result.plan.num_steps} steps in {meta['wall_time_s']:.1f} s "
        f"({result.physics_steps_per_s:,.0f} physics steps/s); plan written to {path}"
    )
    if not result.plan.success:
        raise typer.Exit(code=1)
