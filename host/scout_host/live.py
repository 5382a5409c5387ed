"""`--live`: the run's telemetry in a matplotlib window while it runs (`scout-host run --live`,
`scout-host monitor --live`).

The window lives in a process of its own (`python -m scout_host.live_view`), fed through a
pipe; this module is the link's side of it. Why a process: the link is polled in the host's
main thread, and a redraw of the figure takes tens of ms of CPU holding the interpreter lock;
in a thread of this process it would delay the link's reads, in a process it only competes for
a core. Each telemetry row is packed into one fixed-size record and written to the pipe without
blocking: a record is smaller than PIPE_BUF, so the kernel takes it whole or not at all, and
when the viewer has fallen 64 KiB (about 14 s at 20 Hz) behind, the record is dropped and
counted, never waited for. The viewer drains the pipe into a bounded ring (LiveRing) and
redraws from it at its own rate, skipping frames it is late for.

Without a display (no DISPLAY / WAYLAND_DISPLAY and no MPLBACKEND chosen) `--live` says so and
the run goes on without it: the run folder gets the same records and figures as always.
MPLBACKEND=Agg draws the live view offscreen (tests, benches). With a run folder the viewer
leaves what it held at the end there: live_view.npz (its records by column) and plots/live.png
(its last frame).
"""
from __future__ import annotations

import json
import os
import select
import struct
import subprocess
import sys
import time

import numpy as np

from .link.contract import CHANNELS
from .record import telemetry_channels

PHASES = ("idle", "approach", "main")     # phase codes on the pipe; anything else is -1
GROUPS = ("q", "q_des", "u", "speed")     # the telemetry the live view shows, per channel
RING_SAMPLES = 4096                       # the viewer's history: 3.4 min at 20 Hz
FRAME_HZ = 15.0                           # the viewer's redraw rate
NON_INTERACTIVE = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}   # no window


def fields(arm_names) -> list[str]:
    """One record's values: the producer's sequence number (counting dropped records too),
    its monotonic clock when sent, then telemetry columns as telemetry.csv names them."""
    out = ["seq", "sent_mono", "host_time_s", "traj_time_ms", "phase"]
    for g in GROUPS:
        out += [f"{g}_{c}" for c in CHANNELS]
    return out + [f"err_{a}_mm" for a in arm_names]


def record_struct(arm_names) -> struct.Struct:
    s = struct.Struct(f"<{len(fields(arm_names))}d")
    if s.size > select.PIPE_BUF:       # the pipe's all-or-nothing write is what keeps records whole
        raise ValueError(f"a live record of {s.size} B is larger than PIPE_BUF "
                         f"({select.PIPE_BUF} B)")
    return s


def row_from_telemetry(msg, t0: float) -> dict:
    """A SCOUT_TELEMETRY as the live view wants it, for commands without a Recorder
    (`monitor --live` without --log): no trajectory, so no end-effector error."""
    row = {"host_time_s": time.monotonic() - t0, "phase": "idle", "traj_time_ms": msg.traj_time_ms}
    row.update(telemetry_channels(msg))
    return row


class LiveFeed:
    """The producer: push(row) packs a telemetry row and writes it to `fd` without ever
    blocking. `sent` + `dropped` == `pushed`; after the reader has gone, everything is dropped."""

    def __init__(self, fd: int, arm_names):
        self.fd = fd
        os.set_blocking(fd, False)
        self.names = fields(arm_names)
        self.rec = record_struct(arm_names)
        self.pushed = self.sent = self.dropped = 0
        self.closed_by_reader = False
        self.cost_s = 0.0              # time spent in push(), for the bench
        self.cost_max_s = 0.0

    def push(self, row: dict) -> bool:
        t = time.perf_counter()
        seq = self.pushed
        self.pushed += 1
        ok = False
        if not self.closed_by_reader:
            vals = [float(seq), time.monotonic()]
            for k in self.names[2:]:
                v = row.get(k, np.nan)
                vals.append(float(PHASES.index(v) if v in PHASES else -1) if k == "phase"
                            else float(v))
            try:
                ok = os.write(self.fd, self.rec.pack(*vals)) == self.rec.size
            except BlockingIOError:
                pass                   # the viewer is behind: drop this sample
            except (BrokenPipeError, OSError):
                self.closed_by_reader = True
        self.sent += ok
        self.dropped += not ok
        dt = time.perf_counter() - t
        self.cost_s += dt
        self.cost_max_s = max(self.cost_max_s, dt)
        return ok

    def stats(self) -> dict:
        return {"pushed": self.pushed, "sent": self.sent, "dropped": self.dropped,
                "push_us_mean": round(1e6 * self.cost_s / self.pushed, 2) if self.pushed else None,
                "push_us_max": round(1e6 * self.cost_max_s, 2)}


class LiveRing:
    """The viewer's bounded history: the last `capacity` records, fed with bytes as they come
    off the pipe (a record split across reads is kept until its rest arrives)."""

    def __init__(self, arm_names, capacity: int = RING_SAMPLES):
        self.names = fields(arm_names)
        self.index = {k: i for i, k in enumerate(self.names)}
        self.size = record_struct(arm_names).size
        self.buf = np.full((capacity, len(self.names)), np.nan)
        self.capacity = capacity
        self.total = 0                 # records ever received
        self.pending = b""

    def __len__(self) -> int:
        return min(self.total, self.capacity)

    def feed(self, data: bytes) -> int:
        """Append the whole records in pending + data; returns how many."""
        data = self.pending + data
        n = len(data) // self.size
        self.pending = data[n * self.size:]
        if n:
            self.append(np.frombuffer(data[:n * self.size], "<f8").reshape(n, len(self.names)))
        return n

    def append(self, rows: np.ndarray) -> None:
        k = len(rows)
        keep = rows[-self.capacity:]
        start = (self.total + k - len(keep)) % self.capacity
        first = min(len(keep), self.capacity - start)
        self.buf[start:start + first] = keep[:first]
        self.buf[:len(keep) - first] = keep[first:]
        self.total += k

    def array(self) -> np.ndarray:
        """The held records, oldest first (a copy)."""
        n = len(self)
        start = (self.total - n) % self.capacity
        wrapped = max(0, start + n - self.capacity)
        return np.concatenate([self.buf[start:start + n], self.buf[:wrapped]])

    def column(self, name: str, data: np.ndarray | None = None) -> np.ndarray:
        return (self.array() if data is None else data)[:, self.index[name]]


def display_problem() -> str | None:
    """Why no window can open here, or None. An explicit MPLBACKEND is the user's choice (Agg
    draws offscreen); otherwise a Linux machine needs an X or Wayland display."""
    if os.environ.get("MPLBACKEND"):
        return None
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (DISPLAY and WAYLAND_DISPLAY are not set)"
    return None


class LiveView:
    """The viewer process and the feed into it. close() ends the feed; the viewer then saves
    its last frame (with a run folder) and reports its figures, which close() returns."""

    def __init__(self, arm_names, active, title: str, save_dir=None, q_limits=None,
                 png: bool = True):
        spec = {"arms": list(arm_names), "active": [bool(x) for x in active],
                "n": len(CHANNELS) // len(arm_names), "title": title, "q_limits": q_limits,
                "fields": fields(arm_names), "save": str(save_dir) if save_dir else None,
                "png": png}
        # a session of its own: Ctrl-C in the terminal stops the run, not the window
        self.proc = subprocess.Popen([sys.executable, "-m", "scout_host.live_view",
                                      json.dumps(spec)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, start_new_session=True)
        self.feed = LiveFeed(self.proc.stdin.fileno(), arm_names)
        self.result = None

    def push(self, row: dict) -> None:
        self.feed.push(row)

    def abort(self) -> None:
        """End the viewer at once, leaving nothing (the command never got going)."""
        self.proc.kill()
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass

    def close(self, timeout: float = 15.0) -> dict:
        """End the feed and collect the viewer's report (it waits for nothing else: a window
        stays open after the run until it is closed)."""
        if self.result is not None:
            return self.result
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        viewer = {}
        deadline = time.monotonic() + timeout
        line = b""
        fd = self.proc.stdout.fileno()
        try:
            while not line.endswith(b"\n") and time.monotonic() < deadline:
                r, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
                chunk = os.read(fd, 4096) if r else b""
                if not chunk:
                    break
                line += chunk
        except KeyboardInterrupt:      # a second Ctrl-C: the run's records come first
            line = b""
        try:
            viewer = json.loads(line.decode().splitlines()[0]) if line.strip() else {}
        except (ValueError, IndexError):
            viewer = {"error": f"unreadable report {line[:200]!r}"}
        if not viewer:
            viewer = {"error": f"the viewer ended without a report (exit {self.proc.poll()})"}
        if viewer.get("error") or viewer.get("backend", "").lower() in NON_INTERACTIVE:
            try:
                self.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        self.result = {"producer": self.feed.stats(), "viewer": viewer}
        return self.result


def start(args, robot, active, title: str, save_dir=None, warn=None):
    """The live view when `--live` is given and can run here, else None (with a message)."""
    if not getattr(args, "live", False):
        return None
    arm_names = [a.name for a in robot.arms]
    warn = warn or (lambda s: print(s, file=sys.stderr, flush=True))
    why = display_problem()
    if why:
        figures = f"; the figures are written to {save_dir}/plots as always" if save_dir else ""
        warn(f"scout-host: --live: {why}: going on without the live view{figures} "
             "(MPLBACKEND=Agg draws the live view offscreen)")
        return None
    # the joints' ranges as the joint-angle axes: the view need not rescale them mid-run
    return LiveView(arm_names, active, title, save_dir, [list(j.limits) for j in robot.joints],
                    png=not getattr(args, "no_plots", False))


def summary_line(res: dict) -> str:
    p, v = res["producer"], res["viewer"]
    if v.get("error"):
        return (f"live view: {v['error']}; {p['sent']} of {p['pushed']} samples sent, "
                f"{p['dropped']} dropped")
    return (f"live view ({v.get('backend')}): {v.get('frames', 0)} frames at "
            f"{v.get('frame_hz', 0):.1f} Hz ({v.get('skipped', 0)} skipped), {p['sent']} of "
            f"{p['pushed']} samples sent, {p['dropped']} dropped; push {p['push_us_mean']} us "
            "mean")
