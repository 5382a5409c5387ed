"""`scout-host flash`: write the firmware to a Mega through its bootloader (wraps `make flash`)."""
from __future__ import annotations

import argparse
import os
import subprocess
from pathlib import Path

from .cli import UserError

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = """examples:
  scout-host flash --port /dev/ttyACM0
  scout-host flash --port /dev/ttyACM0 --law closed      # another generated law

It runs `make flash PORT=DEV [LAW=...]` in the repository: the firmware is rebuilt if needed and
written with avrdude (-p atmega2560 -c wiring -b 115200 -D). The port is checked first.
"""


def register(sub) -> None:
    p = sub.add_parser("flash", help="build and flash the firmware to a Mega (make flash)",
                       description=__doc__, epilog=EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", required=True, metavar="DEV", help="the Mega's serial port")
    p.add_argument("--law", metavar="LAW", help="control law to build (make's LAW=, default psa1g40q)")
    p.set_defaults(fn=cmd_flash)


def cmd_flash(args) -> int:
    if not (REPO / "Makefile").exists():
        raise UserError(f"{REPO}: no Makefile: flash needs the Scout source tree")
    if not os.path.exists(args.port):
        raise UserError(f"serial port {args.port} does not exist (is the Mega plugged in? try: "
                        "ls /dev/ttyACM* /dev/ttyUSB*)")
    cmd = ["make", "-C", str(REPO), "flash", f"PORT={args.port}"]
    if args.law:
        cmd.append(f"LAW={args.law}")
    print("+ " + " ".join(cmd), flush=True)
    try:
        return subprocess.run(cmd).returncode
    except FileNotFoundError:
        raise UserError("make not found: install it (apt-get install make)") from None
