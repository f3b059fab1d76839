"""Wall time of ``franka-icem plan --task stack`` over seeds, and the FR3 success of those plans.

For each seed, one after the other (nothing else should run on the machine), this runs the
command a user runs, ``franka-icem plan --task stack --seed S``, as a fresh process and times it
from start to exit (imports, model compile, planning and writing the plan), then exports the plan
(``franka-icem export --plan``) and replays it on the FR3 (``franka-icem replay --json``), so the
speed of a planner setting is always reported with what its plans do on the FR3.

Run the same seeds against two source trees back to back to compare before and after a change::

    python benchmarks/stack_plan_time.py --label before --source /tmp/old-checkout -o before.json
    python benchmarks/stack_plan_time.py --label after -o after.json
    python benchmarks/stack_plan_time.py --compare before.json after.json

``--source DIR`` runs ``python -m franka_icem`` with DIR first on PYTHONPATH (a checkout of
another commit); extra arguments after ``--`` go to ``franka-icem plan`` (e.g. ``-- --twin
scenes/stack.toml --iterations 2``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _cli(source: Path | None) -> tuple[list[str], dict[str, str], Path]:
    """The command, its environment and its working directory: ``python -m`` puts the working
    directory first on ``sys.path``, so the CLI runs in the source tree it is to import."""
    env = dict(os.environ)
    root = (source or REPO).resolve()
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    return [sys.executable, "-m", "franka_icem"], env, root


def _imported(cli: list[str], env: dict[str, str], cwd: Path) -> str:
    """Where the CLI's ``franka_icem`` comes from (the check that ``--source`` took effect)."""
    done = subprocess.run([cli[0], "-c", "import franka_icem; print(franka_icem.__file__)"], env=env, cwd=cwd,
                          capture_output=True, text=True)
    return done.stdout.strip()


def run_seed(seed: int, task: str, out: Path, source: Path | None, plan_args: list[str],
             threads: int) -> dict[str, object]:
    cli, env, cwd = _cli(source)
    plan = out / f"{task}_seed{seed}.plan.json"
    t0 = time.perf_counter()
    command = [*cli, "plan", "--task", task, "--seed", str(seed), "--threads", str(threads), "-q",
               "-o", str(plan), *plan_args]
    done = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    row: dict[str, object] = {"seed": seed, "plan_wall_s": wall, "twin_success": done.returncode == 0,
                              "imported": _imported(cli, env, cwd)}
    if not plan.exists():
        row["error"] = done.stderr[-500:]
        return row
    meta = json.loads(plan.read_text())["metadata"]
    row.update(steps=meta["steps"], planning_time_s=meta["planning_time_s"],
               physics_steps=meta["physics_steps"])
    if done.returncode != 0:
        return row
    twin = meta["twin_file"]
    if twin.endswith("(default)"):  # the source tree's own scene
        twin = str(cwd / "scenes" / f"{task}.toml")
    csv = out / f"{task}_seed{seed}.csv"
    exported = subprocess.run([*cli, "export", "--plan", str(plan), "-o", str(csv), "--twin", twin],
                              env=env, cwd=cwd, capture_output=True, text=True)
    row["validated"] = exported.returncode == 0
    if exported.returncode != 0:
        row["error"] = exported.stdout[-300:] + exported.stderr[-300:]
        return row
    replayed = subprocess.run([*cli, "replay", str(csv), "--plan", str(plan), "--json"],
                              env=env, cwd=cwd, capture_output=True, text=True)
    try:
        report = json.loads(replayed.stdout)
    except json.JSONDecodeError:
        row["error"] = replayed.stderr[-500:]
        return row
    row["fr3_success"] = replayed.returncode == 0
    row["fr3_reasons"] = report.get("reasons", report.get("failures", []))
    return row


def summary(rows: list[dict[str, object]]) -> dict[str, object]:
    walls = [float(r["plan_wall_s"]) for r in rows]  # type: ignore[arg-type]
    return {
        "seeds": len(rows),
        "plan_wall_median_s": statistics.median(walls),
        "plan_wall_max_s": max(walls),
        "twin_success": sum(bool(r.get("twin_success")) for r in rows),
        "fr3_success": sum(bool(r.get("fr3_success")) for r in rows),
        "steps_median": statistics.median(int(r.get("steps", 0)) for r in rows),  # type: ignore[call-overload]
        "physics_steps_median": statistics.median(int(r.get("physics_steps", 0)) for r in rows),  # type: ignore[call-overload]
    }


def compare(files: list[Path]) -> None:
    print("| run | seeds | median plan wall [s] | max [s] | median steps | median physics steps | twin "
          "| FR3 |")
    print("|---|---|---|---|---|---|---|---|")
    for f in files:
        data = json.loads(f.read_text())
        s = data["summary"]
        n = s["seeds"]
        print(f"| {data['label']} | {n} | {s['plan_wall_median_s']:.1f} | {s['plan_wall_max_s']:.1f} | "
              f"{s['steps_median']:g} | {s['physics_steps_median'] / 1e6:.2f} M | {s['twin_success']}/{n} | "
              f"{s['fr3_success']}/{n} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="stack")
    parser.add_argument("--seeds", default="0-9", help="'0-9' or '0,3,5'")
    parser.add_argument("--threads", type=int, default=2, help="physics threads of the plan command")
    parser.add_argument("--source", type=Path, help="run the CLI from this source tree (another commit)")
    parser.add_argument("--label", default="current")
    parser.add_argument("-o", "--output", type=Path, help="results JSON")
    parser.add_argument("--keep", type=Path, help="keep the plans and trajectories in this directory")
    parser.add_argument("--compare", nargs="+", type=Path, help="print a table of earlier results files")
    args, plan_args = parser.parse_known_args()
    plan_args = [a for a in plan_args if a != "--"]
    if args.compare:
        compare(args.compare)
        return
    if "-" in args.seeds:
        lo, hi = (int(x) for x in args.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(x) for x in args.seeds.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        for seed in seeds:
            row = run_seed(seed, args.task, out, args.source, plan_args, args.threads)
            rows.append(row)
            print(json.dumps(row), flush=True)
    result = {"label": args.label, "task": args.task, "plan_args": plan_args, "threads": args.threads,
              "source": str(args.source) if args.source else None, "rows": rows, "summary": summary(rows),
              "host_cpus": os.cpu_count()}
    print(json.dumps(result["summary"]))
    if args.output:
        args.output.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
