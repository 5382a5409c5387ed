"""`scout-host`: the command users run. Each subcommand lives in its own module and registers
itself here (COMMANDS), so the CLI stays a table of contents."""
from __future__ import annotations

import argparse
import importlib
import sys

from scout_model.ik import IKError
from scout_model.robot import RobotDescriptionError
from scout_model.trajectory import TrajectoryError

from .errors import UserError

# module -> it defines register(subparsers) adding its subcommand(s) with set_defaults(fn=...)
COMMANDS = [
    "scout_host.run",            # run TRAJ
    "scout_host.jog.cli",        # jog (live setpoints from the keyboard)
    "scout_host.traj",           # traj list | show
    "scout_host.plot",           # plot RUN_DIR
    "scout_host.params_cmd",     # params get | set
    "scout_host.monitor",        # monitor
    "scout_host.flash",          # flash
    "scout_host.calibrate",      # calibrate
    "scout_host.signing_cmd",    # signing keygen | setup | off
    "scout_host.studies.cli",
]



def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scout-host", description="Scout host toolchain: plan, run, "
                                 "record, plot and study the two-arm SDRE robot.")
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    for mod in COMMANDS:
        importlib.import_module(mod).register(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except (UserError, RobotDescriptionError, TrajectoryError, IKError) as e:
        print(f"scout-host: error: {e}", file=sys.stderr)
        return getattr(e, "exit_code", 2)
    except KeyboardInterrupt:
        print("scout-host: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
