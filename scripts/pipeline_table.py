"""The docs/results.md section 1 table from a pipeline experiment's results CSV.

Usage: python scripts/pipeline_table.py RESULTS.csv [--task T ...]

One row per task: twin success, validated, FR3 success with its 95 % Wilson interval, task solved
on the FR3, the exported arm motion's duration over the twin plan's (median and largest, from each
episode's export manifest, where its artifacts directory still exists), the TCP tracking, the
median planning time and the FR3 failures per seed.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from pathlib import Path

from franka_icem.stats import wilson_interval


def _ratio(artifacts: str) -> float | None:
    if not artifacts:
        return None
    for manifest in Path(artifacts).glob("*.manifest.json"):
        timing = json.loads(manifest.read_text()).get("timing") or {}
        if "ratio" in timing:
            return float(timing["ratio"])
    return None


def _failure(row: dict[str, str]) -> str | None:
    if row["fr3_success"] == "true":
        return None
    if row["success"] != "true":
        return f"s{row['seed']}: twin: not solved"
    if row["validated"] != "true":
        why = row["validation_violations"] or row["export_error"].split("(use force")[0]
        return f"s{row['seed']}: {why.strip()[:100]}"
    return f"s{row['seed']}: {row['fr3_reasons'][:100]}"


def table(rows: list[dict[str, str]], tasks: list[str]) -> str:
    lines = ["| task | planner (reward) | seeds | twin success | validated | FR3 success | FR3 95 % CI | "
             "task solved on the FR3 | arm / twin duration (median, max) | TCP tracking median / max [mm] | "
             "median planning [s] | FR3 failures |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for task in tasks:
        sel = sorted((r for r in rows if r["task"] == task), key=lambda r: int(r["seed"]))
        if not sel:
            continue
        n = len(sel)
        count = {k: sum(r[k] == "true" for r in sel) for k in ("success", "validated", "fr3_success",
                                                                 "fr3_task_success")}
        lo, hi = wilson_interval(count["fr3_success"], n)
        ratios = [x for x in (_ratio(r["artifacts"]) for r in sel) if x is not None]
        ratio = f"{statistics.median(ratios):.2f}, {max(ratios):.2f}" if ratios else "-"
        tracked = [r for r in sel if r["tcp_tracking_median_m"] not in ("", "nan")]
        tracking = (f"{1e3 * statistics.median(float(r['tcp_tracking_median_m']) for r in tracked):.2f} / "
                    f"{1e3 * max(float(r['tcp_tracking_max_m']) for r in tracked):.2f}") if tracked else "-"
        planning = statistics.median(float(r["planning_time_s"]) for r in sel)
        failures = "; ".join(f for f in (_failure(r) for r in sel) if f) or "-"
        label = f"{sel[0]['label'].split(' (')[0]} ({sel[0]['reward']})"
        lines.append(f"| {task} | {label} | {n} | {count['success']}/{n} | {count['validated']}/{n} | "
                     f"**{count['fr3_success']}/{n}** | [{100 * lo:.0f}%, {100 * hi:.0f}%] | "
                     f"{count['fr3_task_success']}/{n} | {ratio} | {tracking} | {planning:.1f} | "
                     f"{failures} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--task", action="append", help="tasks in this order (default: as they appear)")
    args = parser.parse_args()
    with args.results.open(newline="") as f:
        rows = list(csv.DictReader(f))
    tasks = args.task or list(dict.fromkeys(r["task"] for r in rows))
    print(table(rows, tasks))


if __name__ == "__main__":
    main()
