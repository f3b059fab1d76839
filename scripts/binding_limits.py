"""Which FR3 limit binds where, if the export followed a plan at the plan's own timing.

For finding why an export is slower than its plan (the manifest's ``timing.segments`` ratios,
``replay``'s "time scaling"): the plan is converted by the export's IK, and each follow segment's
plan-timed spline (the path ``plan_timed_reference`` hands to toppra, at plan speed 1) is sampled
every ``--every`` seconds. Per sample: the twin's TCP and velocity at that plan step, and the
largest joint velocity and acceleration as a fraction of the limits plan timing plans with
(``RetimeConfig().plan_speed_scale`` / ``plan_accel_scale`` of the envelope; the velocity limit
position-dependent). A fraction above 1 marks where toppra must slow the arm down, and with its
acceleration bound it starts braking before that point.

Found this way (docs/tasks.md, "The stop at the bound"): slide seed 5's plan hit its x bound at
0.27 m/s, joint 4 at 3.5 times its acceleration limit, and the FR3 braked during the strike.

Usage: python scripts/binding_limits.py PLAN.plan.json [--every 0.04] [--only-binding]
"""

from __future__ import annotations

import argparse

import numpy as np

from franka_icem.cartesian_plan import load_plan
from franka_icem.export.pipeline import ik_obstacles
from franka_icem.ik.plan_to_path import plan_to_joint_path
from franka_icem.timing.config import RetimeConfig
from franka_icem.timing.retime import plan_waypoints
from franka_icem.timing.toppra_segment import plan_time_spline
from franka_icem.validation.scene import obstacles_from_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("plan", help="a .plan.json file")
    parser.add_argument("--every", type=float, default=0.04, help="[s] sample spacing (default 0.04)")
    parser.add_argument("--only-binding", action="store_true", help="print only samples above a limit")
    args = parser.parse_args()
    if not args.every > 0.0:
        parser.error(f"--every must be > 0 s, got {args.every}")
    plan = load_plan(args.plan)
    path = plan_to_joint_path(plan, obstacles=ik_obstacles(obstacles_from_plan(plan)))
    if path.plan_dt is None:
        parser.error("the joint path has no plan timing (plan_dt); nothing to compare")
    cfg = RetimeConfig()
    env = cfg.envelope()
    for k, seg in enumerate(path.segments):
        if seg.kind != "follow":
            continue
        q, t = plan_waypoints(seg, path.plan_dt)
        t = t - t[0]
        spline = plan_time_spline(q, t)
        ts = np.arange(0.0, t[-1], args.every)
        q_s = np.asarray(spline(ts))[:, :7]
        dq = np.asarray(spline(ts, 1))[:, :7]
        ddq = np.asarray(spline(ts, 2))[:, :7]
        low, high = env.velocity_bounds(q_s)
        v_lim = np.where(dq >= 0.0, high, -low) * cfg.plan_speed_scale
        r_v = np.abs(dq) / np.maximum(v_lim, 1e-9)
        r_a = np.abs(ddq) / (env.ddq_max * cfg.plan_accel_scale)
        start = float(seg.plan_index[0])
        print(f"segment {k} (follow): plan steps {start:.0f}-{float(seg.plan_index[-1]):.0f}, "
              f"{t[-1]:.2f} s of plan; peak velocity {r_v.max():.2f}, acceleration {r_a.max():.2f} "
              "of the plan-timing limits")
        for i, ti in enumerate(ts):
            binding = max(r_v[i].max(), r_a[i].max()) > 1.0
            if args.only_binding and not binding:
                continue
            j = min(round(start + ti / plan.dt), plan.tcp.shape[0] - 2)
            p, v = plan.tcp[j], (plan.tcp[j + 1] - plan.tcp[j]) / plan.dt
            jv, ja = int(np.argmax(r_v[i])), int(np.argmax(r_a[i]))
            print(f"  t {ti:5.2f} s  tcp ({p[0]:.3f}, {p[1]:+.3f}, {p[2]:.3f}) m  "
                  f"v ({v[0]:+.2f}, {v[1]:+.2f}, {v[2]:+.2f}) m/s  "
                  f"vel: joint {jv + 1} {r_v[i, jv]:.2f}  acc: joint {ja + 1} {r_a[i, ja]:.2f}"
                  + ("  <- binds" if binding else ""))


if __name__ == "__main__":
    main()
