"""`scout-codegen`: robot description -> model -> law -> C header / Python, reports and simulations."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXAMPLES = """examples:
  scout-codegen emit-c --robot scout3 --law psa1 --out build/gen
  scout-codegen accuracy --robot scout3 --traj line_traj
  scout-codegen simulate --robot scout3 --traj line_traj --law psa1 --payload 0.279
  scout-codegen demo --out build/demo
"""


def _law_kw(args) -> dict:
    return {"expansion": args.expansion, "traj": args.traj}


def cmd_emit_c(args) -> int:
    from .emit import build_program, emit_c, emit_python, description_digest
    from .emit_contract import contract_header
    from scout_model.model import load_robot
    from scout_model.files import write_atomic
    robot = load_robot(args.robot)
    lp = build_program(robot, args.law, **_law_kw(args))
    digest = description_digest(robot, args.law, _law_kw(args))
    h, c = emit_c(lp, digest)
    out = Path(args.out)
    files = {"scout_law.h": h, "scout_law.c": c, "scout_law.py": emit_python(lp, digest),
             "scout_contract.h": contract_header(robot, robot.spec.digest)}
    for name, text in files.items():
        changed = write_atomic(out / name, text)
        print(f"{'wrote' if changed else 'unchanged'} {out / name}")
    return 0


def cmd_params_table(args) -> int:
    from .emit_contract import markdown_tables
    from scout_model.model import load_robot
    print(markdown_tables(load_robot(args.robot)), end="")
    return 0


def cmd_accuracy(args) -> int:
    from .accuracy import accuracy_report
    accuracy_report(args.robot, args.traj, args.laws.split(","), Path(args.out), args.expansion,
                    samples=args.samples, seed=args.seed)
    return 0


def cmd_simulate(args) -> int:
    from scout_model.simulate import simulate_arm, print_summary, plot_run
    res = simulate_arm(args.robot, args.traj, args.law, payload=args.payload, dt=args.dt,
                       arm=args.arm, expansion=args.expansion)
    print_summary(res)
    if args.plot:
        plot_run(res, Path(args.plot))
        print(f"plot: {args.plot}")
    return 0 if res.within_bounds else 3


def cmd_demo(args) -> int:
    from scout_model.simulate import simulate_arm, print_summary, plot_run
    out = Path(args.out)
    ns = argparse.Namespace(robot=args.robot, law=args.law, out=str(out / "gen"),
                            expansion="middle", traj="line_traj")
    cmd_emit_c(ns)
    res = simulate_arm(args.robot, "line_traj", args.law, payload=0.0)
    print_summary(res)
    plot_run(res, out / "line_traj.png")
    print(f"plot: {out / 'line_traj.png'}")
    return 0


def main(argv=None) -> int:
    from scout_model.robot import RobotDescriptionError
    from scout_model.trajectory import TrajectoryError
    from scout_model.ik import IKError

    ap = argparse.ArgumentParser(prog="scout-codegen", description=__doc__, epilog=EXAMPLES,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)

    def common(p, law=True):
        p.add_argument("--robot", default="scout3", help="robot name (codegen/robots) or TOML path")
        p.add_argument("--traj", default="line_traj", help="trajectory name or TOML path")
        p.add_argument("--expansion", default="middle",
                       help="PSA expansion point on --traj: start, middle, end or t=SECONDS")
        if law:
            p.add_argument("--law", default="psa1", help="psa0..psa8, closed, exact")

    p = sub.add_parser("emit-c", help="emit the law (C + Python) and the robot header",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(p)
    p.add_argument("--out", default="build/gen")
    p.set_defaults(fn=cmd_emit_c)

    p = sub.add_parser("params-table", help="firmware/PROTOCOL.md section 7's parameter tables, "
                       "from the wire contract (firmware/dialect/contract.toml) and the robot")
    p.add_argument("--robot", default="scout3")
    p.set_defaults(fn=cmd_params_table)

    p = sub.add_parser("accuracy", help="gain and control error of every law against the exact SDRE")
    common(p, law=False)
    p.add_argument("--laws", default="psa0,psa1,psa2,psa3,psa4,psa1x2,psa1x4,psa2x4,closed")
    p.add_argument("--out", default="build/reports")
    p.add_argument("--samples", type=int, default=61, help="trajectory states (each also perturbed)")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(fn=cmd_accuracy)

    p = sub.add_parser("simulate", help="ideal-torque closed loop of one arm on a trajectory")
    common(p)
    p.add_argument("--payload", type=float, default=0.0, help="point mass at the end effector (kg)")
    p.add_argument("--dt", type=float, default=1e-3, help="RK4 step and control period (s)")
    p.add_argument("--arm", type=int, default=0, help="index into the description's [[arms]]")
    p.add_argument("--plot", help="write a PNG of the run here")
    p.set_defaults(fn=cmd_simulate)

    p = sub.add_parser("demo", help="emit the Scout law and simulate line_traj (ideal torque)")
    p.add_argument("--robot", default="scout3")
    p.add_argument("--law", default="psa1")
    p.add_argument("--out", default="build/demo")
    p.set_defaults(fn=cmd_demo)

    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except (RobotDescriptionError, TrajectoryError, IKError, ValueError) as e:
        print(f"scout-codegen: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
