"""The live view's process (`python -m scout_host.live_view SPEC`, started by scout_host.live):
records on stdin into a bounded ring, a redraw from the ring at FRAME_HZ, one report line (JSON)
on stdout when stdin ends.

The figure is laid out from the run folder's panels (plots.draw_joints, draw_error,
draw_torques_speeds) in one window: joints per arm, end-effector error, torque and speed
commands over the last WINDOW_S seconds of host time. A frame copies the static background
back and draws only the data lines (blitting); the axes are redrawn in full only when the data
leave them (the time axis jumps half a window at a time, value axes only grow). A frame
that would start late is skipped, not queued: the view shows the newest data it has.
"""
from __future__ import annotations

import json
import os
import select
import signal
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

from .link.contract import CHANNELS as CH
from .live import FRAME_HZ, NON_INTERACTIVE, RING_SAMPLES, LiveRing

WINDOW_S = 20.0
ERR_MM = 20.0
MARGIN = {"q": 0.3, "err": 5.0, "u": 0.5, "speed": 10.0}
XLABEL = "host time (s)"


class LiveFigure:
    """The window's figure; frame(data) shows the records in data (rows of the ring)."""

    def __init__(self, plt, spec: dict, index: dict, window_s: float = WINDOW_S):
        from .plots import active_channels, draw_error, draw_joints, draw_torques_speeds
        arms, active, n = spec["arms"], spec["active"], spec["n"]
        cols = max(2, len(arms))
        self.fig = fig = plt.figure(figsize=(12, 10))
        gs = fig.add_gridspec(n + 2, cols)
        no_t = np.empty(0)
        empty = lambda name: no_t
        self.lines = {}
        for a, name in enumerate(arms):
            axs = [fig.add_subplot(gs[j, a]) for j in range(n)]
            self.lines.update(draw_joints(axs, a, name, n, no_t, empty))
        err_ax = fig.add_subplot(gs[n, :])
        self.lines.update(draw_error(err_ax, [(a, a) for a, on in zip(arms, active) if on],
                                     no_t, empty, XLABEL))
        axs = [fig.add_subplot(gs[n + 1, 0]), fig.add_subplot(gs[n + 1, 1])]
        self.lines.update(draw_torques_speeds(axs, active_channels(active, n), no_t, empty, XLABEL))
        axs[0].set_xlabel(XLABEL)
        # value axes that start on a known scale (they still widen if the data leave it):
        # the speed command's 0..255, the joints' ranges, the error up to ERR_MM
        self.fixed = {axs[1]: axs[1].get_ylim(), err_ax: (0.0, ERR_MM)}
        for name, line in self.lines.items():
            if name.startswith("q_") and spec.get("q_limits"):
                lo, hi = spec["q_limits"][CH.index(name.rsplit("_", 1)[1]) % n]
                self.fixed[line.axes] = (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
        for ax, lim in self.fixed.items():
            ax.set_ylim(*lim)
        self.err_ax = err_ax
        # a value axis starts this far around its first data (rad, mm, N m)
        self.margin = {line.axes: MARGIN[name.split("_")[0]] for name, line in self.lines.items()}
        self.axes = list(dict.fromkeys(line.axes for line in self.lines.values()))
        self.status = fig.text(0.01, 0.995, "", va="top", fontsize=9)
        fig.suptitle(spec.get("title", "scout-host live"))
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        self.artists = list(self.lines.values()) + [self.status]
        for x in self.artists:
            x.set_animated(True)
        self.index = index
        self.window = window_s
        self.xlim = None
        self.ylim = {}
        self.bg = None
        self.full_redraws = 0
        fig.canvas.mpl_connect("draw_event", self._on_draw)

    def _on_draw(self, event) -> None:
        """Every full draw (ours, or the window's on a resize) renews the background."""
        canvas = self.fig.canvas
        self.bg = canvas.copy_from_bbox(self.fig.bbox)
        self._draw_animated()

    def _draw_animated(self) -> None:
        for x in self.artists:
            (x.axes or self.fig).draw_artist(x)

    def frame(self, data: np.ndarray, status: str) -> bool:
        """Show data; returns whether it needed a full redraw."""
        t = data[:, self.index["host_time_s"]]
        full = self.bg is None
        if len(t) and (self.xlim is None or t[-1] > self.xlim[1]):
            lo = max(t[-1] + 0.5 * self.window - self.window, t[0])
            self.xlim = (lo, lo + self.window)
            for ax in self.axes:
                ax.set_xlim(*self.xlim)
            full = True
        shown = t >= self.xlim[0] if self.xlim else np.zeros(len(t), bool)
        ys = {}
        for name, line in self.lines.items():
            y = data[shown, self.index[name]]
            line.set_data(t[shown], y)
            ys.setdefault(line.axes, []).append(y[np.isfinite(y)])
        for ax, parts in ys.items():
            full |= self._grow(ax, np.concatenate(parts))
        self.status.set_text(status)
        canvas = self.fig.canvas
        if full:
            self.full_redraws += 1
            canvas.draw()            # its draw_event renews the background and draws the data
        else:
            canvas.restore_region(self.bg)
            self._draw_animated()
        canvas.blit(self.fig.bbox)
        return full

    def _grow(self, ax, y: np.ndarray) -> bool:
        """Widen a value axis that the data leave, by at least half its span (never narrow
        it): a few full redraws in a run, not one per frame."""
        if not y.size:
            return False
        ymin, ymax = float(y.min()), float(y.max())
        cur = self.ylim.get(ax) or self.fixed.get(ax)
        if cur is not None and cur[0] <= ymin and ymax <= cur[1]:
            self.ylim[ax] = cur
            return False
        if cur is None:
            m = max(0.25 * (ymax - ymin), self.margin[ax])
            lim = (ymin - m, ymax + m)
        else:
            half = 0.5 * (cur[1] - cur[0])
            lim = (min(cur[0], ymin - half) if ymin < cur[0] else cur[0],
                   max(cur[1], ymax + half) if ymax > cur[1] else cur[1])
        if ax is self.err_ax:
            lim = (0.0, lim[1])
        self.ylim[ax] = lim
        ax.set_ylim(*lim)
        return True

    def save(self, path: Path) -> None:
        """The last frame as a PNG (savefig leaves animated artists out: un-animate first)."""
        for x in self.artists:
            x.set_animated(False)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".tmp.png")
        self.fig.savefig(tmp, dpi=90)
        tmp.replace(path)


class Viewer:
    def __init__(self, spec: dict, fd: int, plt, backend: str, rate: float = FRAME_HZ):
        self.ring = LiveRing(spec["arms"], RING_SAMPLES)
        self.fig = LiveFigure(plt, spec, self.ring.index)
        self.fd = fd
        self.backend = backend
        self.gui = backend.lower() not in NON_INTERACTIVE
        self.period = 1.0 / rate
        self.frames = self.skipped = self.idle_ticks = 0
        self.frame_times = []
        self.draw_s = deque(maxlen=100000)
        self.latency_s = deque(maxlen=100000)
        self.closed = False
        self.drawn_total = 0
        self.seqs = [None, None]
        self.fig.fig.canvas.mpl_connect("close_event", lambda e: setattr(self, "closed", True))

    def drain(self) -> bool:
        """Everything the pipe holds into the ring; False at end of input."""
        while True:
            try:
                chunk = os.read(self.fd, 65536)
            except BlockingIOError:
                return True
            if not chunk:
                return False
            self.ring.feed(chunk)

    def run(self) -> None:
        os.set_blocking(self.fd, False)
        if self.gui:
            import matplotlib.pyplot as plt
            plt.show(block=False)
        next_frame = time.monotonic()
        more = True
        while more and not self.closed:
            wait = max(0.0, next_frame - time.monotonic())
            r, _, _ = select.select([self.fd], [], [], min(wait, 0.02) if self.gui else wait)
            if r:
                more = self.drain()
            now = time.monotonic()
            if now >= next_frame:
                late = int((now - next_frame) / self.period)
                self.skipped += late
                next_frame += (late + 1) * self.period
                if self.ring.total > self.drawn_total:
                    self.draw()
                else:
                    self.idle_ticks += 1
            if self.gui:
                self.fig.fig.canvas.flush_events()
        if self.ring.total > self.drawn_total and not self.closed:
            self.draw()

    def draw(self) -> None:
        t0 = time.monotonic()
        data = self.ring.array()
        ix = self.ring.index
        seq = data[:, ix["seq"]]
        self.seqs = [self.seqs[0] if self.seqs[0] is not None else int(seq[0]), int(seq[-1])]
        missed = int(seq[-1]) + 1 - self.ring.total
        tr = data[-1, ix["traj_time_ms"]] * 1e-3
        phase = int(data[-1, ix["phase"]])
        status = (f"{['idle', 'approach', 'main'][phase] if phase >= 0 else '-'}  trajectory "
                  f"t {tr:6.2f} s   samples {self.ring.total}, {missed} dropped on the way")
        self.fig.frame(data, status)
        t1 = time.monotonic()
        self.drawn_total = self.ring.total
        self.frames += 1
        self.frame_times.append(t1)
        self.draw_s.append(t1 - t0)
        self.latency_s.append(t1 - data[-1, ix["sent_mono"]])

    def report(self) -> dict:
        ft = self.frame_times
        span = ft[-1] - ft[0] if len(ft) > 1 else 0.0
        ms = lambda xs, q: round(1e3 * float(np.percentile(list(xs), q)), 2) if xs else None
        return {"backend": self.backend, "frames": self.frames,
                "frame_hz": round((len(ft) - 1) / span, 2) if span > 0 else 0.0,
                "skipped": self.skipped, "idle_ticks": self.idle_ticks,
                "full_redraws": self.fig.full_redraws, "received": self.ring.total,
                "held": len(self.ring), "ring_capacity": self.ring.capacity,
                "seq_first": self.seqs[0], "seq_last": self.seqs[1],
                "draw_ms_median": ms(self.draw_s, 50), "draw_ms_max": ms(self.draw_s, 100),
                "latency_ms_median": ms(self.latency_s, 50),
                "latency_ms_max": ms(self.latency_s, 100), "window_closed": self.closed}


def save(viewer: Viewer, run_dir: Path, png: bool = True) -> None:
    """What the view held at the end: live_view.npz (its records, by column) and, unless its
    window was closed (or png is False: --no-plots), the last frame as plots/live.png."""
    data = viewer.ring.array()
    tmp = run_dir / "live_view.tmp.npz"
    np.savez(tmp, **{k: data[:, i] for k, i in viewer.ring.index.items()})
    tmp.replace(run_dir / "live_view.npz")
    if not viewer.closed and png:
        viewer.fig.save(run_dir / "plots" / "live.png")


def report(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def main(argv=None) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the run stops on Ctrl-C; this ends on EOF
    os.nice(5)                  # a busy machine gives the link and the simulator the CPU first
    argv = sys.argv[1:] if argv is None else argv
    spec = json.loads(argv[0])
    fd = sys.stdin.fileno()
    try:
        import matplotlib
        import matplotlib.pyplot as plt
        backend = matplotlib.get_backend()
        chosen = os.environ.get("MPLBACKEND", "").lower()
        if backend.lower() in NON_INTERACTIVE and chosen != backend.lower():
            raise RuntimeError(f"matplotlib found no GUI toolkit here (it chose {backend}): "
                               "install one (e.g. python3-tk), or set MPLBACKEND=Agg to draw "
                               "offscreen")
        viewer = Viewer(spec, fd, plt, backend)
    except Exception as e:           # no window: say why, once, to the user and to the run
        print(f"scout-host: live view: {e}", file=sys.stderr, flush=True)
        report({"error": f"no live view: {e}"})
        return 1
    viewer.run()
    if spec.get("save"):
        save(viewer, Path(spec["save"]), spec.get("png", True))
    report(viewer.report())
    if viewer.gui and not viewer.closed:
        viewer.fig.status.set_text(viewer.fig.status.get_text() + "   (ended: close the window)")
        viewer.fig.fig.canvas.draw_idle()
        plt.show(block=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
