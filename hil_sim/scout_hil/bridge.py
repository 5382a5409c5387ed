"""Lockstep driver of the scout-bridge subprocess (protocol: hil_sim/PROTOCOL.md)."""

from __future__ import annotations

import os
import re
import select
import struct
import subprocess
import time
from pathlib import Path

import numpy as np

from .protocol import (BOARDS, BridgeError, ERROR, HEADER, HELLO, MAX_PAYLOAD, MAX_TICK_CYCLES,
                       MAX_UART_PER_TICK, NO_RESET, N_ADC, N_SERVO, PACE, PEEK, PEEK_REPLY, PLANT,
                       PLANT_REPLY, PROTO_VERSION, QUIT, RESET_KINDS, RUN, RUN_HEAD, RUN_REPLY,
                       TICK, TICK_HEAD, TICK_REPLY, TickReply,
                       parse_tick_reply)

SPIN_S = 200e-6     # how long _fill polls for a reply before it sleeps (wall time only)

REPO = Path(__file__).resolve().parents[2]
DEFAULT_BRIDGE = REPO / "build" / "hil" / "scout-bridge"


def parse_stats(log: str) -> dict:
    """What the bridge's --stats lines (stderr at exit) say: the firmware's awake share and
    cycles, and the wall seconds it spent simulating (not waiting for the plant)."""
    out = {}
    m = re.search(r"firmware awake ([\d.]+) % of the simulated cycles \((\d+) of (\d+)\)", log)
    if m:
        out.update(firmware_awake_pct=float(m.group(1)), awake_cycles=int(m.group(2)))
    m = re.search(r"simulating ([\d.]+) s \(effective", log)
    if m:
        out["simulating_s"] = float(m.group(1))
    return out


class Bridge:
    """One scout-bridge process running one ELF.

    `tick()` advances the simulated MCU by a number of cycles with the given ADC inputs and
    returns what happened; `send_tick()` / `recv_reply()` split it so a plant can compute
    while the bridge simulates (one tick of pipelining). Every wait is bounded by `timeout`.
    """

    def __init__(self, elf: str | os.PathLike | None, *, uart: str = "stream", pace: float = 0.0,
                 bridge: str | os.PathLike | None = None, servo_pins: str | None = None,
                 marker_pins: str | None = None, attach_window_us: int | None = None,
                 hold_rx: bool = False, pty_link: str | None = None, timeout: float = 30.0,
                 eeprom: str | os.PathLike | None = None,
                 stats: bool = False, profile: str | os.PathLike | None = None,
                 run_cycle_limit: int | None = None, spin_us: int | None = None,
                 board: str = "direct", flash: str | os.PathLike | None = None,
                 bootloader: str | os.PathLike | None = None, fuses: str | None = None,
                 auto_reset: bool | None = None, log: bytearray | None = None):
        exe = Path(bridge) if bridge else DEFAULT_BRIDGE
        if not exe.exists():
            raise BridgeError(f"{exe} not built: run `make hil-bridge`")
        if uart not in ("stream", "pty"):
            raise ValueError("uart must be 'stream' or 'pty'")
        if board not in BOARDS:
            raise ValueError(f"board must be one of {BOARDS}")
        if (board == "stock") != (elf is None):
            raise ValueError("board='stock' runs its flash file (no ELF); board='direct' needs an ELF")
        if board == "stock" and flash is None:
            raise ValueError("board='stock' needs flash=FILE (the board's flash, kept across runs)")
        cmd = [str(exe), "--uart", uart, "--io-timeout-ms", str(int(timeout * 1000) + 1000)]
        if pace:
            cmd += ["--pace", repr(float(pace))]
        if servo_pins:
            cmd += ["--servo-pins", servo_pins]
        if marker_pins:
            cmd += ["--marker-pins", marker_pins]
        if attach_window_us:
            cmd += ["--attach-window-us", str(int(attach_window_us))]
        if hold_rx:
            cmd += ["--hold-rx"]
        if pty_link:
            cmd += ["--pty-link", str(pty_link)]
        if eeprom:
            cmd += ["--eeprom", str(eeprom)]
        if stats:
            cmd += ["--stats"]
        if profile:
            cmd += ["--profile", str(profile)]
        if run_cycle_limit is not None:
            cmd += ["--run-cycle-limit", str(int(run_cycle_limit))]
        if spin_us is not None:
            cmd += ["--spin-us", str(int(spin_us))]
        if board == "stock":
            cmd += ["--board", "stock", "--flash", str(flash)]
            if bootloader:
                cmd += ["--bootloader", str(bootloader)]
            if fuses:
                cmd += ["--fuses", fuses]
        if auto_reset is not None:
            cmd += ["--auto-reset", "on" if auto_reset else "off"]
        if elf is not None:
            cmd.append(str(elf))
        self.board = board
        self.timeout = timeout
        self.uart_mode = uart
        self.pace = float(pace or 0.0)
        # its own session: a terminal's Ctrl-C reaches the plant, which then stops the bridge
        # with QUIT; if the plant dies the bridge sees EOF on stdin and exits
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, bufsize=0, start_new_session=True)
        self._out = self.proc.stdout.fileno()
        self._in = self.proc.stdin.fileno()
        self._err = self.proc.stderr.fileno()
        os.set_blocking(self._err, False)
        os.set_blocking(self._out, False)
        os.set_blocking(self._in, False)
        self._rbuf = bytearray()
        self._rpos = 0
        self.stderr_text = b""
        self.log = log  # when a bytearray, every reply payload is appended (determinism checks)
        self._inflight = 0
        self._spin = True
        self._closed = False
        try:
            t, p = self._read_msg()
            if t != HELLO:
                raise BridgeError(f"expected HELLO, got type {t:#x}: {p[:200]!r}")
            version, self.f_cpu, n_servo, n_adc, self.n_markers, mode, self.attach_window_cycles = \
                struct.unpack_from("<IIBBBBI", p, 0)
            if version != PROTO_VERSION or n_servo != N_SERVO or n_adc != N_ADC:
                raise BridgeError(f"bridge speaks protocol {version} with {n_servo} servos, "
                                  f"{n_adc} ADC channels; this driver wants {PROTO_VERSION}/6/6")
        except BaseException:
            self.proc.kill()
            self.proc.wait()
            for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                f.close()
            raise
        self.pty = p[16:].decode() or None
        self.cycle = 0
        self.ticks = 0

    # -- low level ---------------------------------------------------------------------
    def _drain_stderr(self) -> None:
        try:
            while True:
                chunk = os.read(self._err, 65536)
                if not chunk:
                    break
                self.stderr_text = (self.stderr_text + chunk)[-65536:]
        except (BlockingIOError, OSError):
            pass

    def _fill(self, n: int) -> None:
        """Read until the buffer holds n bytes (a whole reply usually arrives in one read)."""
        deadline = None
        while len(self._rbuf) - self._rpos < n:
            try:
                chunk = os.read(self._out, 262144)
            except BlockingIOError:
                if deadline is None:
                    deadline = time.monotonic() + self.timeout
                    if not self.pace and self._spin and self._spin_for_reply():
                        continue
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BridgeError(f"bridge silent for {self.timeout} s")
                r, _, _ = select.select([self._out, self._err], [], [], left)
                if self._err in r:
                    self._drain_stderr()
                continue
            if not chunk:
                self._drain_stderr()
                raise BridgeError("bridge exited: " + self.stderr_text.decode(errors="replace")[-2000:])
            if self._rpos:
                del self._rbuf[:self._rpos]
                self._rpos = 0
            self._rbuf += chunk

    def _spin_for_reply(self) -> bool:
        """Poll for the bridge's output up to SPIN_S without sleeping: in lockstep the reply is
        usually microseconds away, and a process that sleeps on it wakes tens of them late.
        Not when paced: the reply then waits for the wall clock anyway."""
        end = time.perf_counter() + SPIN_S
        while time.perf_counter() < end:
            if select.select([self._out], [], [], 0)[0]:
                return True
        return False

    def _read_msg(self) -> tuple[int, bytes]:
        self._fill(4)
        t, _, n = HEADER.unpack_from(self._rbuf, self._rpos)
        self._fill(4 + n)
        p = bytes(self._rbuf[self._rpos + 4:self._rpos + 4 + n])
        self._rpos += 4 + n
        if t == ERROR:
            raise BridgeError("bridge: " + p.decode(errors="replace"))
        return t, p

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        deadline = None
        while view:
            try:
                n = os.write(self._in, view)
                view = view[n:]
                continue
            except BlockingIOError:
                pass
            except BrokenPipeError:
                self._drain_stderr()
                raise BridgeError("bridge exited: " + self.stderr_text.decode(errors="replace")[-2000:])
            if deadline is None:
                deadline = time.monotonic() + self.timeout
            left = deadline - time.monotonic()
            if left <= 0:
                raise BridgeError(f"bridge not reading for {self.timeout} s")
            select.select([], [self._in], [], left)

    # -- lockstep ----------------------------------------------------------------------
    def send_tick(self, adc_mv, cycles: int = 16000, uart_in: bytes = b"",
                  reset_at: int | None = None, reset_kind: str = "pin") -> None:
        """Queue one tick: `cycles` CPU cycles with ADC0..5 at `adc_mv` millivolts; with
        reset_at, a reset that many cycles into the tick: "pin" (RESET pulled, MCUSR.EXTRF) or
        "watchdog" (a watchdog time-out injected, MCUSR.WDRF)."""
        if not 0 < cycles <= MAX_TICK_CYCLES:
            raise ValueError("cycles must be 1..16000000")
        if uart_in and self.uart_mode != "stream":
            raise ValueError("uart_in needs uart='stream'")
        if len(uart_in) > MAX_UART_PER_TICK:
            raise ValueError(f"at most {MAX_UART_PER_TICK} UART bytes per tick")
        if reset_at is not None and not 0 <= reset_at < cycles:
            raise ValueError("reset_at must be within the tick")
        if reset_kind not in RESET_KINDS:
            raise ValueError(f"reset_kind must be one of {tuple(RESET_KINDS)}")
        mv = np.clip(adc_mv, 0, 5000).tolist() if isinstance(adc_mv, np.ndarray) else \
            [min(5000, max(0, int(v))) for v in adc_mv]
        if len(mv) != N_ADC:
            raise ValueError("6 ADC values")
        r = NO_RESET if reset_at is None else reset_at | (RESET_KINDS[reset_kind] << 24)
        body = TICK_HEAD.pack(cycles, r, *mv, len(uart_in))
        self._write(HEADER.pack(TICK, 0, len(body) + len(uart_in)) + body + bytes(uart_in))
        self._inflight += 1

    def send_tick_fast(self, mv: list, cycles: int, uart_in: bytes = b"",
                       reset_word: int = NO_RESET) -> None:
        """send_tick() without its checks, for a plant that guarantees them: mv a list of six
        ints in 0..5000, reset_word the raw TICK.reset_at field (NO_RESET for none)."""
        n = len(uart_in)
        self._write(HEADER.pack(TICK, 0, 22 + n) + TICK_HEAD.pack(cycles, reset_word, *mv, n) + uart_in)
        self._inflight += 1

    def recv_reply(self) -> TickReply:
        if not self._inflight:
            raise BridgeError("no tick in flight")
        t, p = self._read_msg()
        if t != TICK_REPLY:
            raise BridgeError(f"expected TICK_REPLY, got type {t:#x}")
        self._inflight -= 1
        if self.log is not None:
            self.log += p
        r = parse_tick_reply(p)
        self.cycle = r.cycle
        self.ticks += 1
        if self.ticks % 1024 == 0:
            self._drain_stderr()       # keep the bridge's stderr pipe from ever filling
        return r

    def tick(self, adc_mv, cycles: int = 16000, uart_in: bytes = b"",
             reset_at: int | None = None, reset_kind: str = "pin") -> TickReply:
        self.send_tick(adc_mv, cycles, uart_in, reset_at, reset_kind)
        return self.recv_reply()

    # -- the plant in the bridge (PROTOCOL.md "PLANT", "RUN") ------------------------------
    def load_plant(self, lib: str, dyn: str, kin: str, plant_t: bytes) -> None:
        """Hand the bridge the plant library (plant_rhs.c + plant_tick.c), the model's and the
        kinematics' libraries (kin "" for none) and the plant's plant_t, to step it itself."""
        if self._inflight:
            raise BridgeError("PLANT with a tick in flight")
        body = b"".join(struct.pack("<H", len(x)) + x for x in
                        (os.fsencode(lib), os.fsencode(dyn), os.fsencode(kin)))
        body += struct.pack("<I", len(plant_t)) + plant_t
        self._write(HEADER.pack(PLANT, 0, len(body)) + body)
        t, _ = self._read_msg()
        if t != PLANT_REPLY:
            raise BridgeError(f"expected PLANT_REPLY, got type {t:#x}")

    def run(self, n: int, cycles: int, reset_word: int, uart_in: bytes, flags: int,
            dt: float, substeps: int, state: np.ndarray, noise: np.ndarray) -> bytes:
        """Up to n ticks with the plant stepped by the bridge from `state` (PROTOCOL.md "RUN";
        flags RUN_RECORD, RUN_UNTIL_FRAME): returns the RUN_REPLY payload; the last tick's
        TICK_REPLY is then in flight."""
        if self._inflight:
            raise BridgeError("RUN with a tick in flight")
        body = RUN_HEAD.pack(n, cycles, reset_word, len(uart_in), flags, 0, dt, substeps, 0)
        body += np.ascontiguousarray(state, dtype="<f8").tobytes()
        body += np.ascontiguousarray(noise, dtype="<f8").tobytes() + bytes(uart_in)
        if len(body) > MAX_PAYLOAD:
            raise ValueError(f"RUN of {n} ticks exceeds a message")
        self._write(HEADER.pack(RUN, 0, len(body)) + body)
        self._spin = False                # a RUN takes milliseconds: sleep on the pipe at once
        try:
            t, p = self._read_msg()
        finally:
            self._spin = True
        if t != RUN_REPLY:
            raise BridgeError(f"expected RUN_REPLY, got type {t:#x}")
        if self.log is not None:
            self.log += p
        self._inflight = 1
        self._drain_stderr()
        return p

    def set_pace(self, pace: float) -> None:
        """x real time from the next TICK on (0 = flat out); the pacing clock restarts there."""
        self.pace = float(pace)
        self._write(HEADER.pack(PACE, 0, 8) + struct.pack("<d", self.pace))

    def peek(self, addr: int, n: int) -> bytes:
        """Read n bytes of the MCU's data space (registers, I/O, SRAM) between ticks."""
        while self._inflight:
            self.recv_reply()
        self._write(HEADER.pack(PEEK, 0, 4) + struct.pack("<HH", addr, n))
        t, p = self._read_msg()
        if t != PEEK_REPLY:
            raise BridgeError(f"expected PEEK_REPLY, got type {t:#x}")
        return p[2:]

    def close(self) -> str:
        """Stop the bridge (QUIT, then wait); returns its stderr."""
        if self._closed:
            return self.stderr_text.decode(errors="replace")
        self._closed = True
        try:
            while self._inflight:
                self.recv_reply()
            self._write(HEADER.pack(QUIT, 0, 0))
            self._read_msg()
        except (BridgeError, OSError):
            pass
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=self.timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.set_blocking(self._err, True)
        rest = self.proc.stderr.read() or b""
        self.stderr_text += rest
        self.proc.stdout.close()
        self.proc.stderr.close()
        return self.stderr_text.decode(errors="replace")

    def __enter__(self) -> "Bridge":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
