"""``franka-icem experiment`` and ``franka-icem report``: run a grid of episodes into a resumable
results file, and aggregate a results file into tables and figures."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from franka_icem.cli._app import app, console, err_console, handle_errors
from franka_icem.errors import ConfigError
from franka_icem.planners import PLANNER_NAMES
from franka_icem.tasks import TASK_NAMES

if TYPE_CHECKING:
    from franka_icem.experiments.options import PreparedExperiment


def _split_str(values: list[str] | None) -> list[str] | None:
    """Repeated options and comma-separated lists: ``--task push --task slide,stack``."""
    if not values:
        return None
    out = [v.strip() for item in values for v in item.split(",") if v.strip()]
    return out or None


@app.command()
@handle_errors
def experiment(
    output: Annotated[Path, typer.Option(
        "-o", "--output", help="Results file (CSV). An existing one is resumed: episodes already in it "
                               "are skipped.")],
    spec: Annotated[Path | None, typer.Argument(
        help="Experiment file (TOML; see docs/experiments.md). Without one, the grid comes from the "
             "options (--task at least).")] = None,
    task: Annotated[list[str] | None, typer.Option(
        "--task", "-t", help=f"Task(s), repeatable or comma-separated: {', '.join(TASK_NAMES)}.")] = None,
    planner: Annotated[list[str] | None, typer.Option(
        "--planner", "-p", help=f"Planner(s): {', '.join(PLANNER_NAMES)} (default: the task's).")] = None,
    reward: Annotated[list[str] | None, typer.Option(
        "--reward", help="Reward kind(s), e.g. dense, staged, redesigned (default: the task's).")] = None,
    transfer_from: Annotated[list[str] | None, typer.Option(
        "--transfer-from", help="Upstream library/libraries for icem-tl: task names, .npz paths or "
                                 "matched:<upstream> (solved on each episode's own scene).")] = None,
    samples: Annotated[list[int] | None, typer.Option(
        "--samples", help="Population size(s) N, repeatable.")] = None,
    elites: Annotated[list[int] | None, typer.Option(
        "--elites", help="Elite set size(s) K, repeatable.")] = None,
    horizon: Annotated[list[int] | None, typer.Option(
        "--horizon", help="Planning horizon(s) [control steps], repeatable.")] = None,
    iterations: Annotated[list[int] | None, typer.Option(
        "--iterations", help="CEM iterations per step, repeatable.")] = None,
    max_steps: Annotated[list[int] | None, typer.Option(
        "--max-steps", help="Episode limit(s) [control steps], repeatable (default: the file's, else the "
                            "task's; stack's is 1000).")] = None,
    seeds: Annotated[str | None, typer.Option(
        "--seeds", help="Seeds: '0-9', '0-4,7' or '3' (default: the file's, else 0).")] = None,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", help="Planner setting KEY=VALUE for every episode, repeatable: e.g. noise_beta=2.5, "
                      "transfer.alignment=clamp; preset=reference for the iCEM reference's "
                      "choices (docs/planners.md).")] = None,
    label: Annotated[str | None, typer.Option(
        "--label", help="Label of every cell; may use {task}, {planner}, {planner_name}, {reward}, "
                        "{transfer_from}, {samples}, {elites}, {horizon}, {iterations}, "
                        "{max_steps}.")] = None,
    mode: Annotated[str | None, typer.Option(
        "--mode", help="plan: planning in the twin only; pipeline: also export, validate and replay on "
                       "the FR3 (default: the file's, else plan).")] = None,
    name: Annotated[str | None, typer.Option(
        "--name", help="Experiment name recorded in each row (default: the file's, else the output's "
                       "stem).")] = None,
    workers: Annotated[int, typer.Option(
        "--workers", "-j", help="Episodes in parallel (0 = one per core).")] = 0,
    threads: Annotated[int, typer.Option(
        "--threads", help="Physics threads per episode (0 = cores // workers; 1 on Ray). On Ray also the "
                          "CPUs each task asks for.")] = 0,
    start_method: Annotated[str, typer.Option(
        "--start-method", help="Worker start method of the local pool: spawn or forkserver.")] = "spawn",
    ray: Annotated[bool, typer.Option(
        "--ray", help="Run the episodes as Ray tasks on a local Ray instance (pip install "
                      "'franka-icem[cluster]').")] = False,
    ray_address: Annotated[str | None, typer.Option(
        "--ray-address",
        help="Run on the Ray cluster at this address (e.g. auto or ray://head:10001).")] = None,
    artifacts_dir: Annotated[Path | None, typer.Option(
        "--artifacts-dir", help="Where pipeline episodes write their files (default: <output stem>_episodes/ "
                                "beside the results file; on a cluster a shared directory).")] = None,
    retry_errors: Annotated[bool, typer.Option(
        "--retry-errors", help="Run again the episodes whose rows are all errors.")] = False,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="List the episodes and how many are done; run nothing.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Run a grid of planning episodes (tasks x planners x settings x seeds) in parallel and append
    one row per finished episode to a results CSV.

    Rows are flushed to disk one at a time, so an interrupted run loses only the running episodes;
    running the same command again resumes (episodes are identified by a hash of their full
    configuration). Options given here replace the same key everywhere in the experiment file.
    """
    from franka_icem.experiments.options import ExperimentOptions, prepare_experiment

    options = ExperimentOptions(
        tasks=_split_str(task), planners=_split_str(planner), rewards=_split_str(reward),
        transfer_from=_split_str(transfer_from), samples=samples, elites=elites, horizon=horizon,
        iterations=iterations, max_steps=max_steps, seeds=seeds, settings=tuple(settings or ()),
        label=label, mode=mode, name=name, workers=workers, threads=threads,
        start_method=start_method, artifacts_dir=artifacts_dir, retry_errors=retry_errors, ray=ray,
        ray_address=ray_address)
    prepared = prepare_experiment(output, spec, options)
    _print_plan(prepared, output)
    if dry_run:
        _print_episodes(prepared.episodes, {e.episode_id for e in prepared.plan.pending})
        return
    if not prepared.plan.pending:
        console.print("[green]nothing to do[/]: every episode has a row")
        return
    _run_with_progress(prepared, output, quiet)


def _print_plan(prepared: PreparedExperiment, output: Path) -> None:
    """The experiment's size, what the results file already holds and where the rest runs."""
    exp, plan, config = prepared.spec, prepared.plan, prepared.config
    backend = (f"Ray cluster {config.ray_address}" if config.ray_address
               else "local Ray instance" if config.ray else f"{plan.workers} local worker(s)")
    console.print(
        f"[bold]experiment[/] {escape(exp.name)} ({exp.mode} mode): {len(prepared.episodes)} episodes, "
        f"{plan.done} already in {escape(str(output))}"
        + (f" ({plan.done_with_errors} of them errors)" if plan.done_with_errors else "")
        + f", {len(plan.pending)} to run on {backend} x {plan.threads} physics thread(s)")
    if plan.other_rows:
        console.print(f"{plan.other_rows} row(s) in the file belong to episodes outside this grid (kept)")


def _run_with_progress(prepared: PreparedExperiment, output: Path, quiet: bool) -> None:
    """Runs the pending episodes under a progress bar; exit code 130 on Ctrl-C."""
    from franka_icem.experiments.runner import run_experiment

    plan, episodes = prepared.plan, prepared.episodes
    columns = (TextColumn("{task.description}"), BarColumn(),
               TextColumn("{task.completed:.0f}/{task.total:.0f}"),
               TextColumn("grid {task.fields[grid]}"),
               TextColumn("success {task.fields[ok]}"),
               TextColumn("{task.fields[err]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    try:
        with Progress(*columns, console=console, disable=quiet) as bar:
            job = bar.add_task("episodes", total=len(plan.pending), grid=f"{plan.done}/{len(episodes)}",
                               ok="0/0", err="")

            def on_row(row: dict[str, Any], p: Any) -> None:
                bar.update(job, completed=p.finished, grid=f"{p.grid_done}/{p.grid_total}",
                           ok=f"{p.succeeded}/{p.finished}", err=f"{p.errors} errors" if p.errors else "")
                if row.get("status") != "ok":
                    err_console.print(f"[yellow]episode {row['episode_id']} ({row['task']} seed "
                                      f"{row['seed']}) raised:[/] {escape(str(row.get('error')))}")

            summary = run_experiment(episodes, output, prepared.config, on_row=on_row)
    except KeyboardInterrupt:
        err_console.print(f"[yellow]interrupted[/]: the rows written so far are in {escape(str(output))}; "
                          "run the same command again to resume")
        raise typer.Exit(code=130) from None
    console.print(
        f"[bold]done[/]: {summary.ran} episodes in {summary.wall_time_s:.1f} s, {summary.succeeded} "
        f"succeeded, {summary.errors} raised; results in {escape(str(output))}. "
        f"Aggregate with: franka-icem report {escape(str(output))} -o DIR")


def _print_episodes(episodes: Any, pending: set[str]) -> None:
    """One line per episode: status, task, seed, label, episode limit and id."""
    width = max(len(e.label) for e in episodes)
    task_width = max(len(e.task) for e in episodes)
    for e in episodes:
        status = "pending" if e.episode_id in pending else "[green]done[/]   "
        console.print(f"{status}  {e.task:<{task_width}}  seed {e.seed:<3d} {escape(e.label):<{width}}  "
                      f"T={e.max_steps:<5d} {e.episode_id}", soft_wrap=True, highlight=False)
    console.print(f"{len(episodes) - len(pending)} of {len(episodes)} done, {len(pending)} pending")


@app.command()
@handle_errors
def report(
    results: Annotated[list[Path], typer.Argument(
        help="Results file(s) written by `franka-icem experiment`; several are read together.")],
    out_dir: Annotated[Path, typer.Option(
        "-o", "--out-dir", help="Directory for report.md, aggregate.csv, comparisons.csv and the figures.")
    ] = Path("report"),
    figures: Annotated[bool, typer.Option("--figures/--no-figures", help="Draw the PNG figures.")] = True,
    parquet: Annotated[bool, typer.Option(
        "--parquet", help="Also write the rows as results.parquet (needs pyarrow; one results file only).")
    ] = False,
    baseline: Annotated[str | None, typer.Option(
        "--baseline", metavar="LABEL",
        help="Reference cell of each task's comparisons: the cell with this label, else the cell with "
             "this planner (e.g. icem), else the task's first cell. Default: each task's first cell "
             "in the report's table.")] = None,
    group_by: Annotated[str, typer.Option(
        "--group-by", metavar="experiment|task",
        help="Compare within each experiment, task and mode (experiment), or within each task "
             "across the experiments and modes of the files (task: for cells of several results "
             "files that ran the same seeds on the same scene).")] = "experiment",
    cell: Annotated[list[str] | None, typer.Option(
        "--cell", metavar="LABEL",
        help="Report only the cells with this label; repeatable. Default: every cell.")] = None,
    task: Annotated[list[str] | None, typer.Option(
        "--task", metavar="TASK",
        help="Report only the cells of this task; repeatable. Default: every task.")] = None,
) -> None:
    """Aggregate results per cell (episodes that differ only by seed): success rate, std over
    seeds, 95 % Wilson interval, mean steps and wall time; compare every cell of a task (same
    experiment and mode, or with --group-by task any cell of the task) with the task's reference
    cell (--baseline): Fisher's exact test and Newcombe's interval of the rate difference, and over
    shared seeds McNemar's exact test, the Wilcoxon signed-rank and sign tests on steps to success
    (a failure counts as max steps + 1) with the Hodges-Lehmann difference and rank-biserial r;
    write report.md, aggregate.csv, comparisons.csv and the figures whose cells the results
    contain."""
    from franka_icem.experiments.report import write_report
    from franka_icem.experiments.results import write_parquet

    if parquet and len(results) != 1:
        raise ConfigError(f"--parquet converts one results file; {len(results)} were given")
    result = write_report(results, out_dir, figures=figures, baseline=baseline, group_by=group_by,
                          labels=cell or None, tasks=task or None)
    names = ", ".join(p.name for p in results)
    table = Table(title=f"{names}: {len(result.cells)} cells")
    for col in ("task", "label", "n", "success", "95 % CI", "errors"):
        table.add_column(col)
    for c in result.cells:
        ci = "-" if c.n == 0 else f"[{100 * c.ci_low:.0f}, {100 * c.ci_high:.0f}] %"
        table.add_row(c.task, escape(c.label), str(c.n), f"{c.successes}/{c.n}", ci, str(c.errors))
    console.print(table)
    written = [result.markdown, result.aggregate_csv, result.comparisons_csv, *result.figures]
    if parquet:
        written.append(write_parquet(results[0], Path(out_dir) / "results.parquet"))
    console.print("wrote " + ", ".join(escape(str(p)) for p in written))
