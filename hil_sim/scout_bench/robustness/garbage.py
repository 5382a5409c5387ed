"""Garbage on the wire: random bytes and bit-flipped copies of the host's own frames, sent into the
simulated firmware's UART between the host's frames while it runs trajectories (a Soak).

`GarbagePort` wraps the Link's stream port: on every tick it adds random bytes at `rate` bytes per
simulated second (a share of the wire the host leaves free), and before a share `flip` of the
host's frames it sends a copy of that frame with 1..3 bits flipped (a valid frame damaged on the
way: a corrupted waypoint, command or heartbeat that the CRC must catch). Seeded: a run repeats.
"""
from __future__ import annotations

import numpy as np

from scout_host.link import Link, Recorder
from scout_host.link.port import PortOver
from .soak import Soak

WIRE_BYTES_PER_S = 115200 / 11      # simavr's UART: 11 bit times per 8N1 byte


class GarbagePort(PortOver):
    """A port of scout_host.link over a port on simulated time; recv() moves it on one tick at
    a time, with the garbage due before each."""

    def __init__(self, port, *, rate: float, flip: float = 0.25, seed: int = 0,
                 total: int | None = None):
        super().__init__(port, "with garbage")
        self.rate = float(rate)
        self.flip = float(flip)
        self.total = total                # stop after this many random bytes (None: never)
        self.rng = np.random.default_rng(seed)
        self.random_bytes = 0
        self.flipped_frames = 0
        self.flipped_by_type: dict[int, int] = {}
        self._due = 0.0
        self._t_last = None

    def write(self, data: bytes) -> None:
        data = bytes(data)
        if len(data) > 11 and self.rng.random() < self.flip:
            bad = bytearray(data)
            for pos in self.rng.choice(len(bad) * 8, size=int(self.rng.integers(1, 4)),
                                       replace=False):
                bad[pos // 8] ^= 1 << (pos % 8)
            self.port.write(bytes(bad))
            self.flipped_frames += 1
            mid = data[7] | data[8] << 8 | data[9] << 16 if data[0] == 0xFD else data[5]
            self.flipped_by_type[mid] = self.flipped_by_type.get(mid, 0) + 1
        self.port.write(data)

    def _garbage(self) -> None:
        t = self.now()
        if self._t_last is not None:
            self._due += (t - self._t_last) * self.rate
        self._t_last = t
        n = int(self._due)
        if self.total is not None:
            n = min(n, self.total - self.random_bytes)
        if n > 0:
            self.port.write(self.rng.integers(0, 256, n, dtype=np.uint8).tobytes())
            self.random_bytes += n
            self._due -= n

    def recv(self, timeout: float = 0.0) -> bytes:
        end = self.now() + timeout
        while True:
            self._garbage()
            data = self.port.recv(0.0)
            if data or self.now() >= end:
                return data

    @property
    def finished(self) -> bool:
        return self.total is not None and self.random_bytes >= self.total


def run_garbage(total_bytes: int = 1_000_000, *, share: float = 0.5, flip: float = 0.25,
                seed: int = 1, elf=None, max_sim_s: float | None = None) -> dict:
    """Trajectories there and back while `total_bytes` random bytes arrive at `share` of the
    wire's capacity. Returns the Soak report plus what was injected."""
    import scout_hil
    from scout_bench.experiment import robot_of, start_pose
    from .soak import line_cycle_items
    run = scout_hil.start(elf, uart="stream", q0=start_pose(robot_of()), seed=seed)
    try:
        port = GarbagePort(run.stream, rate=share * WIRE_BYTES_PER_S, flip=flip, seed=seed,
                           total=total_bytes)
        link = Link(port, nonce=0)
        log = Recorder(link)
        link.connect(5.0)
        soak = Soak(link, log, run.sim)
        there, back = line_cycle_items()
        k = 0
        limit = max_sim_s or 3.0 * total_bytes / (share * WIRE_BYTES_PER_S) + 30.0
        while not port.finished and link.now() < limit:
            soak.cycle(there if k % 2 == 0 else back, 200 + k)
            k += 1
        rep = soak.finish().as_dict()
    finally:
        run.stop()
    rep.update({"random_bytes": port.random_bytes, "flipped_frames": port.flipped_frames,
                "flipped_by_msgid": port.flipped_by_type, "share_of_wire": share,
                "host_frames_bad_crc": link.stats.invalid_at_connect + link.stats.invalid_frames
                + link.stats.unknown_frames})
    return rep
