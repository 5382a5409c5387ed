"""`python -m scout_hil FIRMWARE.elf`: the firmware on the simulated robot, UART0 on a pty.
`python -m scout_hil --board stock`: a Mega 2560 as shipped, its bootloader first, its flash in
a file (flash it with `make flash PORT=<the pty>`); a client opening the port resets it.

Prints `scout_hil: UART0 on /dev/pts/N` (stdout) once the firmware runs; stops cleanly on
Ctrl-C / SIGTERM, after --seconds of simulated time, or (--client-timeout) once the serial
client has been silent that long after it first spoke.

Examples:
  python -m scout_hil build/firmware/scout.elf                 # real time, until Ctrl-C
  python -m scout_hil fw.elf --arms left --payload 0.09 --start line_traj   # the study's one-arm case
  python -m scout_hil fw.elf --payload 0.3 --grasp spring --start line_traj # both arms holding 0.3 kg
  python -m scout_hil fw.elf --pace 0 --seconds 3              # flat out, 3 simulated seconds
  python -m scout_hil fw.elf --pty-link /tmp/scout-sim         # then: mavproxy.py --master /tmp/scout-sim
  python -m scout_hil --board stock --pty-link /tmp/mega       # then: make flash PORT=/tmp/mega
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

from .servo import SERVO_SETS

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")    # BLAS threads spin on a 2-core machine


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scout_hil", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("elf", nargs="?", help="firmware ELF for the ATmega2560 (--board direct)")
    ap.add_argument("--board", choices=("direct", "stock"), default="direct",
                    help="direct (default): the ELF is the flash, a reset starts it at once; "
                         "stock: a Mega 2560 as shipped, the stk500v2 bootloader at every reset")
    ap.add_argument("--flash", metavar="FILE",
                    help="--board stock: the board's flash, kept across runs (default "
                         "build/hil/mega2560.flash; erased below the bootloader until flashed)")
    ap.add_argument("--auto-reset", choices=("on", "off"),
                    help="reset when a client opens the port, as the Mega's DTR circuit does "
                         "(default: on with --board stock, off otherwise)")
    ap.add_argument("--robot", default="scout3", help="robot description (default scout3)")
    ap.add_argument("--arms", default="both", help="simulated arms: both, left or right (default both)")
    ap.add_argument("--payload", type=float, nargs="+", default=[0.0], metavar="KG",
                    help="kg: one value (each simulated arm, or the grasped object), or one per arm")
    ap.add_argument("--grasp", choices=("spring", "none"), default="none",
                    help="spring: the simulated arms hold one object of mass --payload")
    ap.add_argument("--servo-set", "--numbers", dest="servo_set", choices=SERVO_SETS,
                    default="study", help="servo stall torque / no-load speed set (default: the study's)")
    ap.add_argument("--flexible", action="store_true", help="flexible-joint plant (scout3_flex)")
    ap.add_argument("--pace", type=float, default=1.0, help="times real time; 0 = flat out (default 1)")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop after this simulated time (0: never)")
    ap.add_argument("--tick-us", type=int, default=1000, help="lockstep tick (default 1000 us)")
    ap.add_argument("--seed", type=int, default=0, help="potentiometer noise seed")
    ap.add_argument("--pty-link", help="also make this path a symlink to the pty")
    ap.add_argument("--eeprom", help="keep the EEPROM in this file from run to run")
    ap.add_argument("--start", choices=("mid", "line_traj"), default="mid",
                    help="start pose: mid-range of the joint limits (default) or line_traj's start")
    ap.add_argument("--boot-s", type=float, default=1.0,
                    help="simulated seconds run flat out before the pty is printed (default 1: the "
                         "firmware has booted and the arms rest in its hold when a client connects)")
    ap.add_argument("--client-timeout", type=float, default=0.0,
                    help="stop when the client has been silent this many simulated seconds (0: never)")
    a = ap.parse_args(argv)
    if (a.board == "stock") == (a.elf is not None):
        ap.error("give an ELF with --board direct, none with --board stock (it runs its flash)")

    from .api import start
    from .bridge import BridgeError
    from scout_model.payload import Payload
    from scout_model import load_robot

    stop = False

    def on_signal(sig, frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    if a.grasp == "spring" and len(a.payload) != 1:
        ap.error("--grasp spring: one --payload, the held object's mass")
    arms = "both" if a.arms == "both" else (a.arms,)
    try:
        robot = load_robot("scout3_flex" if a.flexible and a.robot == "scout3" else a.robot)
        payload = (Payload.held_object(a.payload[0]) if a.grasp == "spring"
                   else Payload.point_masses(*a.payload))
        run = start(a.elf, robot=robot, arms=arms, payload=payload,
                    servo_set=a.servo_set, uart="pty", seed=a.seed, pace=a.pace,
                    flexible=a.flexible, tick_us=a.tick_us, pty_link=a.pty_link, eeprom=a.eeprom,
                    q0="line_traj" if a.start == "line_traj" else None,
                    client_timeout=a.client_timeout, stats=True, boot_s=a.boot_s, process=False,
                    board=a.board, flash=a.flash, stop_at=a.seconds if a.seconds > 0 else None,
                    auto_reset=None if a.auto_reset is None else a.auto_reset == "on")
    except (BridgeError, OSError, ValueError) as e:
        print(f"scout_hil: {e}", file=sys.stderr)
        return 1
    print(f"scout_hil: UART0 on {run.port}" + (f" ({a.pty_link})" if a.pty_link else ""), flush=True)
    t0 = time.monotonic()
    rc = 0
    try:
        while not stop and not run.wait(0.05):
            pass
    finally:
        err = run.stop()
    if run.error is not None:
        print(f"scout_hil: {run.error}", file=sys.stderr)
        rc = 1
    wall = time.monotonic() - t0
    sys.stderr.write("".join(l + "\n" for l in err.splitlines() if "per tick" in l or "real time" in l))
    print(f"scout_hil: {run.time:.3f} s simulated in {wall:.3f} s", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
