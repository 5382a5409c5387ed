"""The firmware-in-the-loop simulator for a command given no --port: the real firmware ELF on a
simulated Mega (hil_sim's library API, `scout_hil.api.start`), UART0 on a pseudo-terminal that
the host opens exactly like a real serial port.

The simulation runs in a child process, paced to real time (`pace`), so the host's wall-clock
heartbeats and timeouts mean what they mean on the robot. (Not a thread: one sharing the
host's interpreter lock ran at ~0.5x real time whenever the host computed, e.g. while planning
the move to the start pose, and the host's wall-clock waits then gave the arms less simulated
time to settle before the start: peaks of 28..32 mm instead of 16 mm under load.) A Ctrl-C
reaches only the host's main thread: the run stops the robot over the link, then the simulator.
For a run with both arms and a load, the simulated arms hold one object through the grasp
model (a closed chain), starting at the trajectory's first pose where the object is grasped.
"""
from __future__ import annotations

from pathlib import Path

from scout_model.payload import Payload

REPO = Path(__file__).resolve().parents[2]
ELF = REPO / "build" / "firmware" / "scout.elf"
BRIDGE = REPO / "build" / "hil" / "scout-bridge"


class SimulatorError(RuntimeError):
    """The simulator could not be started (not built, failed at start)."""


class Simulator:
    def __init__(self, *, elf=None, robot="scout3", payload: Payload = Payload(), q0=None,
                 servo_set: str = "study", pace: float = 1.0, seed: int = 0, log_path=None,
                 board: str = "direct", flash=None, **plant):
        """robot: the host's scout_model Robot (the one it planned with) or a description name;
        payload: what the simulated arms carry (scout_hil.Payload)."""
        self.elf = Path(elf) if elf else ELF
        self.board = board
        self.flash = Path(flash) if flash else None
        self.robot = robot
        self.payload = payload
        self.q0 = q0
        self.servo_set = servo_set
        self.pace = float(pace)
        self.seed = int(seed)
        self.log_path = Path(log_path) if log_path else None
        self.plant = plant              # HilSim keywords: pot_errors, stiffness_scale, ...
        self.run = None
        self.port = None

    def describe(self) -> str:
        load = f", {self.payload.describe()}" if self.payload != Payload() else ""
        if self.board == "stock":
            return (f"a simulated Mega as shipped (stock bootloader, auto-reset on port open) "
                    f"running its flash {self.flash}, UART0 on "
                    f"{self.port}{load}")
        return f"firmware {self.elf} on a simulated Mega, UART0 on {self.port}{load}"

    def _check_flashed(self) -> None:
        """A stock board whose application section is erased only runs its bootloader: say so
        instead of waiting for a firmware that is not there."""
        from scout_hil.api import DEFAULT_FLASH
        from .ihex import APP_SECTION_END
        path = self.flash = self.flash or DEFAULT_FLASH
        try:
            with open(path, "rb") as f:
                app = f.read(APP_SECTION_END)
        except FileNotFoundError:
            app = b""
        except OSError as e:
            raise SimulatorError(f"the simulated board's flash {path}: {e.strerror}") from None
        if not app.strip(b"\xff"):
            raise SimulatorError(f"the simulated board's flash {path} holds no program (erased "
                                 "as shipped): flash it first with `scout-host flash --sim"
                                 + ("`" if path == DEFAULT_FLASH else f" --sim-flash {path}`"))

    def check(self) -> None:
        """What can be known before anything starts (SimulatorError naming what is missing)."""
        if self.board == "stock":
            self._check_flashed()
        elif not self.elf.exists():
            raise SimulatorError(f"firmware {self.elf} not built: run `make firmware` (or pass "
                                 "--port to use a real robot)")
        if not BRIDGE.exists():
            raise SimulatorError(f"simulator bridge {BRIDGE} not built: run `make hil-bridge`")

    def start(self) -> str:
        self.check()
        from .link import dialect
        gen = dialect.path()
        if (self.board != "stock" and gen.exists()
                and gen.stat().st_mtime > self.elf.stat().st_mtime + 1.0):
            import sys
            print(f"warning: {self.elf} is older than the dialect module {gen}: if the dialect "
                  "changed, the firmware will not be recognised (run `make firmware`)",
                  file=sys.stderr)
        try:
            from scout_hil.api import start
            where = (dict(board="stock", flash=self.flash) if self.board == "stock"
                     else dict(elf=self.elf))
            self.run = start(robot=self.robot, arms="both", **where,
                                       payload=self.payload,
                                       q0=self.q0, servo_set=self.servo_set, uart="pty",
                                       pace=self.pace, seed=self.seed, process=True,
                                       **self.plant)
        except ImportError as e:
            raise SimulatorError(f"the simulator package scout_hil is not usable: {e}") from None
        except Exception as e:          # BridgeError, OSError, ValueError from the simulator
            raise SimulatorError(f"the simulator did not start: {e}") from None
        self.port = self.run.port
        return self.port

    def alive(self) -> bool:
        return self.run is not None and self.run.alive

    def sim_time(self) -> float | None:
        """Simulated seconds so far (None when not running)."""
        return None if self.run is None else self.run.time

    def error(self):
        return None if self.run is None else self.run.error

    def bridge_pid(self) -> int | None:
        try:
            return self.run.sim.bridge.proc.pid
        except AttributeError:
            return None

    def stop(self) -> None:
        if self.run is None:
            return
        text = self.run.stop()
        if self.log_path is not None:
            err = self.run.error
            self.log_path.write_text((text or "") + (f"\nsimulation thread: {err!r}\n" if err else ""))
        self.run = None

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
