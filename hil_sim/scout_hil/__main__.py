"""`python -m scout_hil FIRMWARE.elf`: the firmware on the simulated robot, UART0 on a pty.

Examples:
  python -m scout_hil build/firmware/scout.elf                 # real time, until Ctrl-C
  python -m scout_hil fw.elf --pace 0 --seconds 3 --payload 0.09 0
  python -m scout_hil fw.elf --pty-link /tmp/scout-sim         # then: mavproxy.py --master /tmp/scout-sim
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

from .bridge import BridgeError


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scout_hil", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("elf", help="firmware ELF for the ATmega2560")
    ap.add_argument("--robot", default="scout3", help="robot description (default scout3)")
    ap.add_argument("--payload", type=float, nargs=2, default=(0.0, 0.0), metavar=("LEFT", "RIGHT"),
                    help="kg at each end effector")
    ap.add_argument("--numbers", choices=("study", "datasheet"), default="study",
                    help="servo stall torque / no-load speed set (default: the study's)")
    ap.add_argument("--pace", type=float, default=1.0, help="times real time; 0 = flat out (default 1)")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop after this simulated time (0: never)")
    ap.add_argument("--tick-us", type=int, default=1000, help="lockstep tick (default 1000 us)")
    ap.add_argument("--seed", type=int, default=0, help="potentiometer noise seed")
    ap.add_argument("--pty-link", help="also make this path a symlink to the pty")
    a = ap.parse_args(argv)

    from scout_codegen import load_robot   # the shared model (slow import: after --help)
    from .sim import HilSim

    stop = False

    def on_signal(sig, frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        sim = HilSim(a.elf, load_robot(a.robot), payload=tuple(a.payload), numbers=a.numbers,
                     tick_us=a.tick_us, seed=a.seed, uart="pty", pace=a.pace,
                     pty_link=a.pty_link, record=False, stats=True)
    except (BridgeError, OSError, ValueError) as e:
        print(f"scout_hil: {e}", file=sys.stderr)
        return 1
    print(f"scout_hil: UART0 on {sim.bridge.pty}" + (f" ({a.pty_link})" if a.pty_link else ""),
          flush=True)
    t0 = time.monotonic()
    n = int(round(a.seconds / sim.dt)) if a.seconds > 0 else None
    rc = 0
    try:
        while not stop and (n is None or sim.k < n):
            sim.step()
    except BridgeError as e:
        print(f"scout_hil: {e}", file=sys.stderr)
        rc = 1
    wall = time.monotonic() - t0
    err = sim.close()
    sys.stderr.write("".join(l + "\n" for l in err.splitlines() if "per tick" in l or "real time" in l))
    print(f"scout_hil: {sim.t:.3f} s simulated in {wall:.3f} s", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
