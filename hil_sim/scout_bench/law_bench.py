"""Cycles and accuracy of each generated control law, measured on the simulated ATmega2560.

Per law, one run:
  1. law call: emit it (scout_codegen), build firmware/bench/law_bench.c around it with avr-gcc
     -Os, run it on simavr through the bridge, time every call of scout_law_control_q (the
     firmware's entry point, integer units) by marker PA1, read the MCU's own outputs back from
     RAM, and compare them with the exact SDRE (a Riccati solve at the same state) on the
     accuracy set of `scout-codegen accuracy`: the trajectory's states with joint errors
     U(+-0.1) rad and velocity errors U(+-0.5) rad/s. Error metric: |u_fb - u_fb,exact| /
     |u_fb,exact|, u_fb = u - u_add (the feedback part; u_add = g(q) + Coulomb at qd_des).
  2. whole update: the real firmware built with LAW=that law, in the closed loop at
     CTRL_PERIOD_MS = --period-ms (default 5 ms = 200 Hz) over a full line_traj run
     (update_rate.py): marker PA0 per update, the firmware's overrun counter, tracking error.
Writes build/bench/law_cycles.md and .json.

Run: python -m scout_bench.law_bench [--laws psa1,psa1g40q,...] [--period-ms 5]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from scout_codegen.accuracy import test_states
from scout_codegen.emit import build_program, description_digest, emit_c, law_op_counts
from scout_model.laws import make_law
from scout_model.model import load_robot
from scout_codegen.emit_units import QD_UNITS, Q_UNITS, U_UNITS
from scout_model.files import write_atomic
from scout_model.sdc import u_add

from scout_hil.bridge import Bridge

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "firmware" / "bench" / "law_bench.c"
DEFAULT_LAWS = ["psa1", "psa2", "psa1x4", "psa1g40", "psa1g40q", "closed"]
F_CPU = 16_000_000


def to_units(X) -> np.ndarray:
    """States in the link's integer units (1e-4 rad, 1e-3 rad/s), as the firmware holds them."""
    X = np.asarray(X, float)
    n = X.shape[1] // 2
    scale = np.array([Q_UNITS] * n + [QD_UNITS] * n, float)
    return np.clip(np.rint(X * scale), -32767, 32767).astype(int)


def _overruns(c: dict) -> str:
    """The overrun figure, or why the run says nothing about it (it did not finish)."""
    if not c:
        return "-"
    if c.get("done"):
        return str(c.get("overruns"))
    said = "; ".join(c.get("statustext") or []) or "no STATUSTEXT"
    return f"run not done: {c.get('final_state')} (the firmware said: {said})"


def _states_header(X, XD) -> str:
    def rows(A):
        return ",\n".join("  {" + ", ".join(str(int(v)) for v in r) + "}" for r in to_units(A))
    return (f"#include <avr/pgmspace.h>\n#include <stdint.h>\n#define BENCH_N {len(X)}\n"
            f"static const int16_t bench_x[BENCH_N][{X.shape[1]}] PROGMEM = {{\n{rows(X)}\n}};\n"
            f"static const int16_t bench_xdes[BENCH_N][{X.shape[1]}] PROGMEM = {{\n{rows(XD)}\n}};\n")


def _symbol(elf: Path, name: str) -> int:
    out = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & 0xFFFF      # data space address (0x800000 offset dropped)
    raise RuntimeError(f"{name} not found in {elf}")


def _size(obj: Path) -> tuple[int, int]:
    """(flash, RAM) of an object: .rodata, .data and .bss all take RAM on the AVR."""
    out = subprocess.run(["avr-size", "-A", str(obj)], capture_output=True, text=True, check=True).stdout
    sec = {p[0]: int(p[1]) for p in (l.split() for l in out.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    ram = sum(v for k, v in sec.items() if k.startswith((".data", ".bss", ".rodata")))
    flash = sum(v for k, v in sec.items() if k.startswith((".text", ".progmem", ".data", ".rodata")))
    return flash, ram


def measure(robot, law_name: str, X, XD, workdir: Path, exact: bool = True) -> dict:
    """One law on the MCU over the states X, XD: cycles per call, the outputs, and (exact) their
    error against the exact SDRE (a Riccati solve per state: only where one exists)."""
    lp = build_program(robot, law_name)
    h, c = emit_c(lp, description_digest(robot, law_name, {}))
    d = workdir / law_name
    d.mkdir(parents=True, exist_ok=True)
    (d / "scout_law.h").write_text(h)
    (d / "scout_law.c").write_text(c)
    (d / "law_states.h").write_text(_states_header(X, XD))
    flags = ["-mmcu=atmega2560", f"-DF_CPU={F_CPU}UL", "-Os", "-std=gnu11", "-Wall", "-Wextra", "-Werror",
             f"-I{d}"]
    subprocess.run(["avr-gcc", *flags, "-c", "-o", str(d / "law.o"), str(d / "scout_law.c")], check=True)
    elf = d / "bench.elf"
    subprocess.run(["avr-gcc", *flags, "-o", str(elf), str(HARNESS), str(d / "law.o"), "-lm"], check=True)
    flash, ram = _size(d / "law.o")
    starts, cycles = {}, []
    done = False
    with Bridge(elf, uart="stream") as br:
        for _ in range(20000):                       # bounded: 20 simulated seconds at most
            r = br.tick([0] * 6, cycles=160000)
            for cyc, idx, level in r.markers:
                if idx == 1 and level:
                    starts[1] = cyc
                elif idx == 1 and not level and 1 in starts:
                    cycles.append(cyc - starts.pop(1))
                elif idx == 0 and level:
                    done = True
            if done:
                break
        if not done:
            raise RuntimeError(f"{law_name}: bench firmware did not finish")
        raw = br.peek(_symbol(elf, "bench_u"), len(X) * robot.n * 2)
    U = np.frombuffer(raw, dtype="<i2").reshape(len(X), robot.n).astype(float) / U_UNITS
    err = []
    ref = make_law(robot, "exact") if exact else None
    for x, xd, u in zip(X, XD, U) if exact else ():
        ua = u_add(robot, x, qd_coulomb=xd[robot.n:])
        fb_exact = -ref.gain(x) @ (x - xd)
        err.append(np.linalg.norm((u - ua) - fb_exact) / np.linalg.norm(fb_exact))
    err = err or [float("nan")]
    cyc = np.array(cycles)
    ops = law_op_counts(lp)
    return {"law": law_name, "calls": len(cyc), "cycles_median": float(np.median(cyc)),
            "cycles_max": int(cyc.max()), "ms_two_arms_max": 2 * cyc.max() / F_CPU * 1e3,
            "error_median": float(np.median(err)), "error_p95": float(np.percentile(err, 95)),
            "error_max": float(np.max(err)), "flash_bytes": flash, "ram_bytes": ram,
            "float_ops": int(sum(ops.values())), "meta": {k: v for k, v in lp.meta.items() if k != "expansion"},
            "u_mnm": np.rint(U * U_UNITS).astype(int).tolist(), "source": str(d / "scout_law.c")}


UPDATE_HARNESS = REPO / "firmware" / "bench" / "update_bench.c"
CORE = REPO / "firmware" / "src"
CORE_SOURCES = ["control", "estimator", "traj", "servo", "speed_map", "params", "crc16"]


def update_sums(robot, period_ms: int, items) -> list[list[int]]:
    """Per period, the potentiometer sums (4 ADC samples) of the desired angles plus a smooth
    deterministic offset (+-0.03 rad), as the ADC would give them."""
    t_wp = np.array([t for t, _, _ in items], float)
    q_wp = np.array([q for _, q, _ in items], float) * 1e-4
    n = int(t_wp[-1] // period_ms) + 1
    rows = []
    for k in range(n):
        t = k * period_ms
        q = np.array([np.interp(t, t_wp, q_wp[:, c]) for c in range(q_wp.shape[1])])
        q += 0.03 * np.sin(2 * np.pi * (t / 700.0 + np.arange(len(q)) / len(q)))
        pots = [robot.joints[c % robot.n].pot for c in range(len(q))]
        counts = [min(1023, max(0, round((p.offset + p.gain * v) * 1023 / 5.0))) for p, v in zip(pots, q)]
        rows.append([4 * c for c in counts])
    return rows


def update_data(period_ms: int, items, sums, ff_scale: float = 0.0, act_mode: int = 0,
                handoff: int = 0, times=None) -> str:
    """update_data.h of firmware/bench/update_bench.c: the waypoints, their feed-forward scale,
    the actuation mode and hand-off (params ACT_MODE, WP_HANDOFF), and per update its
    trajectory time [ms] (default k * period_ms) and potentiometer sums. PROGMEM only on the
    AVR: the host build of the bench reads the same header."""
    times = [k * period_ms for k in range(len(sums))] if times is None else list(times)
    assert len(times) == len(sums)
    wps = ",\n".join("  {%d, {%s}, {%s}}" % (t, ", ".join(map(str, q)), ", ".join(map(str, ff)))
                     for t, q, ff in items)
    rows = ",\n".join("  {" + ", ".join(str(int(v)) for v in r) + "}" for r in sums)
    return ("#ifdef __AVR__\n#include <avr/pgmspace.h>\n#endif\n#include \"core/traj.h\"\n"
            f"#define UB_N {len(sums)}\n#define UB_PERIOD_MS {period_ms}\n#define UB_ITEMS {len(items)}\n"
            f"#define UB_FF_SCALE {float(ff_scale)!r}f\n#define UB_ACT_MODE {int(act_mode)}\n"
            f"#define UB_HANDOFF {int(handoff)}\n"
            f"static const waypoint_t ub_items[UB_ITEMS] PROGMEM = {{\n{wps}\n}};\n"
            f"static const uint16_t ub_t[UB_N] PROGMEM = {{{', '.join(str(int(t)) for t in times)}}};\n"
            f"static const uint16_t ub_sums[UB_N][{len(items[0][1])}] PROGMEM = {{\n{rows}\n}};\n")


def run_update_bench(robot, law_name: str, workdir: Path, data_h: str) -> dict:
    """Build firmware/bench/update_bench.c (the real src/core logic and the law, -Os) around
    data_h, run it on simavr: the marker spans per pin (1..3) and the outputs' digest."""
    from scout_codegen.emit_contract import contract_header
    workdir.mkdir(parents=True, exist_ok=True)
    digest = description_digest(robot, law_name, {})
    h, c = emit_c(build_program(robot, law_name), digest)
    (workdir / "scout_law.h").write_text(h)
    (workdir / "scout_law.c").write_text(c)
    # the generated headers src/core includes, as `make firmware` writes them (scout-codegen emit-c)
    (workdir / "scout_contract.h").write_text(contract_header(robot, robot.spec.digest))
    (workdir / "update_data.h").write_text(data_h)
    flags = ["-mmcu=atmega2560", f"-DF_CPU={F_CPU}UL", "-Os", "-std=gnu11", "-Wall", "-Wextra", "-Werror",
             "-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections",
             "-DCORE_FLASH=__attribute__((__progmem__))", f"-I{CORE}", f"-I{workdir}"]
    srcs = [str(CORE / "core" / f"{n}.c") for n in CORE_SOURCES] + [str(workdir / "scout_law.c"),
                                                                   str(UPDATE_HARNESS)]
    elf = workdir / "update_bench.elf"
    subprocess.run(["avr-gcc", *flags, "-o", str(elf), *srcs, "-lm"], check=True)
    rise, spans = {}, {1: [], 2: [], 3: []}
    done = False
    with Bridge(elf, uart="stream", marker_pins="A0,A1,A2,A3") as br:
        for _ in range(20000):
            r = br.tick([0] * 6, cycles=160000)
            for cyc, idx, level in r.markers:
                if idx == 0 and level:
                    done = True
                elif level:
                    rise[idx] = cyc
                elif idx in rise:
                    spans[idx].append(cyc - rise.pop(idx))
            if done:
                break
        if not done:
            raise RuntimeError(f"{law_name}: update bench did not finish")
        out = int.from_bytes(br.peek(_symbol(elf, "ub_digest"), 2), "little")
    return {"spans": spans, "digest": out, "elf": elf}


def ff_items(items, scale: float = 0.01):
    """line_traj's waypoints with feed-forward counts on every channel, -20..20 (0.2 N m at
    `scale`, a carried load's magnitude), varying from waypoint to waypoint."""
    return [(t, q, tuple((7 * k + 3 * c) % 41 - 20 for c in range(len(q))))
            for k, (t, q, _) in enumerate(items)], scale


def stage_costs(robot, law_name: str, workdir: Path, period_ms: int = 5) -> dict:
    """Cycles of each stage of one control update (firmware/bench/update_bench.c: the real
    src/core logic and the law on simavr, interrupts off) over line_traj at period_ms, and the
    whole update again with feed-forward on every waypoint (ff_items)."""
    from scout_hil.line_traj import line_waypoints
    items = line_waypoints()
    sums = update_sums(robot, period_ms, items)
    spans = run_update_bench(robot, law_name, workdir / f"stages-{law_name}",
                             update_data(period_ms, items, sums))["spans"]
    measure_c, traj_c = np.array(spans[2][0::2]), np.array(spans[2][1::2])
    run_c, law_c = np.array(spans[3]), np.array(spans[1])
    map_c = run_c - law_c - traj_c
    whole = measure_c + run_c
    fitems, scale = ff_items(items)
    fspans = run_update_bench(robot, law_name, workdir / f"stages-ff-{law_name}",
                              update_data(period_ms, fitems, sums, ff_scale=scale))["spans"]
    whole_ff = np.array(fspans[2][0::2]) + np.array(fspans[3])

    def st(a):
        return {"median": int(np.median(a)), "max": int(a.max())}
    return {"law": law_name, "updates": len(run_c), "period_ms": period_ms,
            "pots_estimator": st(measure_c), "interpolation_handoff": st(traj_c), "law_both_arms": st(law_c),
            "ff_speed_pulse_mapping": st(map_c), "whole_without_interrupts": st(whole),
            "whole_with_feed_forward": st(whole_ff)}


def expansion_text(lp) -> str:
    """Where the law's approximation is taken, for the table's notes."""
    m = lp.meta
    if "expansion" in m:
        return ("one point, line_traj's middle (t = 1.5 s): x0 = ["
                + ", ".join(f"{v:.4g}" for v in m["expansion"]) + "]")
    if lp.points:
        return (f"{len(lp.points)} points, the nearest in q[{', '.join(map(str, lp.select))}]: "
                + "; ".join("(" + ", ".join(f"{v:.3f}" for v in p) + ")" for p in lp.points)
                + " rad, at rest (centres of equal time slices of line_traj)")
    if lp.table is not None:
        t = lp.table
        return (f"grid of {' x '.join(map(str, t.shape))} nodes over q[{', '.join(map(str, t.select))}], "
                f"spacing {t.h:g} rad from the joint limits, the nearest node; velocities expanded "
                "about 0" + ("; Q15 fixed point" if t.fixed_point else ""))
    return "none (closed form, exact for this model's SDC choice)"


def closed_loop(name: str, period_ms: int) -> dict:
    """Firmware built with LAW=name (builds.build_firmware), run at period_ms (update_rate)."""
    from .builds import build_firmware
    from .update_rate import run
    elf, info = build_firmware(name)
    if not info["built"]:
        return {"error": info.get("error", "build failed")}
    out = {"flash_bytes": info.get("flash_bytes"), "ram_bytes": info.get("ram_bytes")}
    out.update(run(elf, period_ms=period_ms))
    return out


def _ms(c) -> str:
    return "-" if c is None else f"{c / F_CPU * 1e3:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--laws", default=",".join(DEFAULT_LAWS))
    ap.add_argument("--robot", default="scout3")
    ap.add_argument("--traj", default="line_traj")
    ap.add_argument("--period-ms", type=int, default=5, help="control period of the closed-loop run")
    ap.add_argument("--no-closed-loop", action="store_true", help="only the per-call law bench")
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    args = ap.parse_args(argv)
    robot = load_robot(args.robot)
    _, Xd, Xm = test_states(robot, args.traj, 61, 1)
    load0 = [round(v, 2) for v in os.getloadavg()]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.laws.split(","):
            r = measure(robot, name, Xm, Xd, Path(tmp))
            r["expansion"] = expansion_text(build_program(robot, name))
            if robot.name == "scout3":
                r["stages"] = stage_costs(robot, name, Path(tmp), args.period_ms)
            if not args.no_closed_loop and robot.name == "scout3":
                r["closed_loop"] = closed_loop(name, args.period_ms)
            rows.append(r)
            cl = r.get("closed_loop", {})
            print(f"{name}: law {r['cycles_max']} cycles worst per arm, error max {r['error_max']:.3%}; "
                  f"whole update worst {cl.get('update_cycles_max')}, overruns {cl.get('overruns')}",
                  flush=True)
    hz = 1000 // args.period_ms
    md = [f"# Control update cost on the simulated ATmega2560 ({args.robot}, {args.traj})", "",
          "Produced by `python -m scout_bench.law_bench` (`make bench`), one run; load average "
          f"{load0} at its start (cycle counts are simulated, independent of the load).", "",
          "**Whole update** (columns 2-4): cycles between the rising and falling edge of marker PA0 "
          "around the firmware's app_control_update, measured on simavr at 16 MHz in the closed "
          f"loop: line_traj with both arms holding 0.3 kg, control period {args.period_ms} ms "
          f"({hz} Hz), telemetry at 20 Hz, every update from START to 1 s after the motion's end. "
          "One update = read the potentiometer sums, estimate angle and velocity (6 joints), "
          "interpolate the trajectory and the servo hand-off, the law for both arms "
          "(scout_law_control_q: feedback + gravity + Coulomb), add the feed-forward, map torque "
          "to servo speed and angle to pulse, command the 6 servos; interrupts taken meanwhile are "
          "included, telemetry is sent after the edge. Overruns: the firmware's own counter "
          "(updates started 1 ms or more late), zeroed right after START. Firmware cycles_max: the "
          "firmware's own worst update (SCOUT_STATUS.cycles_max, Timer1 around the same code as "
          "PA0) in the last status, counted from the same RESET_STATS (a run that lost the link "
          "counts from wherever that command was taken). Errors: the plant's "
          "true end-effector error over the motion, peak and RMS.", "",
          "**Law call** (columns 5-6): one call of scout_law_control_q (one arm), marker PA1, "
          "on a bench firmware (firmware/bench/law_bench.c) without interrupts; the 'in loop' "
          "column is both arms in the closed-loop run above (marker PA1, interrupts included).", "",
          "**Error** (columns 7-8): test set = the 61 states of `scout-codegen accuracy` (line_traj "
          "sampled at 61 instants, desired state on it, measured state perturbed by joint errors "
          "U(+-0.1) rad and velocity errors U(+-0.5) rad/s, seed 1), given to the MCU in the "
          "firmware's integer units (1e-4 rad, 1e-3 rad/s); metric = |u_fb - u_fb,exact|_2 / "
          "|u_fb,exact|_2 per state with u_fb = u - u_add (u read back from the MCU in 1e-3 N m; "
          "u_add = g(q) + Coulomb(qd_des) of the model) and u_fb,exact = -G_SDRE(x)(x - x_des) from "
          "a Riccati solve at the same state; median and max over the set (the max moves with the "
          "set: it is its single worst state).", "",
          "**Flash / RAM**: the whole firmware built with that law (avr-size; RAM = static .data + "
          ".bss, budget 4096 B); law flash = the law object alone.", "",
          "psa1 (one expansion point, straight-line float code after sympy CSE) is the naive "
          "baseline. A law whose update takes longer than the period leaves the firmware no slack "
          "to read the link: the host's heartbeats go unread, it holds, and its row says so in "
          "place of an overrun count (a RESET_STATS read that late has zeroed it).", "",
          "| law | update cycles median | update cycles worst | update worst (ms) | firmware cycles_max | law call cycles worst (1 arm) | law in loop worst (2 arms) | error median | error max | overruns at "
          f"{hz} Hz | peak error (mm) | RMS error (mm) | firmware flash (B) | firmware RAM (B) | law flash (B) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c = r.get("closed_loop", {})
        md.append(f"| {r['law']} | {c.get('update_cycles_median', '-')} | {c.get('update_cycles_max', '-')} | "
                  f"{_ms(c.get('update_cycles_max'))} | {c.get('firmware_cycles_max', '-')} | {r['cycles_max']} | "
                  f"{c.get('law_cycles_max', '-')} | {r['error_median']:.3%} | {r['error_max']:.3%} | {_overruns(c)} | "
                  f"{c.get('peak_err_true_mm', '-')} | {c.get('rms_err_true_mm', '-')} | {c.get('flash_bytes', '-')} | "
                  f"{c.get('ram_bytes', '-')} | {r['flash_bytes']} |")
    md += ["", "Expansion points:", ""] + [f"- {r['law']}: {r['expansion']}" for r in rows]
    md += ["", "**Stages of one update** (firmware/bench/update_bench.c: the firmware's src/core logic "
           "and the law on simavr with interrupts off, line_traj's waypoints, potentiometer sums of "
           f"the desired angles + 0.03 rad, one update per {args.period_ms} ms of trajectory time; "
           "cycles median / worst; the last column: the whole update again with feed-forward on "
           "every waypoint, counts of -20..20 at 0.01 N m, as a carried load gives):", "",
           "| law | pots + estimator | interpolation + hand-off | law, both arms | feed-forward + speed/pulse mapping | whole | whole, with feed-forward |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        g = r.get("stages")
        if g:
            md.append(f"| {r['law']} | " + " | ".join(
                f"{g[k]['median']} / {g[k]['max']}" for k in ("pots_estimator", "interpolation_handoff",
                                                           "law_both_arms", "ff_speed_pulse_mapping",
                                                           "whole_without_interrupts",
                                                           "whole_with_feed_forward")) + " |")
    out = Path(args.out)
    write_atomic(out / "law_cycles.md", "\n".join(md) + "\n")
    keep = [{k: v for k, v in r.items() if k not in ("u_mnm", "source")} for r in rows]
    write_atomic(out / "law_cycles.json", json.dumps({"load_average_start": load0, "period_ms": args.period_ms,
                                                       "rows": keep}, indent=2, default=str) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
