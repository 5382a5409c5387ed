"""The simulator as a library: `scout_hil.start(...)` for a host program (scout-host run without
--port) or a test. See hil_sim/PROTOCOL.md, section "Python API".

    with scout_hil.start("build/firmware/scout.elf", payload=Payload.held_object(0.3)) as sim:
        link = open_your_serial(sim.port)          # uart="pty": a pseudo-terminal path
        ...

    with scout_hil.start(elf, uart="stream", seed=1) as sim:
        s = sim.stream                             # a pyserial-like object on simulated time
        s.write(frame); data = s.read(100)         # reading advances the simulation

uart="pty": the simulation runs in a background thread (paced to `pace` x real time, default
1), the firmware's UART0 on `sim.port`. uart="stream": nothing runs by itself; simulated time
advances only inside `sim.stream.read()` / `recv()` / `advance()`, so a client that keeps its own
time with `sim.stream.now()` (scout_host.link does, over this port) makes the whole run repeat
byte for byte.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

from scout_model.payload import NONE, Payload

from .bridge import BridgeError
from .line_traj import start_pose
from .servo import SERVO_SETS
from .sim import HilSim

REPO = Path(__file__).resolve().parents[2]
DEFAULT_ELF = REPO / "build" / "firmware" / "scout.elf"
DEFAULT_FLASH = REPO / "build" / "hil" / "mega2560.flash"   # board="stock": the board's flash
PTY_RUN_TICKS = 20      # pty mode: ticks per RUN (the bridge serves the pty in between)


class SimSerial:
    """pyserial-like access to UART0 in stream mode, and a port of scout_host.link. Simulated
    time passes only in read(), recv() and advance(); `timeout` is in simulated seconds (None:
    until `size` bytes, 0: one tick when nothing is buffered). Bytes written go to the firmware
    in the next tick."""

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

    def tick(self, n: int = 1) -> None:
        """Advance one lockstep tick, carrying what was written; with n > 1 up to n ticks in
        one exchange, ending early at the first that brings firmware bytes (HilSim.run_ticks)."""
        out = bytes(self._tx)
        self._tx.clear()
        r = self.sim.run_ticks(n, out) if n > 1 else self.sim.step(out)
        if r.uart_out:
            self._rx += r.uart_out
            self.rx_log += r.uart_out

    def schedule_reset(self, at_s: float, kind: str = "watchdog") -> None:
        """A reset at simulated time at_s (in a tick not yet sent): "pin", "watchdog",
        "brown-out", "power-on" or "port-open" (protocol.RESET_KINDS)."""
        self.sim.schedule_reset(int(round(at_s * self.sim.bridge.f_cpu)), kind)

    def advance(self, seconds: float) -> None:
        end = self.sim.k + max(1, int(round(seconds / self.sim.dt)))
        while self.sim.k < end:
            self.tick(end - self.sim.k)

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
                self.tick(self.sim.batch_max)
        elif not self._rx or len(self._rx) < size:
            end = self.sim.k + max(1, int(round(self.timeout / self.sim.dt)))
            while len(self._rx) < size and self.sim.k < end:
                self.tick(end - self.sim.k)
        out = bytes(self._rx[:size])
        del self._rx[:size]
        return out

    def read_all(self) -> bytes:
        out = bytes(self._rx)
        self._rx.clear()
        return out

    def reset_input_buffer(self) -> None:
        self._rx.clear()

    def recv(self, timeout: float = 0.0) -> bytes:
        """The port interface of scout_host.link (host/scout_host/link/port.py): all buffered
        bytes; when none, ticks until some come or `timeout` simulated seconds have passed, one
        tick at least (so that a wait of 0 still moves time on)."""
        if not self._rx:
            end = self.sim.k + max(1, math.ceil(timeout / self.sim.dt - 1e-6))
            while not self._rx and self.sim.k < end:
                self.tick(end - self.sim.k)
        return self.read_all()

    def close(self) -> None:
        self.is_open = False


class HilRun:
    """A started simulator: `.port` (pty path) or `.stream` (SimSerial), `.sim` (HilSim),
    `.stop()`; a context manager.

    uart="pty" runs the lockstep loop in a thread of this process, or with `process=True` in a
    forked child process: a thread shares the interpreter lock with the caller, so a caller
    busy in Python (a host planning a move) slows a paced simulation to ~0.5x real time and
    its wall-clock timing then squeezes simulated time; a process is scheduled on its own. In
    a child `.sim` is the state at the fork (not live); `.time` and `.alive` are live."""

    def __init__(self, sim: HilSim, uart: str, client_timeout: float = 0.0,
                 process: bool = False, boot_s: float = 0.0, stop_at: float | None = None):
        self.sim = sim
        self.uart = uart
        self.port = sim.bridge.pty if uart == "pty" else None
        self.stream = SimSerial(sim) if uart == "stream" else None
        self.error: BaseException | None = None
        self.client_timeout = client_timeout
        self.stop_at = stop_at                 # pty: the loop ends at this simulated time
        self._stop = threading.Event()
        self._thread = None
        self._stopped = False
        self.stderr = ""
        self.wall_start = time.monotonic()
        self._child = None
        if uart == "pty" and boot_s > 0:
            self._boot(boot_s)
        if uart == "pty" and process:
            self._start_child()
        elif uart == "pty":
            self._thread = threading.Thread(target=self._loop, name="scout-hil", daemon=True)
            self._thread.start()

    @property
    def time(self) -> float:
        """Simulated seconds so far."""
        return self._shared_t.value if self._child is not None else self.sim.t

    def now(self) -> float:
        return self.time

    @property
    def alive(self) -> bool:
        if self._child is not None:
            return not self._stopped and self._child.is_alive()
        return not self._stopped and (self._thread is None or self._thread.is_alive())

    def _boot(self, seconds: float) -> None:
        """Run `seconds` flat out before anyone can connect: the client then meets a booted
        firmware holding settled arms, not a start-up whose progress depends on how fast the
        client connects (in pty mode that is wall-clock time)."""
        b = self.sim.bridge
        pace = b.pace
        b.set_pace(0.0)
        self.sim.run(seconds)
        b.set_pace(pace)

    # -- the loop in a child process (process=True) -------------------------------------------
    def _start_child(self) -> None:
        import ctypes
        import multiprocessing as mp
        ctx = mp.get_context("fork")
        self._shared_t = ctx.RawValue(ctypes.c_double, self.sim.t)
        self._shared_stop = ctx.RawValue(ctypes.c_int, 0)
        self._parent_pid = os.getpid()
        self._conn, child_conn = ctx.Pipe(duplex=False)
        self._child = ctx.Process(target=self._child_main, args=(child_conn,), name="scout-hil",
                                  daemon=True)
        self._child.start()
        child_conn.close()
        b = self.sim.bridge.proc
        for f in (b.stdin, b.stdout, b.stderr):   # the child talks to the bridge: with our
            f.close()                             # copies closed, its death gives the bridge EOF

    def _child_main(self, conn) -> None:
        import signal
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the host's: it stops us
        signal.signal(signal.SIGTERM, lambda *a: setattr(self._shared_stop, "value", 1))
        self._loop()
        err = ""
        try:
            err = self.sim.close()
        except BaseException as e:                      # noqa: BLE001 - reported to the parent
            self.error = self.error or e
        try:
            conn.send((repr(self.error) if self.error is not None else None, err))
            conn.close()
        except OSError:                                 # the parent is gone
            pass

    def _stop_child(self) -> str:
        self._shared_stop.value = 1
        self._child.join(10.0)
        if self._child.is_alive():
            self._child.kill()
            self._child.join()
        err, e = "", None
        try:
            if self._conn.poll(0):
                e, err = self._conn.recv()
        except (EOFError, OSError):                # killed before it could report
            pass
        if e is not None and self.error is None:
            self.error = BridgeError(f"simulation process: {e}")
        elif self._child.exitcode and self.error is None:
            self.error = BridgeError(f"simulation process ended with code {self._child.exitcode}")
        self._conn.close()
        p = self.sim.bridge.proc                 # our child: reap it (it saw QUIT or EOF)
        try:
            p.wait(timeout=10.0)
        except Exception:                         # noqa: BLE001
            p.kill()
            p.wait()
        return err

    def _stopping(self) -> bool:
        shared = getattr(self, "_shared_stop", None)
        if shared is None:
            return self._stop.is_set()
        # in the child: also when the parent died without stopping us (killed): no orphan
        return shared.value != 0 or os.getppid() != self._parent_pid

    def _loop(self) -> None:
        last_rx, last_change = 0, 0.0
        shared = getattr(self, "_shared_t", None)
        try:
            while not self._stopping():
                n = PTY_RUN_TICKS
                if self.stop_at is not None:
                    n = min(n, math.ceil((self.stop_at - self.sim.t) / self.sim.dt - 1e-6))
                    if n <= 0:
                        break
                r = self.sim.run_ticks(n, until_frame=False)   # the host is on the pty
                if shared is not None:
                    shared.value = self.sim.t
                if self.client_timeout > 0:
                    if r.rx_fed_total != last_rx:
                        last_rx, last_change = r.rx_fed_total, self.sim.t
                    elif last_rx and self.sim.t - last_change > self.client_timeout:
                        break             # the client left
        except BaseException as e:        # noqa: BLE001 - reported by stop() / .error
            self.error = e

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the simulation thread ends (client left, error); True if it did."""
        if self._child is not None:
            self._child.join(timeout)
            return not self._child.is_alive()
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
        if self._child is not None:
            self.stderr = self._stop_child()
            return self.stderr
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
    return start_pose(robot)


def start(elf=None, *, robot="scout3", arms="both", payload: Payload = NONE,
          servo_set: str = "study", uart: str = "pty", seed: int = 0, pace: float | None = None,
          flexible: bool = False, tick_us: int = 1000, pty_link=None, eeprom=None,
          stiffness_scale: float = 1.0, damping_scale: float = 1.0, q0=None,
          record: bool = False, client_timeout: float = 0.0, bridge=None, process: bool = False,
          boot_s: float = 1.0, board: str = "direct", flash=None, auto_reset: bool | None = None,
          stop_at: float | None = None, **kw) -> HilRun:
    """Start the firmware ELF (default build/firmware/scout.elf) on the simulated robot, or
    with board="stock" a Mega 2560 as shipped, running what its flash file holds.

    robot: a scout_model Robot (the caller's, already loaded) or a description name;
    arms: "both", "left", "right" or a list; payload: a Payload (payload.py): point masses at
    the simulated arms' end effectors, or one object they all hold through stiff
    spring-dampers (grasp.py);
    servo_set: "study" or "datasheet" stall torque / no-load speed; uart: "pty" (background
    thread, `.port`) or "stream" (`.stream`, deterministic); pace: x real time (pty default 1,
    stream default 0 = flat out); seed: potentiometer noise; flexible: flexible-joint plant
    (robot default becomes scout3_flex); q0: start pose per arm, "line_traj" (the study's q(0)),
    or None (each arm's initial_q, else the middle of its joint limits, as on a bench where the
    arms rest until the firmware pulses them); client_timeout (pty): stop when the client has sent
    nothing for this many simulated seconds after it first spoke (0: never); process (pty): run
    the simulation in a child process instead of a thread (see HilRun), for a caller that
    itself computes while the simulation runs paced to real time; boot_s (pty): simulated
    seconds run flat out before start() returns (the firmware boots, the arms settle in its
    hold), as a robot is switched on before its host connects.
    board: "direct" (the ELF is the flash; a reset starts it at once) or "stock" (no ELF: the
    stock bootloader runs first at every reset, the flash is `flash`, default
    build/hil/mega2560.flash, erased below the bootloader until something is flashed through
    `.port` with avrdude, and kept when the simulation stops); auto_reset (pty): a client opening
    the port resets the board, as the Mega's DTR circuit does (default: on with board="stock").
    stop_at (pty): the simulation stops at this simulated time (s, boot included).
    Other keywords go to HilSim (stiffness/damping scales, pot_errors, servo_overrides, ...).
    """
    from scout_model import load_robot
    if uart not in ("pty", "stream"):
        raise ValueError("uart must be 'pty' or 'stream'")
    if servo_set not in SERVO_SETS:
        raise ValueError(f"servo_set must be one of {SERVO_SETS}")
    if isinstance(robot, str):
        robot = load_robot("scout3_flex" if flexible and robot == "scout3" else robot)
    if board == "stock":
        if elf is not None:
            raise ValueError("board='stock' runs what its flash holds: flash the ELF's hex "
                             "through the port (make flash PORT=...), do not pass elf")
        flash = Path(flash) if flash else DEFAULT_FLASH
        flash.parent.mkdir(parents=True, exist_ok=True)
    else:
        if flash is not None:
            raise ValueError("flash= needs board='stock'")
        elf = Path(elf) if elf else DEFAULT_ELF
        if not elf.exists():
            raise FileNotFoundError(f"firmware {elf} not built: run `make firmware`")
    if pace is None:
        pace = 1.0 if uart == "pty" else 0.0
    if isinstance(q0, str):
        if q0 != "line_traj":
            raise ValueError("q0: per-arm joint angles, None, or 'line_traj'")
        q0 = line_traj_start(robot)
    bkw = dict(uart=uart, pace=pace, pty_link=pty_link, eeprom=eeprom, board=board, flash=flash,
               auto_reset=auto_reset)
    if bridge:
        bkw["bridge"] = bridge
    sim = HilSim(elf, robot, arms=arms, payload=payload, q0=q0, tick_us=tick_us,
                 seed=seed, servo_set=servo_set, stiffness_scale=stiffness_scale,
                 damping_scale=damping_scale, flexible=flexible, record=record, **bkw, **kw)
    return HilRun(sim, uart, client_timeout, process=process and uart == "pty",
                  boot_s=boot_s if uart == "pty" else 0.0, stop_at=stop_at)


__all__ = ["start", "HilRun", "SimSerial", "BridgeError", "Payload"]
