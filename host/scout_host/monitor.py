"""`scout-host monitor`: live telemetry in the terminal (joints, torques, speeds, state, link)."""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from .link.contract import CHANNELS, Q_UNIT
from .live import summary_line

EXAMPLES = """examples:
  scout-host monitor --port /dev/ttyACM0
  scout-host monitor --seconds 5              # the simulator, 5 s, then exit
  scout-host monitor --port /dev/ttyACM0 --log /tmp/mon   # also record tlog + CSV there
  scout-host monitor --live                   # and plot it in a window
"""


def register(sub) -> None:
    from .session import add_link_args
    p = sub.add_parser("monitor", help="live telemetry in the terminal",
                       description="Show the firmware's telemetry and status, refreshed a few "
                                   "times a second, until Ctrl-C (or --seconds).",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=0.0, metavar="S", help="stop after S seconds")
    p.add_argument("--rate", type=float, default=4.0, metavar="HZ", help="screen refreshes per "
                                                                         "second (default 4)")
    p.add_argument("--log", metavar="DIR", help="record run.tlog and telemetry.csv into DIR")
    p.add_argument("--live", action="store_true",
                   help="also plot joints, torque and speed commands in a window (matplotlib; "
                        "see scout-host run --help)")
    add_link_args(p)
    p.set_defaults(fn=cmd_monitor)


def flag_names(m, flags: int) -> str:
    out = [e.name.replace("SCOUT_FLAG_", "") for v, e in m.enums["SCOUT_FLAGS"].items()
           if v and flags & v and "ENUM_END" not in e.name]
    return ",".join(out) or "-"


def screen(m, tel, status, stats, robot_arms) -> list[str]:
    st = m.enums["SCOUT_STATE"].get(tel.state)
    L = [f"state {st.name.replace('SCOUT_STATE_', '') if st else tel.state}   t_boot "
         f"{tel.time_boot_ms / 1000:8.2f} s   traj t {tel.traj_time_ms / 1000:6.2f} s   wp "
         f"{tel.wp_index}   update {tel.cycles} cycles ({tel.cycles / 16e3:.2f} ms)",
         f"flags {flag_names(m, tel.flags)}",
         f"{'ch':3s} {'q (deg)':>9s} {'q_des':>9s} {'qd deg/s':>9s} {'u N m':>7s} {'pulse us':>9s} "
         f"{'target':>8s} {'speed':>5s}"]
    for i, c in enumerate(CHANNELS):
        L.append(f"{c:3s} {np.degrees(tel.q[i] * Q_UNIT):9.2f} {np.degrees(tel.q_des[i] * Q_UNIT):9.2f} "
                 f"{np.degrees(tel.qd[i] * 1e-3):9.2f} {tel.u[i] * 1e-3:7.3f} "
                 f"{tel.pulse[i] * 0.5:9.1f} {tel.pulse_target[i] * 0.5:8.1f} {tel.speed[i]:5d}")
    if status is not None:
        L.append(f"status: {status.updates} updates, {status.overruns} overruns, max "
                 f"{status.cycles_max} cycles, rx_bad {status.rx_bad}, rx_overflow "
                 f"{status.rx_overflow}, tx_dropped {status.tx_dropped}, link losses "
                 f"{status.link_losses}, stack free {status.stack_free} B, law {status.law}")
    L.append("host link: " + stats.line())
    return L


def cmd_monitor(args) -> int:
    from .link import LinkLost
    from .session import Session
    rec, robot = None, "scout3"      # the simulator loads it by name unless a log needs it here
    if args.log:
        from pathlib import Path
        from scout_model import load_robot
        from .record import Recorder
        Path(args.log).mkdir(parents=True, exist_ok=True)
        robot = load_robot("scout3")
        rec = Recorder(args.log, robot)
    tty = sys.stdout.isatty()
    view = None
    try:
        with Session(args, robot=robot, recorder=rec, say=lambda s: print(s, flush=True)) as s:
            m = s.link.mavlink
            view = _start_live(args, s.link, rec)
            tel = status = None
            t_end = time.monotonic() + args.seconds if args.seconds > 0 else None
            next_draw = 0.0
            drawn = 0
            while t_end is None or time.monotonic() < t_end:
                for msg in s.link.poll(0.05):
                    if msg.get_type() == "SCOUT_TELEMETRY":
                        tel = msg
                    elif msg.get_type() == "SCOUT_STATUS":
                        status = msg
                    elif msg.get_type() == "STATUSTEXT":
                        print(f"firmware: {msg.text}", flush=True)
                if s.link.firmware_silent_for() > args.link_timeout:
                    print(f"scout-host: link lost: nothing from the firmware for "
                          f"{args.link_timeout:g} s", file=sys.stderr)
                    return 3
                now = time.monotonic()
                if tel is not None and now >= next_draw:
                    next_draw = now + (1.0 / args.rate if tty else 1.0)
                    lines = screen(m, tel, status, s.link.stats, None)
                    if tty and drawn:
                        sys.stdout.write(f"\x1b[{drawn}F")
                    sys.stdout.write("".join(l + "\x1b[K\n" for l in lines) if tty
                                     else "\n".join(lines) + "\n\n")
                    sys.stdout.flush()
                    drawn = len(lines)
    except KeyboardInterrupt:
        print("", flush=True)
    except LinkLost as e:
        print(f"scout-host: link lost: {e}", file=sys.stderr)
        return 3
    finally:
        if view is not None:
            print(summary_line(view.close()), flush=True)
        if rec is not None:
            rec.finish()
    return 0


def _start_live(args, link, rec):
    """The live view fed by the Recorder's rows (--log), else from the link's messages."""
    from . import live
    robot = rec.robot if rec is not None else _robot()
    view = live.start(args, robot, [True] * len(robot.arms), "scout-host monitor",
                      save_dir=args.log)
    if view is None:
        return None
    if rec is not None:
        rec.on_telemetry.append(view.push)
    else:
        t0 = time.monotonic()
        link.listeners.append(lambda msg: msg.get_type() == "SCOUT_TELEMETRY"
                              and view.push(live.row_from_telemetry(msg, t0)))
    return view


def _robot():
    from scout_codegen import load_robot
    return load_robot("scout3")
