"""A fault-injecting link between a host and the simulated firmware: bytes dropped, corrupted
(one bit flipped), duplicated, reordered (swapped with the next byte) or delayed (the stream
stalls), each at a set rate, from a seeded generator, independently in each direction.

One injector (`FaultInjector`), two transports:
- `FaultyPort(port, up, down)`: wraps a port of scout_host.link on simulated time (a `SimSerial`
  in stream mode): deterministic, a run repeats byte for byte;
- `FaultProxy(target_pty, up, down)`: a thread between the simulator's pty and a new pty whose
  path (`.path`) a real serial client opens (scout-host's Link), on wall-clock time.

`up` is host -> firmware, `down` firmware -> host. `FaultSpec.uniform(rate)`: every byte suffers
one fault with probability `rate`, the kind drawn evenly from the five.
"""
from __future__ import annotations

import os
import select
import threading
import time
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np

from scout_host.link.port import PortOver

KINDS = ("drop", "corrupt", "duplicate", "reorder", "delay")


@dataclass(frozen=True)
class FaultSpec:
    drop: float = 0.0
    corrupt: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay: float = 0.0
    delay_s: float = 0.02          # how long a delay fault stalls the stream
    seed: int = 0

    @classmethod
    def uniform(cls, rate: float, seed: int = 0, delay_s: float = 0.02) -> "FaultSpec":
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"fault rate {rate}: must be within 0..1")
        r = rate / len(KINDS)
        return cls(r, r, r, r, r, delay_s, seed)

    @property
    def rate(self) -> float:
        return self.drop + self.corrupt + self.duplicate + self.reorder + self.delay

    def __post_init__(self):
        for k in KINDS:
            if not 0.0 <= getattr(self, k) <= 1.0:
                raise ValueError(f"fault rate {k} = {getattr(self, k)}: must be within 0..1")
        if self.rate > 1.0 + 1e-12:
            raise ValueError(f"fault rates add up to {self.rate}: at most 1")

    def as_dict(self) -> dict:
        return asdict(self)


class FaultInjector:
    """Bytes in at a time, bytes out when due. Order is kept except where a reorder fault swaps
    two neighbours; a delay stalls everything after it (a link does not overtake itself)."""

    def __init__(self, spec: FaultSpec):
        self.spec = spec
        self.rng = np.random.default_rng(spec.seed)
        cum = np.cumsum([getattr(spec, k) for k in KINDS])
        self._edges = cum
        self._queue: deque = deque()       # (due time, bytes)
        self._last_due = -np.inf
        self._held: int | None = None      # a byte waiting to be swapped with the next one
        self.counts = {"bytes": 0, **{k: 0 for k in KINDS}}

    def push(self, data: bytes, now: float) -> None:
        if not data:
            return
        n = len(data)
        self.counts["bytes"] += n
        u = self.rng.random(n)
        kinds = np.searchsorted(self._edges, u, side="right")    # 0..4 a fault, 5 none
        bits = self.rng.integers(0, 8, n)
        out = bytearray()
        due = max(now, self._last_due)
        for b, k, bit in zip(data, kinds, bits):
            if k < len(KINDS):
                self.counts[KINDS[k]] += 1
            if k == 0:                       # drop
                continue
            if k == 1:                       # corrupt: one bit flipped
                b ^= 1 << int(bit)
            if k == 4:                       # delay: this byte and all later ones stall
                if out:
                    self._queue.append((due, bytes(out)))
                    out.clear()
                due += self.spec.delay_s
            if self._held is not None:       # the reordered byte goes after this one
                out.append(b)
                out.append(self._held)
                self._held = None
                if k == 2:
                    out.append(b)
                continue
            if k == 3:
                self._held = b
                continue
            out.append(b)
            if k == 2:                       # duplicate
                out.append(b)
        if out:
            self._queue.append((due, bytes(out)))
        self._last_due = due

    def pop_due(self, now: float) -> bytes:
        out = bytearray()
        while self._queue and self._queue[0][0] <= now:
            out += self._queue.popleft()[1]
        if self._held is not None and not self._queue and now >= self._last_due + 0.005:
            out.append(self._held)            # nothing followed it within 5 ms: let it go
            self._held = None
        return bytes(out)

    def next_due(self) -> float | None:
        return self._queue[0][0] if self._queue else None


class FaultyPort(PortOver):
    """A port of scout_host.link (now / recv / write) through two injectors, over a port on
    simulated time (a SimSerial): deterministic, the injectors' clock is the port's. recv()
    moves the port on one tick at a time, so that bytes a fault delayed come out when due."""

    def __init__(self, port, up: FaultSpec, down: FaultSpec):
        super().__init__(port, "through faults")
        self.up = FaultInjector(up)
        self.down = FaultInjector(down)

    def write(self, data: bytes) -> None:
        self.up.push(bytes(data), self.now())
        self._flush_up()

    def _flush_up(self) -> None:
        out = self.up.pop_due(self.now())
        if out:
            self.port.write(out)

    def recv(self, timeout: float = 0.0) -> bytes:
        end = self.now() + timeout
        while True:
            self._flush_up()
            self.down.push(self.port.recv(0.0), self.now())
            out = self.down.pop_due(self.now())
            if out or self.now() >= end:
                return out

    def counts(self) -> dict:
        return {"up": dict(self.up.counts), "down": dict(self.down.counts)}


class FaultProxy:
    """A pty for a serial client, relayed to `target` (the simulator's pty) through the injectors
    in a background thread, on wall-clock time. `.path` is the client's end; `.close()` stops."""

    def __init__(self, target: str, up: FaultSpec, down: FaultSpec):
        import tty
        self.up = FaultInjector(up)
        self.down = FaultInjector(down)
        self.master, slave = os.openpty()
        tty.setraw(slave)                       # no echo, no line editing: a raw byte pipe
        self.path = os.ttyname(slave)
        self._slave = slave                     # kept open so the pty survives client re-opens
        self.target = os.open(target, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.target)
        os.set_blocking(self.master, False)
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="fault-proxy", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        try:
            while not self._stop.is_set():
                r, _, _ = select.select([self.master, self.target], [], [], 0.002)
                now = time.monotonic()
                with self._lock:
                    self._relay(r, now)
        except BaseException as e:              # noqa: BLE001 - reported through .error
            self.error = e

    def _relay(self, r, now: float) -> None:
        for fd, inj in ((self.master, self.up), (self.target, self.down)):
            if fd in r:
                try:
                    inj.push(os.read(fd, 4096), now)
                except (BlockingIOError, InterruptedError):
                    pass
                except OSError:         # the client closed its end: wait for the next
                    pass
        self._send(self.target, self.up.pop_due(now))
        self._send(self.master, self.down.pop_due(now))

    def _send(self, fd: int, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + 1.0
        while view and time.monotonic() < deadline:
            try:
                view = view[os.write(fd, view):]
            except BlockingIOError:
                select.select([], [fd], [], 0.005)
            except OSError:
                return                          # nobody on that side: the bytes are lost

    def counts(self) -> dict:
        return {"up": dict(self.up.counts), "down": dict(self.down.counts)}

    def set_faults(self, up: FaultSpec, down: FaultSpec) -> None:
        """New rates from now on (bytes already queued keep their fate); counts restart."""
        with self._lock:
            self.up, self.down = FaultInjector(up), FaultInjector(down)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        for fd in (self.master, self._slave, self.target):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> "FaultProxy":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
