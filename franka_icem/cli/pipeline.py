"""``franka-icem pipeline``: plan -> export -> validate -> replay, with one summary."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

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
from franka_icem.errors import ConfigError
from franka_icem.paths import trajectories_dir
from franka_icem.planners import MPCProgress

if TYPE_CHECKING:
    from franka_icem.pipeline import PipelineResult

FORMATS = ("csv", "libfranka", "ros2", "json")


@app.command()
@handle_errors
def pipeline(
    task: TaskOption,
    seed: SeedOption = 0,
    planner: PlannerOption = None,
    transfer_from: TransferOption = None,
    reward: RewardOption = None,
    samples: SamplesOption = None,
    robust: RobustOption = None,
    elites: ElitesOption = None,
    horizon: HorizonOption = None,
    iterations: IterationsOption = None,
    threads: ThreadsOption = None,
    planner_config: PlannerConfigOption = None,
    settings: SetOption = None,
    max_steps: MaxStepsOption = None,
    twin: TwinOption = None,
    fmt: str = typer.Option("csv", "--format", help=f"Export format: {', '.join(FORMATS)}."),
    out_dir: Path | None = typer.Option(
        None, "--out-dir", "-o", help="Directory for every file written (default: trajectories/)."
    ),
    video: bool = typer.Option(True, "--video/--no-video", help="Render the FR3 replay as MP4."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write replay plots (PNG)."),
    attempts: int = typer.Option(
        3, "--attempts", min=1,
        help="Plans to try for the same episode (planner seeds SEED, SEED+1, ...) until one "
             "succeeds on the FR3 replay; 1 reports the first plan as it is.",
    ),
    robustness: int = typer.Option(
        0, "--robustness", min=0,
        help="Also score the trajectory that passed the FR3 replay on this many perturbed tables "
             "(franka-icem robustness; 0 = no score). The score goes into the export manifest.",
    ),
    min_robustness: float | None = typer.Option(
        None, "--min-robustness", min=0.0, max=1.0,
        help="With --robustness: an attempt whose score (success rate, 0-1) is below this fails, "
             "and the next attempt plans again.",
    ),
    robustness_workers: int = typer.Option(
        0, "--robustness-workers", min=0,
        help="Worker processes of the robustness trials (0 = one per core).",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Plan a task in the twin, export a validated 1 kHz FR3 trajectory and replay it on the
    7-DoF FR3 in the same scene; exit 0 only if the task succeeds on the FR3 replay (and, with
    --min-robustness, its robustness score reaches that)."""
    from franka_icem.pipeline import PipelineConfig, run_pipeline

    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r}; valid: {', '.join(FORMATS)}")
    if min_robustness is not None and robustness == 0:
        raise ConfigError(f"--min-robustness {min_robustness:g} needs --robustness N "
                          "(N >= 1 trials to score)")
    request = planning_request(
        task, planner, transfer_from, reward, planner_config, settings, seed, twin, max_steps,
        samples=samples, robust_trials=robust, elites=elites, horizon=horizon, iterations=iterations,
        threads=threads,
    )
    out = out_dir or trajectories_dir()
    console.print(
        f"[bold]pipeline[/] {task} (seed {seed}): plan with [cyan]{request.planner}[/] "
        f"({escape(str(request.reward))} reward) -> export {fmt} -> validate -> replay on the FR3"
    )
    with Progress(
        TextColumn("{task.description:8s}"),
        TextColumn("step {task.completed:>4.0f}/{task.total:.0f}"),
        BarColumn(),
        TextColumn("best return {task.fields[ret]:>9.2f}"),
        TimeElapsedColumn(),
        console=console,
        disable=quiet,
    ) as bar:
        job = bar.add_task("plan", total=request.max_steps or 0, ret=0.0)

        def on_progress(p: MPCProgress) -> None:
            bar.update(job, completed=p.step, total=p.max_steps, ret=p.best_return)

        def on_stage(name: str) -> None:
            if name.startswith("attempt"):
                bar.reset(job, description="plan")
                console.print(f"[yellow]{escape(name)}[/]: the previous plan failed; planning again "
                              "for the same episode")
            elif name != "plan":
                bar.update(job, description=name)

        config = PipelineConfig(out_dir=out, fmt=fmt, video=video, plots=plots, attempts=attempts,
                                robustness=robustness, min_robustness=min_robustness,
                                robustness_workers=robustness_workers)
        result = run_pipeline(request, config, progress=on_progress, stage=on_stage)

    _print_summary(result, task, seed, attempts)
    if result.passed:
        which = f" (attempt {result.attempt} of {attempts})" if attempts > 1 else ""
        console.print(f"[bold green]{task} succeeded on the FR3 replay{which}[/]")
        return
    tried = f" (all {attempts} attempts)" if attempts > 1 else ""
    console.print(f"[bold red]{task} failed at {result.failed_stage}{tried}[/]")
    raise typer.Exit(code=1)


def _print_summary(result: PipelineResult, task: str, seed: int, attempts: int) -> None:
    """One table row per stage: the twin, validation, the FR3 replay (with its reasons) and the
    files written."""
    plan = result.plan.plan
    title = f"{task}, seed {seed}" + (f", attempt {result.attempt} of {attempts}" if attempts > 1 else "")
    table = Table(title=title, show_header=False)
    table.add_column("stage")
    table.add_column("result")
    for line in result.earlier:
        table.add_row("earlier attempt", f"[yellow]{escape(line)}[/]")

    def ok(flag: bool) -> str:
        return "[green]yes[/]" if flag else "[red]no[/]"

    table.add_row("success in the twin", f"{ok(plan.success)} ({plan.num_steps} steps, "
                  f"{plan.metadata['wall_time_s']:.1f} s planning)")
    robust = plan.metadata.get("robust")
    if robust:
        table.add_row("scenario worlds solved", f"{robust['worlds_solved']} of {robust['worlds']} (robust "
                      f"planning, objects moved ~1 mm at the start, run open loop)")
    if result.export_error is not None:
        table.add_row("validation", f"[red]no[/]: {escape(result.export_error)}")
    elif result.export is not None:
        rep = result.export.report
        table.add_row("validation", f"{ok(rep.passed)} ({len(rep.violations)} violations, "
                      f"{len(rep.warnings)} warnings)")
    if result.replay is not None:
        replay = result.replay
        errs = ", ".join(f"{1e3 * e:.1f} mm" for e in replay.object_errors)
        table.add_row("success on the FR3 replay", f"{ok(replay.passed)} (object errors {errs})")
        for reason in replay.reasons:
            table.add_row("", f"[red]-[/] {escape(reason)}")
    if result.robustness is not None:
        rob = result.robustness
        lo, hi = rob.interval
        causes = ", ".join(f"{k} {n}" for k, n in rob.failures.items())
        bound = f"; needed {result.min_robustness:.0%}" if result.min_robustness is not None else ""
        causes = f"; failures: {causes}" if causes else ""
        table.add_row("robustness", f"{ok(result.robust_enough)} {rob.successes}/{rob.trials} perturbed "
                      f"tables succeed ({lo:.0%}-{hi:.0%}){bound}{causes}")
    table.add_row("files", "\n".join(escape(str(p)) for p in result.files))
    console.print(table)
