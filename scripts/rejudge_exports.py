"""Export, validate and replay the twin plans of a pipeline results file again; rewrite its columns.

Use it when export, validation or the replay changed but planning did not (each episode's plan
under its ``artifacts`` folder is taken as it is; the trajectory, manifest and replay are written
anew beside it), e.g.:

    python scripts/rejudge_exports.py docs/results/pipeline_all_tasks.csv --task stack3

It runs what ``franka-icem pipeline`` runs after planning (``export_from_plan`` with the plan's
own scene, then ``replay_file``). Rows whose plan did not succeed are kept unchanged. Prints one
line per episode: old and new verdict.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from franka_icem.errors import FrankaIcemError, ValidationFailed
from franka_icem.experiments.episode import replay_fields
from franka_icem.experiments.results import read_results, rewrite_results
from franka_icem.export.pipeline import default_output, export_from_plan
from franka_icem.replay import replay_file

_REPLAY_COLUMNS = ("fr3_success", "fr3_reasons", "fr3_task_success", "fr3_object_error_max_m",
                   "fr3_object_errors_m", "tcp_tracking_median_m", "tcp_tracking_max_m",
                   "tcp_tracking_rms_m", "unplanned_contacts", "fr3_duration_s")


def _plan(folder: Path) -> Path | None:
    files = [p for p in sorted(folder.glob("*.plan.json")) if "_try" not in p.name]
    return files[0] if len(files) == 1 else None


def rejudge(row: dict[str, str]) -> dict[str, object]:
    """The export and replay columns of one row's plan, run again."""
    plan_path = _plan(Path(row["artifacts"]))
    if plan_path is None:
        raise FileNotFoundError(f"no single plan in {row['artifacts']}")
    out: dict[str, object] = {key: "" for key in _REPLAY_COLUMNS}
    try:
        exported = export_from_plan(plan_path, "csv", default_output(plan_path, "csv"))
    except ValidationFailed as exc:
        return {**out, "validated": False, "export_error": f"validation failed: {exc}",
                "validation_violations": ""}
    except FrankaIcemError as exc:
        return {**out, "validated": False, "export_error": str(exc), "validation_violations": ""}
    report, _ = replay_file(exported.files[0], plan=plan_path)
    return {**out, "validated": True, "export_error": "",
            "validation_violations": len(exported.report.violations), **replay_fields(report)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="pipeline results CSV (rewritten in place)")
    parser.add_argument("--task", action="append", help="only these tasks (repeatable; default: all)")
    args = parser.parse_args(argv)
    rows = [dict(r) for r in read_results(args.results)]
    changed = 0
    for row in rows:
        if row.get("mode") != "pipeline" or row.get("success") != "true" or not row.get("artifacts"):
            continue
        if args.task and row["task"] not in args.task:
            continue
        try:
            fields = rejudge(row)
        except FileNotFoundError as exc:
            print(f"{row['task']} seed {row['seed']}: {exc}, kept", file=sys.stderr)
            continue
        old = (row.get("validated"), row.get("fr3_success"))
        new = ("true" if fields["validated"] else "false",
               "" if fields["fr3_success"] == "" else ("true" if fields["fr3_success"] else "false"))
        changed += old != new
        print(f"{row['task']} seed {row['seed']}: validated {old[0]} -> {new[0]}, FR3 {old[1]} -> {new[1]}"
              + (f" ({fields['export_error'] or fields['fr3_reasons']})"[:160] if new[1] != "true" else ""))
        row.update(fields)
    rewrite_results(args.results, rows)
    print(f"{changed} verdict(s) changed; {args.results} rewritten")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
