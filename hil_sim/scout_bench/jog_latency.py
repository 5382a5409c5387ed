"""Jog on the simulated robot, and its latency from a key press to a change of servo pulse.

`run_jog` runs scout-host's jog loop (scout_host.jog.loop, the one `scout-host jog` runs) with a
scripted key source against the real firmware on simavr over the in-process UART stream
(simulated time, flat out, so the figures do not depend on how busy the machine is). Every tick
the bridge reports each servo channel's last complete pulse (its rising edge's cycle and its
width); a press's latency is from the moment the key is pressed (its scripted time: the loop
polls every 5 ms, and that wait counts) to the rising edge of the first pulse whose width
differs from the one before the press. Presses are spaced so the servos have settled before
each one (a press while pulses still ramp toward the previous setpoint is not counted).

    python -m scout_bench.jog_latency [--out build/bench] [--presses 40]

writes build/bench/jog.{md,json}: median and maximum latency, the presses counted, what the
loop sent.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from scout_hil.api import DEFAULT_ELF, start
from scout_hil.line_traj import robot_of, start_pose
from scout_host.jog.keys import ScriptedKeys
from scout_host.jog.loop import JogLoop
from scout_host.link import Link, Recorder
from scout_host.link.contract import Q_UNIT

from .stream_run import build_firmware

REPO = Path(__file__).resolve().parents[2]
PRESS_SPACING_S = 0.5
SETTLED_S = 0.06            # pulses unchanged this long before a press: it is counted
DIRECTIONS = ("x+", "z+", "x-", "z-")
PULSE_JITTER_S = 0.4e-6     # a pulse counts as changed when its width moved more than this:
                            # the pin edges jitter by up to ~5 CPU cycles (0.3 us) with the
                            # interrupts in front of them; a command moves it by 0.5 us ticks


PHASE_STEP_S = 0.0137       # spreads the presses over the servos' 20 ms frame


def press_script(presses: int, first_s: float = 1.0, spacing: float = PRESS_SPACING_S) -> list:
    """Presses `spacing` apart plus a shift that walks through the 20 ms pulse frame: a key
    comes at any moment of the frame, and the latency depends on where."""
    return [(first_s + k * spacing + (k * PHASE_STEP_S) % 0.02, DIRECTIONS[k % len(DIRECTIONS)])
            for k in range(presses)]


def run_jog(script, elf=None, *, arms: str = "both", step_mm: float = 2.0,
            speed_mm_s: float = 40.0, tail_s: float = 1.0, sign_key: bytes | None = None,
            bridge=None, record: bool = True, link_loss_s: float = 0.0) -> dict:
    """The jog loop with scripted keys on the simulated robot. Returns the sent points, the
    pulse changes (sim time of the rising edge, channel; beyond the edges' jitter), the refusals, the last telemetry,
    and, with link_loss_s, the state after the host went silent that long. sign_key: the
    firmware is provisioned with it first and every frame the jog sends is signed."""
    from scout_host.plan import resolve_arms
    robot = robot_of()
    active = resolve_arms(robot, arms)
    run = start(elf or DEFAULT_ELF, robot=robot, arms="both", uart="stream", q0=start_pose(robot),
                record=record, bridge=bridge)
    sim = run.sim
    f_cpu = sim.bridge.f_cpu
    changes, last = [], [None] * 6

    jitter = f_cpu * PULSE_JITTER_S

    def on_reply(s, r):
        for c, sv in enumerate(r.servos):
            if sv.n_new and sv.width_cycles:
                w = sv.width_cycles
                if last[c] is None:
                    last[c] = w
                elif abs(w - last[c]) > jitter:
                    changes.append((sv.last_rise / f_cpu, c))
                    last[c] = w
    sim.on_reply = on_reply
    link = Link(run.stream, nonce=0)
    log = Recorder(link)
    keys = ScriptedKeys(script)
    said = []
    res = {}
    try:
        link.connect(3.0)
        link.pump(0.3)
        if sign_key is not None:
            from .stream_run import provision
            provision(link, sign_key, 400_000_000_000)
        tel = next(t.msg for t in reversed(log.telemetry))
        q_now = np.asarray(tel.q, dtype=float).reshape(len(robot.arms), robot.n) * Q_UNIT
        sent = []
        loop = JogLoop(link, robot, q_now, active, keys, step_mm=step_mm, speed_mm_s=speed_mm_s,
                       say=said.append,
                       on_point=lambda now, p: sent.append((now, p)), stream_id=31)
        loop.start()
        t_keys = link.now()
        end = t_keys + (script[-1][0] if script else 0.0) + tail_s
        loop.run(until=lambda now: now >= end)
        res["pulses_before_silence"] = [last[c] for c in range(6)]
        if link_loss_s > 0:
            link.heartbeats = False              # the host goes silent: no heartbeat, no point
            n0 = len(changes)
            run.stream.advance(link_loss_s)
            msgs = link.poll(0.1)
            res["after_loss"] = [x for x in msgs if x.get_type() == "SCOUT_TELEMETRY"]
            res["changes_after_loss"] = changes[n0:]
            res["pulses_after_loss"] = [last[c] for c in range(6)]
        res.update({"sent": sent, "said": said, "refusals": loop.refusals,
                    "stepper": loop.stepper, "q_start": q_now, "t_keys": t_keys,
                    "pressed": keys.pressed, "summary": loop.summary(),
                    "telemetry": [t.msg for t in log.telemetry], "m": link.mavlink,
                    "statuses": [s for s in log.statuses]})
    finally:
        res["bridge_log"] = run.stop() or ""
    res["changes"] = changes
    res["robot"] = robot
    res["sim_q"] = sim.record.arrays()["q"] if record else None
    res["sim_t"] = sim.record.arrays()["t"] if record else None
    return res


def latencies(res, script, active_channels) -> tuple[list, int]:
    """Press -> first changed pulse on a jogged channel, for presses with settled pulses."""
    ch = set(active_channels)
    ch_changes = [(t, c) for t, c in res["changes"] if c in ch]
    out, skipped = [], 0
    for ts, _ in script:
        t_press = res["t_keys"] + ts
        before = [t for t, _ in ch_changes if t_press - SETTLED_S < t <= t_press]
        after = [t for t, _ in ch_changes if t > t_press]
        if before or not after:
            skipped += 1
            continue
        out.append(after[0] - t_press)
    return out, skipped


def measure(elf, presses: int = 40) -> tuple[dict, list[tuple[str, str]]]:
    """The latency figures of `presses` scripted presses against `elf`, and their table rows."""
    script = press_script(presses)
    r = run_jog(script, elf, arms="both", record=False)
    lat, skipped = latencies(r, script, range(6))
    ms = np.array(lat) * 1e3
    s = r["summary"]
    fig = {"presses": presses, "counted": len(lat), "skipped_unsettled": skipped,
           "latency_median_ms": round(float(np.median(ms)), 2) if ms.size else None,
           "latency_max_ms": round(float(ms.max()), 2) if ms.size else None,
           "latency_min_ms": round(float(ms.min()), 2) if ms.size else None,
           "point_period_ms": 50, "horizon_points": 2, "setpoints": s["setpoints"],
           "taken": s["taken"], "idle_holds": s["idle_holds"], "refusals": s["refusals"],
           "control_rate_hz": 200, "firmware": str(elf)}
    rows = [("jog: presses counted (pulses settled before)", f"{len(lat)} of {presses}"),
            ("jog latency, key press to changed servo pulse: median", f"{fig['latency_median_ms']} ms"),
            ("jog latency: max", f"{fig['latency_max_ms']} ms"),
            ("jog latency: min", f"{fig['latency_min_ms']} ms"),
            ("jog: setpoints sent / taken", f"{s['setpoints']} / {s['taken']} (every 50 ms while "
                                            "moving, at most 2 ahead)"),
            ("jog: idle holds (the queue ran dry between presses)", str(s["idle_holds"]))]
    return fig, rows


HOW = (f"scripted key presses ({', '.join(DIRECTIONS)} in turn, {PRESS_SPACING_S:g} s apart, "
       "2 mm steps, both arms) into `scout-host jog`'s loop against the product firmware "
       "(psa1g40q, 200 Hz) on the simulated robot; latency = key press to the rising edge of the "
       "first servo pulse whose width changed")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    ap.add_argument("--presses", type=int, default=40)
    ap.add_argument("--elf", default=None, help="firmware (default: the product build of "
                                                "scout_bench.streaming, psa1g40q at 200 Hz)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    elf = build_firmware() / "firmware" / "scout.elf" if a.elf is None else Path(a.elf)
    fig, rows = measure(elf, a.presses)
    (out / "jog.json").write_text(json.dumps(fig, indent=2) + "\n")
    md = ["# Jog latency (scout_bench.jog_latency)", "",
          f"`python -m scout_bench.jog_latency`: {a.presses} {HOW}.", "",
          "| figure | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows]
    (out / "jog.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
