"""``franka-icem plan``: MPC in the digital twin, writing a CartesianPlan."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from franka_icem.cartesian_plan import save_plan
from franka_icem.cli._app import app, console, handle_errors
from franka_icem.cli._planner_options import (
    ElitesOption,
    HorizonOption,
    IterationsOption,
    MaxStepsOption,
    PlannerConfigOption,
    PlannerOption,
    RewardOption,
    RobustOption,
    SamplesOption,
    SeedOption,
    SetOption,
    TaskOption,
    ThreadsOption,
    TransferOption,
    TwinOption,
    planning_request,
)
from franka_icem.paths import trajectories_dir
from franka_icem.planners import MPCProgress


def default_plan_path(task: str, seed: int) -> Path:
    """``trajectories/<task>_seed<S>_<timestamp>.plan.json``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return trajectories_dir() / f"{task}_seed{seed}_{stamp}.plan.json"


@app.command()
@handle_errors
def plan(
    task: TaskOption,
    planner: PlannerOption = None,
    transfer_from: TransferOption = None,
    reward: RewardOption = None,
    samples: SamplesOption = None,
    robust: RobustOption = None,
    elites: ElitesOption = None,
    horizon: HorizonOption = None,
    iterations: IterationsOption = None,
    momentum: Annotated[float | None, typer.Option("--momentum", help="Momentum alpha in [0, 1).")] = None,
    init_std: Annotated[float | None, typer.Option(
        "--init-std", help="Initial std (fraction of the half action range).")] = None,
    beta: Annotated[float | None, typer.Option("--beta", help="Colored-noise exponent (0 = white).")] = None,
    gamma: Annotated[float | None, typer.Option("--gamma", help="Population decay factor (>= 1).")] = None,
    threads: ThreadsOption = None,
    planner_config: PlannerConfigOption = None,
    settings: SetOption = None,
    max_steps: MaxStepsOption = None,
    seed: SeedOption = 0,
    twin: TwinOption = None,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Plan file (default trajectories/<task>_seed<S>_<time>.plan.json).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Plan a task in its digital twin by MPC until success or the episode limit.

    Writes a CartesianPlan (TCP path + gripper commands per control step in the FR3 base frame).
    Exits 1 when the task was not solved (the plan is still written, marked as failed).
    """
    from franka_icem.io_utils import check_output_file
    from franka_icem.plan_task import plan_task

    if output is not None:
        check_output_file(output, "plan file")  # before minutes of planning, not after
    request = planning_request(
        task, planner, transfer_from, reward, planner_config, settings, seed, twin, max_steps,
        samples=samples, robust_trials=robust, elites=elites, horizon=horizon, iterations=iterations,
        momentum=momentum,
        init_std=init_std, noise_beta=beta, population_decay=gamma, threads=threads,
    )
    console.print(
        f"[bold]plan[/] {task} (seed {seed}) with [cyan]{request.planner}[/], reward "
        f"{escape(str(request.reward))}"
        + (f", transfer from {escape(request.transfer_from)}" if request.transfer_from else "")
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
        f"({result.physics_steps_per_s:,.0f} physics steps/s); plan written to {escape(str(path))}"
    )
    source = meta.get("transfer") or {}
    if source.get("kind") == "matched":
        how = "built now" if source["built"] else "from the cache"
        solved = "solved" if source["upstream_success"] else "NOT solved (its elites used anyway)"
        console.print(f"matched transfer library ({how}, upstream {solved}): "
                      f"{escape(source['library'])}")
    robust = meta.get("robust")
    if robust:
        console.print(f"robust planning: the plan solves the task in {robust['worlds_solved']} of "
                      f"{robust['worlds']} scenario worlds (objects moved ~1 mm at the start, run open loop)")
    if not result.plan.success:
        raise typer.Exit(code=1)
