"""`python -m scout_bench.live_view_cost --out build/bench`: what `--live` costs the link, to
live_view.md and live_view.json.

`scout-host run line_traj --arms both` on the simulated robot, without and with `--live`
(alternating, --rounds of each; the live view on matplotlib's Agg backend, which renders every
frame as a window would but shows none). From each run's own folder: the telemetry rate and its
largest gap during the motion (telemetry.csv's host clock), the link's throughput (frames and
bytes received over the session, summary.json and run.tlog's clock), the round-trip time, and
for --live the drawing rate, frames skipped, draw time, sample-to-frame latency, samples
dropped on the way and what pushing a sample costs the link's thread. Wall-clock figures
depend on the machine's load (written beside them).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from scout_host.record import load_csv

CMD = ["run", "line_traj", "--arms", "both", "--tolerance-mm", "1000"]


def tlog_span(path: Path) -> float:
    """Seconds between the first and the last record of a .tlog (8-byte timestamp, frame)."""
    raw = path.read_bytes()
    first = struct.unpack(">Q", raw[:8])[0]
    last, i = first, 0
    while i + 10 <= len(raw):
        (ts,) = struct.unpack(">Q", raw[i:i + 8])
        f = raw[i + 8:]
        if f[0] == 0xFD:
            n = 12 + f[1] + (13 if f[2] & 1 else 0)
        elif f[0] == 0xFE:
            n = 8 + f[1]
        else:
            raise ValueError(f"{path}: no MAVLink frame at byte {i + 8}")
        last, i = ts, i + 8 + n
    return (last - first) / 1e6


def one_run(out: Path, live: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MPLBACKEND"] = "Agg"
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "scout_host", *CMD, "--out", str(out)]
                       + (["--live"] if live else []), capture_output=True, text=True, env=env)
    wall = time.monotonic() - t0
    if p.returncode != 0:
        raise RuntimeError(f"scout-host {' '.join(CMD)} failed ({p.returncode}):\n"
                           f"{p.stdout[-2000:]}{p.stderr[-2000:]}")
    s = json.loads((out / "summary.json").read_text())
    d = load_csv(out / "telemetry.csv")
    main = d["phase"] == "main"
    t = d["host_time_s"][main]
    gaps = np.diff(t)
    span = tlog_span(out / "run.tlog")
    link = s["link"]
    res = {"live": live, "wall_s": round(wall, 2), "telemetry_rows": int(len(d["phase"])),
           "telemetry_hz_main": round((len(t) - 1) / (t[-1] - t[0]), 2),
           "telemetry_gap_ms_median": round(1e3 * float(np.median(gaps)), 1),
           "telemetry_gap_ms_max": round(1e3 * float(gaps.max()), 1),
           "link_seconds": round(span, 2), "rx_frames_per_s": round(link["rx_frames"] / span, 1),
           "rx_bytes_per_s": round(link["rx_bytes"] / span, 0),
           "rtt_ms_median": link["rtt_ms_median"], "rtt_ms_max": link["rtt_ms_max"],
           "invalid_frames": link["invalid_frames"], "lost_frames": link["lost_frames"],
           "overruns": s.get("overruns"), "peak_error_mm": s.get("peak_error_mm")}
    if live:
        v, pr = s["live_view"]["viewer"], s["live_view"]["producer"]
        if v.get("error"):
            raise RuntimeError(f"the live view did not run: {v['error']}")
        res.update({"frame_hz": v["frame_hz"], "frames": v["frames"],
                    "frames_skipped": v["skipped"],
                    "full_redraws": v["full_redraws"], "draw_ms_median": v["draw_ms_median"],
                    "draw_ms_max": v["draw_ms_max"], "latency_ms_median": v["latency_ms_median"],
                    "latency_ms_max": v["latency_ms_max"], "samples_pushed": pr["pushed"],
                    "samples_dropped": pr["dropped"], "push_us_mean": pr["push_us_mean"],
                    "push_us_max": pr["push_us_max"]})
    return res


def median_of(runs: list, key: str):
    xs = [r[key] for r in runs if r.get(key) is not None]
    return round(statistics.median(xs), 2) if xs else None


ROWS = [("telemetry rate in the motion (Hz)", "telemetry_hz_main"),
        ("telemetry gap, median (ms)", "telemetry_gap_ms_median"),
        ("telemetry gap, max (ms)", "telemetry_gap_ms_max"),
        ("link: frames received per s", "rx_frames_per_s"),
        ("link: bytes received per s", "rx_bytes_per_s"),
        ("link: RTT median (ms)", "rtt_ms_median"), ("link: RTT max (ms)", "rtt_ms_max"),
        ("link: invalid + lost frames", "bad_frames"), ("firmware overruns", "overruns"),
        ("drawing rate (frames/s, asked 15)", "frame_hz"),
        ("frames skipped (late)", "frames_skipped"),
        ("full redraws", "full_redraws"), ("draw time median (ms)", "draw_ms_median"),
        ("draw time max (ms)", "draw_ms_max"),
        ("sample to frame latency median (ms)", "latency_ms_median"),
        ("sample to frame latency max (ms)", "latency_ms_max"),
        ("samples dropped on the way", "samples_dropped"),
        ("push into the pipe, mean (us)", "push_us_mean"),
        ("push into the pipe, max (us)", "push_us_max")]


def report(runs: list, load: tuple, rounds: int) -> str:
    for r in runs:
        r["bad_frames"] = r["invalid_frames"] + r["lost_frames"]
    off = [r for r in runs if not r["live"]]
    on = [r for r in runs if r["live"]]
    fmt = lambda v: "-" if v is None else f"{v:g}"
    L = ["# Live view: what `--live` costs the link", "",
         f"`scout-host {' '.join(CMD)}` on the simulated robot, {rounds} runs without and "
         f"{rounds} with `--live` (alternating; MPLBACKEND=Agg: every frame rendered, none "
         "shown), medians over the runs; each figure from that run's own folder "
         "(telemetry.csv, run.tlog, summary.json). Load average at the start: "
         + ", ".join(f"{x:.1f}" for x in load) + f" on {os.cpu_count()} cores.", "",
         "| | without --live | with --live |", "|---|---|---|"]
    for label, key in ROWS:
        L.append(f"| {label} | {fmt(median_of(off, key))} | {fmt(median_of(on, key))} |")
    L += ["", "Per run:", "", "| live | telemetry Hz | max gap ms | frames/s in | frame_hz | "
          "skipped | dropped | peak error L / R mm |", "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        pe = r.get("peak_error_mm") or {}
        L.append(f"| {'yes' if r['live'] else 'no'} | {r['telemetry_hz_main']:g} | "
                 f"{r['telemetry_gap_ms_max']:g} | {r['rx_frames_per_s']:g} | "
                 f"{fmt(r.get('frame_hz'))} | {fmt(r.get('frames_skipped'))} | "
                 f"{fmt(r.get('samples_dropped'))} | "
                 f"{pe.get('left', 0):.1f} / {pe.get('right', 0):.1f} |")
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scout_bench.live_view_cost", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="build/bench", help="folder for live_view.md / .json")
    ap.add_argument("--rounds", type=int, default=2, help="runs of each kind (default 2)")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        print(f"scout_bench.live_view_cost: error: --rounds {a.rounds}: need at least 1", file=sys.stderr)
        return 2
    elf = Path("build/firmware/scout.elf")
    if not elf.exists():
        print(f"scout_bench.live_view_cost: error: {elf} missing (make firmware hil-bridge)",
              file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    runs = []
    with tempfile.TemporaryDirectory(prefix="live_view-") as tmp:
        for k in range(a.rounds):
            for live in (False, True):
                r = one_run(Path(tmp) / f"run{k}-{'live' if live else 'off'}", live)
                print(f"scout_bench.live_view_cost: round {k + 1}, live {live}: telemetry "
                      f"{r['telemetry_hz_main']} Hz, drawing {r.get('frame_hz', '-')} Hz",
                      flush=True)
                runs.append(r)
    text = report(runs, load, a.rounds)
    (out / "live_view.md").write_text(text)
    (out / "live_view.json").write_text(json.dumps({"command": CMD, "load_avg": load,
                                                    "rounds": a.rounds, "runs": runs}, indent=2)
                                        + "\n")
    print(text, end="")
    print(f"wrote {out / 'live_view.md'} and {out / 'live_view.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
