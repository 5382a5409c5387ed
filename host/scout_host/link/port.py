"""The byte ports a Link runs over, each with the clock that its waits are measured on.

A port has `name` and five methods:
- `now()`: seconds on the port's clock. Every wait, timeout, heartbeat period and round trip of
  the link is measured on it, so a link over a simulated port keeps simulated time throughout.
- `recv(timeout)`: the bytes that have arrived; when none have, waits up to `timeout` seconds of
  that clock for some. b"" when none came; LinkLost when the port is gone.
- `write(data)`: all of it, or LinkLost.
- `reset_input_buffer()`: drop what arrived before (stale bytes nobody read).
- `close()`.

SerialPort is a serial device through pyserial: a board's USB serial port, or the simulator's
pty (opened the same way). Its clock is the wall clock, or another one given to it: the
simulator's simulated time, for a run over the pty that must mean the same at any pace.

The simulator's in-process stream (scout_hil's SimSerial, uart="stream") is a port of its own
making: simulated time passes only inside its recv(), at least one lockstep tick per call, so a
run over it is a pure function of its inputs. The link does not import it; it knows ports only
by the methods above, which is also what lets a test script a port.
"""
from __future__ import annotations

import errno
import os
import select
import time

from .errors import LinkError, LinkLost
from .ports import PortError, check_port

SLICE_S = 0.002          # wall-clock slice of a wait on another clock (it may run faster)
CLOCK_STALL_S = 5.0      # wall seconds without the other clock moving: it stopped


class SerialPort:
    """A serial device (or pty) opened exclusively, raw, non-blocking."""

    def __init__(self, path: str, baud: int = 115200, clock=None):
        self.name = str(path)
        self.baud = baud
        self.clock = clock
        self._ser = _open_serial(self.name, baud)
        self._fd = self._ser.fileno()

    def now(self) -> float:
        return self.clock() if self.clock is not None else time.monotonic()

    def recv(self, timeout: float) -> bytes:
        if self.clock is None:
            return self._read(timeout)
        deadline = self.clock() + timeout
        seen, moved = self.clock(), time.monotonic()
        while True:
            data = self._read(SLICE_S)
            now = self.clock()
            if data or now >= deadline:
                return data
            if now != seen:
                seen, moved = now, time.monotonic()
            elif time.monotonic() - moved > CLOCK_STALL_S:
                raise LinkLost(f"{self.name}: the port's clock stopped (simulation ended?)")

    def _read(self, timeout: float) -> bytes:
        try:
            r, _, _ = select.select([self._fd], [], [], max(0.0, timeout))
            if not r:
                return b""
            data = os.read(self._fd, 65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as e:
            # whichever call notices first says it the same way: EOF, EIO, a failed write
            raise LinkLost(f"{self.name}: read failed ({e.strerror or e}): device disconnected "
                           "(or the simulator stopped)") from None
        if not data:
            raise LinkLost(f"{self.name}: end of file: device disconnected")
        return data

    def write(self, data: bytes) -> None:
        import serial
        try:
            self._ser.write(data)
        except serial.SerialTimeoutException:
            raise LinkLost(f"{self.name}: writes blocked for 2 s (device not reading)") from None
        except (serial.SerialException, OSError) as e:
            raise LinkLost(f"{self.name}: write failed ({e}): device disconnected") from None

    def reset_input_buffer(self) -> None:
        self._ser.reset_input_buffer()

    def close(self) -> None:
        self._ser.close()


class PortOver:
    """A port over another port, on its clock: the base of ports that change what passes (the
    benches' fault injection and garbage), which give write() and recv()."""

    def __init__(self, port, what: str):
        self.port = port
        self.name = f"{getattr(port, 'name', 'port')} {what}"

    def now(self) -> float:
        return self.port.now()

    def reset_input_buffer(self) -> None:
        self.port.reset_input_buffer()

    def close(self) -> None:
        self.port.close()


def _open_serial(port: str, baud: int):
    import serial
    try:
        check_port(port)
    except PortError as e:
        raise LinkError(str(e)) from None
    try:
        return serial.Serial(port, baud, timeout=0, write_timeout=2.0, exclusive=True)
    except serial.SerialException as e:
        err = getattr(e, "errno", None)
        text = str(e)
        if err in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY) or "lock" in text.lower():
            raise LinkError(f"serial port {port} is busy: another program has it open (MAVProxy, "
                            "a serial monitor, another scout-host?)") from None
        if err == errno.EACCES:
            raise LinkError(f"no permission to open {port} (add yourself to the dialout group: "
                            "sudo usermod -aG dialout $USER, then log in again)") from None
        if err == errno.ENOTTY or "Inappropriate ioctl" in text:
            raise LinkError(f"{port} is not a serial port") from None
        raise LinkError(f"cannot open serial port {port}: {text}") from None
    except (OSError, ValueError) as e:
        raise LinkError(f"cannot open serial port {port}: {e}") from None
