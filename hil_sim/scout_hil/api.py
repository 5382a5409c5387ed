"""The simulator as a library: `scout_hil.start(...)` for a host program (scout-host run without
--port) or a test. See hil_sim/PROTOCOL.md, section "Python API".

    with scout_hil.start("build/firmware/scout.elf", arms="both", payload=0.3, grasp="spring") as sim:
        link = open_your_serial(sim.port)          # uart="pty": a pseudo-terminal path
        ...

    with scout_hil.start(elf, uart="stream", seed=1) as sim:
        s = sim.stream                             # a pyserial-like object on simulated time
        s.write(frame); data = s.read(100)         # reading advances the simulation

uart="pty": the simulation runs in a background thread (paced to `pace` x real time, default
1), the firmware's UART0 on `sim.port`. uart="stream": nothing runs by itself; simulated time
advances only inside `sim.stream.read()` / `poll_bytes()` / `advance()`, so a client that keeps
its own time with `sim.stream.now()` makes the whole run repeat byte for byte.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from .bridge import BridgeError
from .sim import HilSim

REPO = Path(__file__).resolve().parents[2]
DEFAULT_ELF = REPO / "build" / "firmware" / "scout.elf"
GRASPS = ("spring", "none")
SERVO_SETS = ("study", "datasheet")


class SimSerial:
    """pyserial-like access to UART0 in stream mode. Simulated time passes only in read(),
    poll_bytes() and advance(); `timeout` is in simulated seconds (None: until `size` bytes,
    0: one tick when nothing is buffered). Bytes written go to the firmware in the next tick."""

    def __init__(self, sim: HilSim, timeout: float | None = 0.0):
        self.sim = sim
        self.timeout = timeout
        self._rx = bytearray()
        self._tx = bytearray()
        self.is_open = True
        self.name = "scout-hil-stream"
        self.baudrate = 115200
        self.tx_log = bytearray()     # every byte the host wrote, in order
        self.rx_log = bytearray()     # every byte the firmware sent, in order

    # -- time -------------------------------------------------------------------------------
    def now(self) -> float:
        """Simulated seconds since the start."""
        return self.sim.t

    def tick(self) -> None:
        """Advance one lockstep tick, carrying what was written."""
        out = bytes(self._tx)
        self._tx.clear()
        r = self.sim.step(out)
        if r.uart_out:
            self._rx += r.uart_out
            self.rx_log += r.uart_out

    def schedule_reset(self, at_s: float, kind: str = "watchdog") -> None:
        """A reset ("pin" or "watchdog") at simulated time at_s (in a tick not yet sent)."""
        self.sim.schedule_reset(int(round(at_s * self.sim.bridge.f_cpu)), kind)

    def advance(self, seconds: float) -> None:
        end = self.sim.k + max(1, int(round(seconds / self.sim.dt)))
        while self.sim.k < end:
            self.tick()

    # -- pyserial subset --------------------------------------------------------------------
    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def write(self, data) -> int:
        data = bytes(data)
        self._tx += data
        self.tx_log += data
        return len(data)

    def flush(self) -> None:
        pass

    def read(self, size: int = 1) -> bytes:
        if self.timeout is None:
            while len(self._rx) < size:
                self.tick()
        elif not self._rx or len(self._rx) < size:
            end = self.sim.k + max(1, int(round(self.timeout / self.sim.dt)))
            while len(self._rx) < size and self.sim.k < end:
                self.tick()
        out = bytes(self._rx[:size])
        del self._rx[:size]
        return out

    def read_all(self) -> bytes:
        out = bytes(self._rx)
        self._rx.clear()
        return out

    def reset_input_buffer(self) -> None:
        self._rx.clear()

    def poll_bytes(self, wait: float = 0.0) -> bytes:
        """All buffered bytes; when none, one tick first (mavclient's port interface)."""
        if not self._rx:
            self.tick()
        return self.read_all()

    def close(self) -> None:
        self.is_open = False


class HilRun:
    """A started simulator: `.port` (pty path) or `.stream` (SimSerial), `.sim` (HilSim),
    `.stop()`; a context manager."""

    def __init__(self, sim: HilSim, uart: str, client_timeout: float = 0.0):
        self.sim = sim
        self.uart = uart
        self.port = sim.bridge.pty if uart == "pty" else None
        self.stream = SimSerial(sim) if uart == "stream" else None
        self.error: BaseException | None = None
        self.client_timeout = client_timeout
        self.stop_at: float | None = None      # pty: the thread ends at this simulated time
        self._stop = threading.Event()
        self._thread = None
        self._stopped = False
        self.stderr = ""
        self.wall_start = time.monotonic()
        if uart == "pty":
            self._thread = threading.Thread(target=self._loop, name="scout-hil", daemon=True)
            self._thread.start()

    @property
    def time(self) -> float:
        """Simulated seconds so far."""
        return self.sim.t

    def now(self) -> float:
        return self.sim.t

    @property
    def alive(self) -> bool:
        return not self._stopped and (self._thread is None or self._thread.is_alive())

    def _loop(self) -> None:
        last_rx, last_change = 0, 0.0
        try:
            while not self._stop.is_set():
                if self.stop_at is not None and self.sim.t >= self.stop_at - 1e-9:
                    break
                r = self.sim.step()
                if self.client_timeout > 0:
                    if r.rx_fed_total != last_rx:
                        last_rx, last_change = r.rx_fed_total, self.sim.t
                    elif last_rx and self.sim.t - last_change > self.client_timeout:
                        break             # the client left
        except BaseException as e:        # noqa: BLE001 - reported by stop() / .error
            self.error = e

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the simulation thread ends (client left, error); True if it did."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def stop(self) -> str:
        """Stop the simulation and the bridge (idempotent); returns the bridge's stderr."""
        if self._stopped:
            return self.stderr
        self._stopped = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(10.0)
        self.stderr = self.sim.close()
        if self.stream is not None:
            self.stream.close()
        return self.stderr

    close = stop

    def __enter__(self) -> "HilRun":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def line_traj_start(robot):
    """line_traj's start pose (the study's stated q(0)), every arm."""
    from .experiment import start_pose
    return start_pose(robot)


def start(elf=None, *, robot="scout3", arms="both", payload=0.0, grasp=None,
          servo_set: str = "study", uart: str = "pty", seed: int = 0, pace: float | None = None,
          flexible: bool = False, tick_us: int = 1000, pty_link=None, eeprom=None,
          stiffness_scale: float = 1.0, damping_scale: float = 1.0, q0=None,
          record: bool = False, client_timeout: float = 0.0, bridge=None, **kw) -> HilRun:
    """Start the firmware ELF (default build/firmware/scout.elf) on the simulated robot.

    robot: description name or a scout_codegen Robot; arms: "both", "left", "right" or a list;
    payload: kg, one number (each simulated arm, or the grasped object) or one per arm;
    grasp: "spring" (the simulated arms hold one object of mass `payload` through stiff
    spring-dampers, grasp.py) or None / "none" (each arm carries its payload as a point mass);
    servo_set: "study" or "datasheet" stall torque / no-load speed; uart: "pty" (background
    thread, `.port`) or "stream" (`.stream`, deterministic); pace: x real time (pty default 1,
    stream default 0 = flat out); seed: potentiometer noise; flexible: flexible-joint plant
    (robot default becomes scout3_flex); q0: start pose per arm, "line_traj" (the study's q(0)),
    or None (each arm's initial_q, else the middle of its joint limits, as on a bench where the
    arms rest until the firmware pulses them); client_timeout (pty): stop when the client has sent
    nothing for this many simulated seconds after it first spoke (0: never).
    Other keywords go to HilSim (stiffness/damping scales, pot_errors, servo_overrides, ...).
    """
    from scout_codegen import load_robot
    if uart not in ("pty", "stream"):
        raise ValueError("uart must be 'pty' or 'stream'")
    if servo_set not in SERVO_SETS:
        raise ValueError(f"servo_set must be one of {SERVO_SETS}")
    if grasp not in (None, False, True) + GRASPS:
        raise ValueError(f"grasp must be one of {GRASPS} or None")
    grasp = grasp in (True, "spring")
    if isinstance(robot, str):
        robot = load_robot("scout3_flex" if flexible and robot == "scout3" else robot)
    elf = Path(elf) if elf else DEFAULT_ELF
    if not elf.exists():
        raise FileNotFoundError(f"firmware {elf} not built: run `make firmware`")
    if pace is None:
        pace = 1.0 if uart == "pty" else 0.0
    if isinstance(q0, str):
        if q0 != "line_traj":
            raise ValueError("q0: per-arm joint angles, None, or 'line_traj'")
        q0 = line_traj_start(robot)
    bkw = dict(uart=uart, pace=pace, pty_link=pty_link, eeprom=eeprom)
    if bridge:
        bkw["bridge"] = bridge
    sim = HilSim(elf, robot, arms=arms, payload=payload, grasp=grasp, q0=q0, tick_us=tick_us,
                 seed=seed, numbers=servo_set, stiffness_scale=stiffness_scale,
                 damping_scale=damping_scale, flexible=flexible, record=record, **bkw, **kw)
    return HilRun(sim, uart, client_timeout)


__all__ = ["start", "HilRun", "SimSerial", "BridgeError"]
