"""`scout-host traj list | show`: the trajectories, and a plan tabulated and plotted without a robot."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

EXAMPLES_LIST = """examples:
  scout-host traj list
"""
EXAMPLES_SHOW = """examples:
  scout-host traj show line_traj                     # 20 waypoints, both arms, plot in build/traj/
  scout-host traj show line_traj --arms left --load 0.09 --points 30
  scout-host traj show my_points.csv --plot /tmp/mine.png
  scout-host traj show circle --arms both --load 0.3 --qbar 0.5 1

A points file is TOML (points = [[t, x, y, z], ...]) or CSV (rows t,x,y,z, optional header),
in seconds and metres (world frame), the first time 0, times strictly increasing; the points
are joined by a clamped cubic spline (rest to rest).
"""


def register(sub) -> None:
    from .run import add_plan_args
    p = sub.add_parser("traj", help="list trajectories, or show one's plan without a robot",
                       description=__doc__, epilog=EXAMPLES_LIST + EXAMPLES_SHOW.split("\n", 1)[1],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s = p.add_subparsers(dest="traj_cmd", required=True, metavar="list|show")
    pl = s.add_parser("list", help="the built-in trajectories", epilog=EXAMPLES_LIST,
                      formatter_class=argparse.RawDescriptionHelpFormatter)
    pl.set_defaults(fn=cmd_list)
    ps = s.add_parser("show", help="plan a trajectory: waypoint table, checks, figure",
                      description="Plan TRAJ as `scout-host run` would (IK for each arm, load "
                                  "sharing, validation) and tabulate and plot it.",
                      epilog=EXAMPLES_SHOW, formatter_class=argparse.RawDescriptionHelpFormatter)
    ps.add_argument("traj", metavar="TRAJ", help="trajectory name or a TOML / CSV points file")
    add_plan_args(ps)
    ps.add_argument("--plot", metavar="PNG", help="figure path (default build/traj/NAME.png)")
    ps.add_argument("--no-plot", action="store_true", help="only the table")
    ps.set_defaults(fn=cmd_show)


def cmd_list(args) -> int:
    from scout_model.trajectory import list_trajectories, load_trajectory
    print(f"{'name':14s} {'robot':8s} {'duration':>8s}  description")
    for name in list_trajectories():
        tr = load_trajectory(name)
        print(f"{name:14s} {tr.robot or '-':8s} {tr.duration:7.2f}s  {tr.description}")
    print("\nor a file: TOML with points = [[t, x, y, z], ...] or CSV rows t,x,y,z "
          "(scout-host traj show --help)")
    return 0


def cmd_show(args) -> int:
    from .run import build_plan
    robot, traj, plan = build_plan(args)
    print(f"{traj.name}: {traj.description or traj.path}")
    print(f"  {plan.count} waypoints over {plan.duration:g} s, arms {args.arms}, load {args.load:g} kg"
          + (f", {plan.share} load sharing" if plan.share != "none" else ""))
    idx = [a for a, on in enumerate(plan.active) if on]
    head = f"{'k':>3s} {'t (s)':>7s} {'X':>8s} {'Y':>8s} {'Z':>8s}"
    for a in idx:
        nm = plan.arm_names[a][0].upper()
        head += "".join(f" {nm}{j + 1:d} rad".rjust(9) for j in range(robot.n))
        if plan.load > 0:
            head += "".join(f" {nm}{j + 1:d} ff".rjust(8) for j in range(robot.n))
    print(head)
    for k in range(plan.count):
        line = f"{k:3d} {plan.times[k]:7.3f} " + " ".join(f"{v:8.4f}" for v in plan.ee_des[k])
        for a in idx:
            line += "".join(f"{v + 0.0:9.4f}" for v in plan.q[k, a])
            if plan.load > 0:
                line += "".join(f"{round(v, 3) + 0.0:8.3f}" for v in plan.ff[k, a])
        print(line)
    for a in idx:
        qd = np.max(np.abs(plan.qd[:, a]), axis=0)
        print(f"  {plan.arm_names[a]} arm: peak joint speed " + ", ".join(f"{v:.2f}" for v in qd)
              + " rad/s; peak torque (model) " + ", ".join(
                  f"{v:.2f}" for v in np.max(np.abs(plan.torque_est[:, a]), axis=0)) + " N m")
    if plan.internal is not None:
        print(f"  internal force peak {np.max(np.linalg.norm(plan.internal, axis=1)):.2f} N")
    for w in plan.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print("  checks: workspace, singularity, joint limits, servo speed, time stamps: OK")
    if not args.no_plot:
        from .plots import plot_plan
        path = Path(args.plot) if args.plot else Path("build") / "traj" / f"{traj.name}.png"
        plot_plan(plan, path)
        print(f"figure: {path}")
    return 0
