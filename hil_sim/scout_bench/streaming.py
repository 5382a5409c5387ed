"""`make bench`: streaming figures, written to build/bench/streaming.{md,json}.

A 10-minute, 6 000-point trajectory (scout_bench.stream_run.loop_csv) streamed into the product
firmware (psa1g40q, 200 Hz) on the simulated robot: underruns, control overruns, queue depth
(minimum and median while points remained to send), the share of the link's bandwidth the
stream's frames take, and the RAM and flash the queue costs (from the AVR build: the state's
size by avr-nm, stream.o's code by avr-size; the points live in the trajectory store that
uploads use, so the queue adds no buffer); then the jog's latency from a key press to a changed
servo pulse against the same firmware (scout_bench.jog_latency.measure).

    python -m scout_bench.streaming [--out build/bench] [--minutes 10] [--points 6000]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from . import jog_latency
from .stream_run import build_firmware, loop_csv, run_stream

REPO = Path(__file__).resolve().parents[2]


def queue_cost(build: Path) -> dict:
    """RAM of the stream's state (sizeof stream_t, compiled for the AVR) and flash of stream.o."""
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "size.c"
        src.write_text('#include "core/stream.h"\nstream_t size_of_stream_state;\n')
        obj = Path(d) / "size.o"
        subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-c", f"-I{REPO / 'firmware/src'}",
                        f"-I{build / 'gen'}", "-isystem", str(build / "gen" / "mavlink"),
                        str(src), "-o", str(obj)], check=True)
        nm = subprocess.run(["avr-nm", "-S", str(obj)], capture_output=True, text=True, check=True)
    ram = next(int(line.split()[1], 16) for line in nm.stdout.splitlines()
               if line.endswith("size_of_stream_state"))
    so = build / "firmware" / "obj" / "core" / "stream.o"
    sz = subprocess.run(["avr-size", str(so)], capture_output=True, text=True, check=True)
    text = int(sz.stdout.splitlines()[1].split()[0])
    return {"ram_state_bytes": ram, "ram_buffer_bytes": 0, "flash_stream_o_bytes": text}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--points", type=int, default=6000)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    build = build_firmware()
    elf = build / "firmware" / "scout.elf"
    csv = loop_csv(out / "streaming_loop.csv", 60.0 * a.minutes, a.points)
    r = run_stream(csv, elf, record=False)
    s = r["stream"]
    d = r["depth"]
    fig = {"points": a.points, "duration_s": 60.0 * a.minutes, "control_rate_hz": 200,
           "points_taken": r["points_taken"], "done": r["done"], "underruns": r["underruns"],
           "dry_telemetry_frames": r["dry_telemetry"], "overruns": r["overruns"],
           "depth_min": s["depth_min"], "depth_median": s["depth_median"],
           "depth_samples": s["depth_samples"], "resends": s["resends"],
           "bytes_sent": s["bytes_sent"], "link_share": round(r["link_share"], 4),
           "rx_overflow": r["rx_overflow"], "tx_dropped": r["tx_dropped"],
           "ram_static_firmware": r["ram_static"], "stack_free": r["stack_free"],
           "cycles_max": r["cycles_max"], "wall_s": round(r["wall_s"], 1),
           "sim_s": round(r["sim_s"], 1), **queue_cost(build)}
    jog, jog_rows = jog_latency.measure(elf)
    fig["jog"] = jog
    (out / "streaming.json").write_text(json.dumps(fig, indent=2) + "\n")
    rows = [("points streamed / taken", f"{a.points} / {fig['points_taken']} ({'DONE' if r['done'] else 'not done'})"),
            ("motion", f"{fig['duration_s']:.0f} s, control at 200 Hz (psa1g40q)"),
            ("underruns (queue ran dry)", fig["underruns"]),
            ("control overruns", fig["overruns"]),
            ("queue depth while streaming: min / median (of 64)",
             f"{fig['depth_min']} / {fig['depth_median']:g} ({fig['depth_samples']} reports)"),
            ("resends", fig["resends"]),
            ("link bandwidth used by the stream (115200 baud)",
             f"{100 * fig['link_share']:.2f} % ({fig['bytes_sent']} B)"),
            ("RAM the queue takes", f"{fig['ram_state_bytes']} B of state; the points use the "
                                    "existing 64-waypoint trajectory store (0 B more)"),
            ("flash the queue takes", f"{fig['flash_stream_o_bytes']} B in stream.o (plus its "
                                      "glue in app_traj.c and link.c)"),
            ("firmware static RAM", f"{fig['ram_static_firmware']} B (budget 4096 B)"),
            ("wall / simulated time", f"{fig['wall_s']} s / {fig['sim_s']} s")] + jog_rows
    md = ["# Streaming (scout_bench.streaming)", "",
          f"`python -m scout_bench.streaming` (make bench): {a.points} points over "
          f"{a.minutes:g} minutes streamed into the firmware on the simulated robot; jog: {jog['presses']} "
          f"{jog_latency.HOW}.", "",
          "| figure | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows]
    if len(d):
        md += ["", f"Depth over time: {len(d)} ACKs, percentiles 1/10/50 of the run: "
               + " / ".join(f"{np.percentile(d[:, 1], p):g}" for p in (1, 10, 50))]
    (out / "streaming.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
