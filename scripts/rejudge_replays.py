"""Replay the exported trajectories of a pipeline results file again and rewrite its FR3 columns.

Use it when the replay's judgement changed but planning and export did not (the plans and
trajectories each episode wrote under its ``artifacts`` folder are replayed as they are), e.g.:

    python scripts/rejudge_replays.py docs/results/pipeline_all_tasks.csv

Rows without an exported trajectory (plan failed, export refused) are kept unchanged. Prints one
line per re-judged episode: old and new verdict.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from franka_icem.experiments.episode import replay_fields
from franka_icem.experiments.results import read_results, rewrite_results
from franka_icem.replay import ReplayConfig, replay_file


def _trajectory(folder: Path) -> Path | None:
    files = [p for p in sorted(folder.glob("*.csv")) if "_try" not in p.name]
    return files[0] if len(files) == 1 else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="pipeline results CSV (rewritten in place)")
    args = parser.parse_args(argv)
    rows = [dict(r) for r in read_results(args.results)]
    changed = 0
    for row in rows:
        if row.get("mode") != "pipeline" or row.get("validated") != "true" or not row.get("artifacts"):
            continue
        trajectory = _trajectory(Path(row["artifacts"]))
        if trajectory is None:
            print(f"{row['task']} seed {row['seed']}: no single trajectory in {row['artifacts']}, kept",
                  file=sys.stderr)
            continue
        report, _ = replay_file(trajectory, config=ReplayConfig(record_qpos=False))
        fields = replay_fields(report)
        old, new = row.get("fr3_success"), "true" if fields["fr3_success"] else "false"
        changed += old != new
        print(f"{row['task']} seed {row['seed']}: FR3 {old} -> {new}"
              + ("" if fields["fr3_success"] else f" ({fields['fr3_reasons'][:120]})"))
        row.update(fields)
    rewrite_results(args.results, rows)
    print(f"{changed} verdict(s) changed; {args.results} rewritten")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
