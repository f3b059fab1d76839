"""Which franky motion type follows an exported trajectory best? Measured on franky-sim.

Exports the shipped scripted stack plan (tests/data/execute/stack_scripted.plan.json; 6 segments,
5 hand calls), starts ``franka-icem sim-robot`` on 127.0.0.1 (arm at the trajectory's start, no
objects, so every run sees the same robot), and runs ``execute`` once per motion type:

- ``stream``: every 1 kHz sample as the reference of franky's joint impedance controller;
- ``waypoints`` with a waypoint every 5, 10, 20, 50, 100 ms (Ruckig, joint position interface).

Per run it prints, per joint, the largest measured-minus-file error (tracking), the largest
commanded-minus-file error (``q_d``: what the motion generator asked for, independent of the
robot's controller), the largest segment-end error once settled, and the arm duration stretch.
Numbers go to docs/execution.md.

Usage: python benchmarks/bench_execute_motion_types.py [--steps 5 10 20 50 100] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.execute import ExecuteConfig, execute_trajectory
from franka_icem.export.pipeline import export_from_plan

PLAN = Path(__file__).resolve().parents[1] / "tests" / "data" / "execute" / "stack_scripted.plan.json"


def start_sim(trajectory: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, "-m", "franka_icem", "sim-robot", str(trajectory), "--at-start",
                             "--no-objects"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ready = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if "ready on 127.0.0.1" in line:
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    if not ready.wait(90):
        proc.kill()
        raise RuntimeError("franky-sim did not start")
    return proc


def stop_sim(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()


def run(trajectory: Path, motion: str, step: int) -> dict[str, Any]:
    proc = start_sim(trajectory)
    try:
        t0 = time.monotonic()
        cfg = ExecuteConfig(host="127.0.0.1", motion=motion, waypoint_step=step,  # type: ignore[arg-type]
                            assume_yes=True)
        report = execute_trajectory(trajectory, cfg)
        wall = time.monotonic() - t0
    finally:
        stop_sim(proc)
    cmd = np.max(np.stack([s.command_max for s in report.segments]), axis=0)
    return {
        "motion": motion if motion == "stream" else f"waypoints/{step}ms",
        "status": report.status,
        "tracking_max_mrad": (1e3 * report.tracking_max).round(2).tolist(),
        "tracking_rms_mrad": (1e3 * report.tracking_rms).round(2).tolist(),
        "command_max_mrad": (1e3 * cmd).round(2).tolist(),
        "final_max_mrad": (1e3 * report.final_error_max).round(2).tolist(),
        "arm_stretch": round(report.arm_duration_stretch, 4),
        "run_stretch": round(report.duration_stretch, 4),
        "wall_s": round(wall, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="*", default=[5, 10, 20, 50, 100])
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--no-stream", dest="stream", action="store_false", help="skip the stream run")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        traj = Path(tmp) / "stack_scripted.csv"
        export_from_plan(PLAN, "csv", traj)
        rows = []
        plan = ([("stream", 10)] if args.stream else []) + [("waypoints", s) for s in args.steps]
        for motion, step in plan:
            rows.append(run(traj, motion, step))
            show(rows[-1])
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


def show(r: dict[str, Any]) -> None:
    print(f"{r['motion']:<16} {r['status']:<10} track max {max(r['tracking_max_mrad']):7.2f} mrad, "
          f"command max {max(r['command_max_mrad']):7.2f} mrad, "
          f"final max {max(r['final_max_mrad']):6.2f} mrad, "
          f"arm stretch {r['arm_stretch']:.3f}, run stretch {r['run_stretch']:.3f}")
    print(f"{'':<16} per joint track max {r['tracking_max_mrad']}")
    print(f"{'':<16} per joint command max {r['command_max_mrad']}", flush=True)


if __name__ == "__main__":
    main()
