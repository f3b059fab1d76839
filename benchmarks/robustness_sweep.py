"""Robustness of a pipeline sweep's trajectories: `franka-icem robustness` on every exported file.

Reads one or more results CSVs of `franka-icem experiment` in pipeline mode (their `artifacts`
column names each episode's directory with its plan, trajectory and manifest), scores every
exported trajectory on N tables drawn from its twin's [robustness] envelope and appends one row
per trajectory to the output CSV (resumable: trajectories already there are skipped). Also
scores, with --scripted TASK, the scripted policy's twin plan of TASK seed S (a stand-in where a
task has no planned trajectory).

    python benchmarks/robustness_sweep.py docs/results/pipeline_all_tasks.csv \
        -o docs/results/robustness.csv --trials 20 --workers 2
    python benchmarks/robustness_sweep.py --summary docs/results/robustness.csv

The score is not written into the sweep's manifests (--no-record); the row keeps it. The summary
pools the trials of all trajectories of a task (and of those that passed the plain FR3 replay)
with Wilson intervals.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

FIELDS = ["key", "source", "task", "seed", "episode_id", "label", "robust_trials", "fr3_success",
          "trajectory", "trials", "successes", "score", "wilson_lo", "wilson_hi", "failures_json",
          "worst_trial", "worst_kinds", "median_error_ratio", "max_error_ratio", "wall_time_s", "workers",
          "envelope_json", "git_commit", "host", "finished_at"]


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def _latest(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    best: dict[tuple[str, str], dict[str, str]] = {}
    for r in rows:  # the last row of a (task, seed, label) wins: reruns append
        best[(r["task"], r["seed"], r.get("label", ""))] = r
    return list(best.values())


def _jobs(results: list[Path], scripted: list[str], scripted_seed: int) -> list[dict[str, str]]:
    jobs = []
    for path in results:
        with path.open(newline="") as f:
            rows = _latest(list(csv.DictReader(f)))
        for r in rows:
            art = Path(r.get("artifacts") or "")
            trajs = sorted(art.glob(f"{r['task']}_seed{r['seed']}*.csv")) if art.is_dir() else []
            trajs = [t for t in trajs if not t.name.endswith(".manifest.json")]
            if not trajs:
                continue
            cfg = json.loads(r.get("config_json") or "{}")
            robust = (cfg.get("planner_config") or {}).get("robust_trials", 1)
            jobs.append({"key": r["episode_id"], "source": str(path), "task": r["task"], "seed": r["seed"],
                         "episode_id": r["episode_id"], "label": r.get("label", ""),
                         "robust_trials": str(robust), "fr3_success": r.get("fr3_success", ""),
                         "trajectory": str(trajs[0])})
    for task in scripted:
        jobs.append({"key": f"scripted:{task}:{scripted_seed}", "source": "scripted policy", "task": task,
                     "seed": str(scripted_seed), "episode_id": "", "label": "scripted policy",
                     "robust_trials": "", "fr3_success": "", "trajectory": ""})
    return jobs


def _score(job: dict[str, str], trials: int, seed: int, workers: int):  # type: ignore[no-untyped-def]
    from franka_icem.replay import replay_trajectory
    from franka_icem.robustness import score_file, score_robustness

    if job["trajectory"]:
        return score_file(job["trajectory"], trials=trials, seed=seed, workers=workers)
    from franka_icem.twin import default_twin
    from tests import replay_cases as rc

    plan = rc.scripted_twin_plan(job["task"], int(job["seed"]))
    traj = rc.trajectory(plan)
    twin = default_twin(job["task"])
    job["fr3_success"] = str(replay_trajectory(traj, plan, twin).passed).lower()
    return score_robustness(traj, plan, twin, trials=trials, seed=seed, workers=workers)


def run(args: argparse.Namespace) -> None:
    out = Path(args.output)
    done: set[str] = set()
    if out.is_file():
        with out.open(newline="") as f:
            done = {r["key"] for r in csv.DictReader(f)}
    jobs = [j for j in _jobs([Path(p) for p in args.results], args.scripted, args.scripted_seed)
            if j["key"] not in done and (not args.task or j["task"] in args.task)]
    print(f"{len(jobs)} trajectories to score ({len(done)} already in {out}), {args.trials} trials each, "
          f"{args.workers} worker(s)", flush=True)
    commit, host = _commit(), f"{platform.node()} ({os.cpu_count()} cores)"
    new = not out.is_file()
    with out.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            writer.writeheader()
        for k, job in enumerate(jobs):
            t0 = time.perf_counter()
            try:
                rep = _score(job, args.trials, args.seed, args.workers)
            except Exception as exc:  # a file that no longer replays: say so, go on
                print(f"[{k + 1}/{len(jobs)}] {job['task']} seed {job['seed']}: {type(exc).__name__}: {exc}",
                      flush=True)
                continue
            lo, hi = rep.interval
            ratios = sorted(r.error_ratio for r in rep.results)
            worst = rep.worst
            writer.writerow({**job, "trials": rep.trials, "successes": rep.successes,
                             "score": f"{rep.rate:.4f}",
                             "wilson_lo": f"{lo:.4f}", "wilson_hi": f"{hi:.4f}",
                             "failures_json": json.dumps(rep.failures),
                             "worst_trial": "" if worst is None else worst.trial,
                             "worst_kinds": "" if worst is None else ",".join(worst.kinds),
                             "median_error_ratio": f"{ratios[len(ratios) // 2]:.4f}",
                             "max_error_ratio": f"{ratios[-1]:.4f}",
                             "wall_time_s": f"{time.perf_counter() - t0:.1f}", "workers": rep.workers,
                             "envelope_json": json.dumps(rep.envelope.to_dict()), "git_commit": commit,
                             "host": host, "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
            f.flush()
            print(f"[{k + 1}/{len(jobs)}] {job['task']} seed {job['seed']} ({job['label']}): "
                  f"{rep.successes}/{rep.trials}, failures {rep.failures}, {time.perf_counter() - t0:.0f} s",
                  flush=True)


def summary(path: Path) -> None:
    from franka_icem.stats import wilson_interval

    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    groups: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        k = r["robust_trials"]
        groups[(r["task"], r["label"] + (f", K = {k}" if k else ""))].append(r)
    print("| task | trajectories | trials passed (all) | 95 % interval | trials passed (FR3-replay "
          "successes) | 95 % interval | trajectories >= 90 % | failures by cause | compute |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (task, label), rs in sorted(groups.items()):
        n = sum(int(r["trials"]) for r in rs)
        k = sum(int(r["successes"]) for r in rs)
        good = [r for r in rs if r["fr3_success"] == "true"]
        ng = sum(int(r["trials"]) for r in good)
        kg = sum(int(r["successes"]) for r in good)
        causes: dict[str, int] = defaultdict(int)
        for r in rs:
            for kind, c in json.loads(r["failures_json"]).items():
                causes[kind] += c
        lo, hi = wilson_interval(k, n)
        glo, ghi = wilson_interval(kg, ng) if ng else (float("nan"), float("nan"))
        high = sum(float(r["score"]) >= 0.9 for r in rs)
        wall = sum(float(r["wall_time_s"]) for r in rs)
        cause = ", ".join(f"{c} {v}" for c, v in sorted(causes.items(), key=lambda x: -x[1])) or "-"
        passed = f"{kg}/{ng} = {kg / ng:.0%} | {glo:.0%}-{ghi:.0%}" if ng else "- | -"
        print(f"| {task} ({label}) | {len(rs)} | {k}/{n} = {k / n:.0%} | {lo:.0%}-{hi:.0%} | {passed} | "
              f"{high}/{len(rs)} | {cause} | {wall / 60:.1f} min |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", nargs="*", help="results CSVs of pipeline-mode experiments")
    p.add_argument("-o", "--output", default="docs/results/robustness.csv", help="output CSV (appended)")
    p.add_argument("--trials", type=int, default=20, help="tables per trajectory")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws")
    p.add_argument("--workers", type=int, default=1, help="worker processes per trajectory")
    p.add_argument("--task", action="append", help="only these tasks (repeatable)")
    p.add_argument("--scripted", action="append", default=[], help="also score TASK's scripted twin plan")
    p.add_argument("--scripted-seed", type=int, default=0, help="episode seed of the scripted plans")
    p.add_argument("--summary", metavar="CSV", help="print the markdown summary of an output CSV and stop")
    args = p.parse_args()
    if args.summary:
        summary(Path(args.summary))
        return
    run(args)


if __name__ == "__main__":
    main()
