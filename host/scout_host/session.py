"""One connection for a command: a real Mega on --port, or the simulator started for the
command when no port is given; the command-line options every robot command shares.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from scout_hil.servo import DRIVES, SERVO_SETS
from scout_model.payload import Payload

from .errors import UserError
from .link import DialectError, Link, LinkError, reset_cause_text
from .simulator import Simulator, SimulatorError

DEFAULT_BAUD = 115200
SIGN_KEY_ENV = "SCOUT_SIGN_KEY"


def add_link_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("robot connection (default: the simulator, started for this command)")
    x = g.add_mutually_exclusive_group()
    x.add_argument("--port", metavar="DEV", help="serial port of a real Mega, e.g. /dev/ttyACM0")
    x.add_argument("--sim", action="store_true",
                   help="run on the firmware-in-the-loop simulator (the default without --port)")
    g.add_argument("--baud", type=int, default=DEFAULT_BAUD, metavar="N",
                   help=f"serial speed (default {DEFAULT_BAUD})")
    g.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for the firmware's HEARTBEAT (default 5; a Mega resets "
                        "when the port opens and boots in about 2 s)")
    g.add_argument("--link-timeout", type=float, default=2.0, metavar="S",
                   help="seconds without any frame from the firmware before the link counts as "
                        "lost (default 2; it sends telemetry at 20 Hz)")
    g.add_argument("--sim-pace", type=float, default=1.0, metavar="X",
                   help="simulator speed, times real time (default 1)")
    g.add_argument("--sim-numbers", choices=SERVO_SETS, default="study",
                   help="simulated servos: the study's stall torques / speeds or the datasheet's")
    g.add_argument("--sim-drive", choices=DRIVES, default=None,
                   help="simulated servos' amplifier: coast or brake in the PWM off-time, or pd "
                        "(the P+D loop clipped to the motor line); default the description's")
    g.add_argument("--sign-key", metavar="FILE", default=os.environ.get(SIGN_KEY_ENV),
                   help="sign every command with the key in FILE (64 hex digits; MAVLink 2 "
                        f"signing), for a robot provisioned with `scout-host signing setup` "
                        f"(default ${SIGN_KEY_ENV})")
    g.add_argument("--elf", metavar="FILE", help="firmware ELF for the simulator "
                                                 "(default build/firmware/scout.elf)")
    g.add_argument("--sim-board", choices=("direct", "stock"), default="direct",
                   help="direct (default): the simulated Mega runs --elf from its reset vector; "
                        "stock: as shipped, the stock bootloader first and the port's auto-reset, "
                        "running what `scout-host flash --sim` wrote to its flash")
    g.add_argument("--sim-flash", metavar="FILE",
                   help="--sim-board stock: the board's flash file (default the one "
                        "`scout-host flash --sim` writes)")


class Session:
    """Context manager: start the simulator if needed, open the link, identify the firmware.
    `taps` (e.g. a .tlog writer) see every frame from the first one."""

    def __init__(self, args, *, robot="scout3", payload: Payload = Payload(), q0=None,
                 log_dir=None, recorder=None, say=print):
        """robot (the Robot the command planned with, or a description name) and payload
        (scout_hil.Payload) are what the simulator simulates when no --port is given."""
        self.args = args
        self.robot = robot
        self.payload = payload
        self.q0 = q0
        self.log_dir = Path(log_dir) if log_dir else None
        self.recorder = recorder
        self.say = say
        self.sim = None
        self.link = None
        self.firmware = None

    @property
    def simulated(self) -> bool:
        return not getattr(self.args, "port", None)

    def __enter__(self) -> "Session":
        a = self.args
        try:
            key = None
            if getattr(a, "sign_key", None):
                from .link.signing import KeyFileError, load_key
                try:
                    key = load_key(a.sign_key)
                except KeyFileError as e:
                    raise UserError(str(e)) from None
            port = a.port
            if self.simulated:
                log = self.log_dir / "sim.log" if self.log_dir else None
                self.sim = Simulator(elf=a.elf, robot=self.robot, payload=self.payload,
                                     q0=self.q0, servo_set=a.sim_numbers,
                                     pace=a.sim_pace, log_path=log,
                                     drive=getattr(a, "sim_drive", None),
                                     board=getattr(a, "sim_board", "direct"),
                                     flash=getattr(a, "sim_flash", None))
                self.sim.check()              # bad input is told before anything starts
                port = self.sim.start()
                self.say(f"simulator: {self.sim.describe()}")
            self.link = Link(port, a.baud, sign_key=key)
            if self.recorder is not None:
                self.recorder.attach(self.link)
            self.firmware = self.link.connect(a.connect_timeout)
            if self.firmware.open_to_boot_s is not None:
                self.say(reset_on_open_note(self.link, self.firmware))
        except (LinkError, DialectError, SimulatorError) as e:
            self.__exit__(None, None, None)
            raise UserError(str(e)) from None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self.link is not None:
            self.link.close()
        if self.sim is not None:
            self.sim.stop()


def reset_on_open_note(link: Link, fw) -> str:
    """What a restart caused by opening the port did, and how to stop it (a real Mega resets
    when its port opens; the firmware booted after the open)."""
    cause = reset_cause_text(link.mavlink, fw.status.reset_cause)
    return (f"note: opening {link.port.name} restarted the board (the Mega's auto-reset: opening "
            f"the port pulses DTR, which resets it): the firmware started {fw.open_to_boot_s:.2f} s "
            f"after the open and reports: {cause}. Until then the servos had no pulses, so arms "
            "not resting on something dropped; the firmware now holds them where they are. To "
            "connect without a restart, cut the board's RESET-EN trace or fit 10 uF between "
            "RESET and GND (firmware/README.md, \"Resets\").")

