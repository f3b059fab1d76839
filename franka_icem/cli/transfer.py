"""``franka-icem transfer build`` and ``franka-icem transfer-score``."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from franka_icem.cli._app import app, console, handle_errors
from franka_icem.errors import ConfigError
from franka_icem.paths import trajectories_dir
from franka_icem.tasks import TASK_NAMES, check_task_name

transfer_app = typer.Typer(help="Build the upstream transfer libraries iCEM+TL loads.", no_args_is_help=True)
app.add_typer(transfer_app, name="transfer")


@transfer_app.command("build")
@handle_errors
def build(
    task: str = typer.Option(..., "--task", "-t", help=f"Upstream task: {', '.join(TASK_NAMES)}."),
    seed: int = typer.Option(0, "--seed", help="Episode and planner seed (same seed, same library)."),
    planner: str = typer.Option("icem", "--planner", help="Planner that solves the upstream task."),
    reward: str | None = typer.Option(None, "--reward", help="Reward kind (default: the task's)."),
    elites: int = typer.Option(20, "--elites", help="Elite set size recorded per step."),
    max_steps: int | None = typer.Option(None, "--max-steps", help="Episode limit [control steps]."),
    twin: Path | None = typer.Option(None, "--twin", help="Upstream twin description (TOML)."),
    output: Path | None = typer.Option(
        None, "-o", "--output", help="Library file (default trajectories/transfer/<task>.npz)."
    ),
    allow_failure: bool = typer.Option(
        False, "--allow-failure", help="Write the library even if the upstream run failed."
    ),
) -> None:
    """Solve an upstream task and save its per-step elites and sampling distributions."""
    from franka_icem.plan_task import TASK_DEFAULTS, TaskPlanConfig, plan_task
    from franka_icem.planners import save_transfer_library

    if task.startswith("fetch_"):
        _build_fetch(task, seed, planner, reward, elites, max_steps, output, allow_failure)
        return
    check_task_name(task)
    config = TASK_DEFAULTS[task].config.replace(elites=elites)
    request = TaskPlanConfig(task=task, planner=planner, reward=reward, config=config, seed=seed,
                             twin=twin, max_steps=max_steps, record_transfer=True)
    with console.status(f"solving {task} (seed {seed}) with {planner} ..."):
        result = plan_task(request)
    if not result.plan.success and not allow_failure:
        raise ConfigError(
            f"the upstream {task} run (seed {seed}) did not succeed in {result.plan.num_steps} "
            "steps; try another --seed or pass --allow-failure"
        )
    assert result.library is not None
    path = output or trajectories_dir() / "transfer" / f"{task}.npz"
    save_transfer_library(result.library, path)
    console.print(
        f"library of {result.library.num_steps} steps x {result.library.elites.shape[1]} elites "
        f"({'solved' if result.plan.success else 'NOT solved'}) written to {escape(str(path))}"
    )


def _build_fetch(task: str, seed: int, planner: str, reward: str | None, elites: int,
                 max_steps: int | None, output: Path | None, allow_failure: bool) -> None:
    """``transfer build`` for a Fetch task (``fetch_push``: the upstream of iCEM+TL on Slide)."""
    from franka_icem.fetch import FetchPlanConfig, plan_fetch
    from franka_icem.planners import PlannerConfig, save_transfer_library

    request = FetchPlanConfig(task=task, planner=planner, reward=reward or "dense",
                              config=PlannerConfig(elites=elites), seed=seed, max_steps=max_steps or 50,
                              stop_on_success=True, record_transfer=True)
    with console.status(f"solving {task} (seed {seed}) with {planner} ..."):
        result = plan_fetch(request)
    if not result.success and not allow_failure:
        raise ConfigError(f"the upstream {task} run (seed {seed}) did not succeed in "
                          f"{len(result.actions)} steps; try another --seed or pass --allow-failure")
    assert result.library is not None
    path = output or trajectories_dir() / "transfer" / f"{task}.npz"
    save_transfer_library(result.library, path)
    console.print(f"library of {result.library.num_steps} steps x {result.library.elites.shape[1]} elites "
                  f"({'solved' if result.success else 'NOT solved'}) written to {escape(str(path))}")


@app.command("transfer-score")
@handle_errors
def transfer_score_cmd(
    downstream: str = typer.Option(..., "--downstream", "-d", help="Downstream task."),
    upstream: list[str] = typer.Option(
        [], "--upstream", "-u",
        help="Upstream library (task name or .npz path); repeat to rank several. Default: all found.",
    ),
    seeds: int = typer.Option(5, "--seeds", help="Number of downstream seeds (0 .. N-1)."),
    reward: str | None = typer.Option(None, "--reward", help="Downstream reward kind."),
    steps: int = typer.Option(
        0, "--upstream-steps", help="Upstream steps whose elite sets form E_U (0: every step)."
    ),
) -> None:
    """Rank upstream tasks for a downstream task by the paper's dR(U -> D) (higher helps more)."""
    from franka_icem.planners import load_transfer_library, resolve_transfer_library
    from franka_icem.planners.transfer import library_search_path
    from franka_icem.transfer_score import transfer_score

    check_task_name(downstream)
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")
    names = list(upstream)
    if not names:
        found = {p.stem for d in library_search_path() if d.is_dir() for p in d.glob("*.npz")}
        names = sorted(found)
        if not names:
            raise ConfigError("no transfer libraries found; build one with `franka-icem transfer build`")
    scores = []
    for name in names:
        lib = load_transfer_library(resolve_transfer_library(name))
        with console.status(f"scoring {lib.task} -> {downstream} ..."):
            scores.append(transfer_score(lib, downstream, range(seeds), reward=reward,
                                         upstream_steps=steps))
    scores.sort(key=lambda s: s.mean, reverse=True)
    table = Table(title=f"dR(U -> {downstream}) over {seeds} seeds, reward {scores[0].reward}")
    for col in ("rank", "upstream", "dR mean", "dR std", "E[R_D] upstream elites", "E[R_D] baseline"):
        table.add_column(col, justify="right")
    for i, s in enumerate(scores, 1):
        table.add_row(str(i), s.upstream, f"{s.mean:+.3f}", f"{s.std:.3f}",
                      f"{s.upstream_return.mean():.3f}", f"{s.baseline_return.mean():.3f}")
    console.print(table)
