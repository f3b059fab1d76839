"""Replay speed and tracking on the FR3, for scripted twin plans of several tasks.

Run from the repository root: ``PYTHONPATH=. python benchmarks/replay_speed.py [--video]``.
For each task: record the twin's scripted policy as a plan (tests/replay_cases.py), convert it with
the IK (mink) and retiming stages, replay it in the FR3 scene, and print simulated time, wall time,
real-time factor, verdict, goal errors and tracking. ``--video`` also times offscreen rendering
(MUJOCO_GL=egl) and the plots of the first task.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import tempfile
import time

import numpy as np

from franka_icem.replay import FR3Scene, replay_trajectory
from franka_icem.twin import default_twin
from tests.replay_cases import scripted_twin_plan, trajectory

TASKS = (("reach", 0), ("push", 0), ("pick_and_place", 3), ("stack", 0), ("shelf1", 0))


def main() -> None:
    print(f"{'task':16s} {'sim [s]':>8s} {'wall [s]':>8s} {'x real':>7s} {'passed':>7s} "
          f"{'goal err [mm]':>14s} {'q max [mrad]':>12s} {'TCP max [mm]':>12s} {'TCP rms [mm]':>12s}")
    first = None
    for task, seed in TASKS:
        plan = scripted_twin_plan(task, seed)
        traj = trajectory(plan)
        t0 = time.perf_counter()
        scene = FR3Scene(default_twin(task))
        build = time.perf_counter() - t0
        rep = replay_trajectory(traj, plan, scene.cfg, scene=scene)
        err = " ".join(f"{1e3 * e:.1f}" for e in rep.object_errors)
        print(f"{task:16s} {rep.duration:8.2f} {rep.wall_time:8.2f} {rep.duration / rep.wall_time:7.1f} "
              f"{rep.passed!s:>7s} {err:>14s} {1e3 * float(np.max(rep.joint_tracking_max)):12.2f} "
              f"{1e3 * rep.tcp_tracking_max:12.2f} {1e3 * rep.tcp_tracking_rms:12.2f}   "
              f"(scene {build:.3f} s)")
        first = first or (rep, scene)
    if "--video" in sys.argv and first is not None:
        from franka_icem.replay.plots import write_plots
        from franka_icem.replay.video import VideoConfig, render_replay_video

        rep, scene = first
        with tempfile.TemporaryDirectory() as tmp:
            cfg = VideoConfig(fps=10)
            t0 = time.perf_counter()
            render_replay_video(rep, scene, f"{tmp}/v.mp4", cfg)
            frames = int(rep.duration * cfg.fps) + 1
            print(f"video {cfg.width}x{cfg.height}: {(time.perf_counter() - t0) / frames:.3f} s per frame")
            t0 = time.perf_counter()
            write_plots(rep, tmp)
            print(f"plots: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
