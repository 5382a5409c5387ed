"""`python -m scout_bench.hil`: the simulator's figures, to build/bench/hil.md and hil.json
(the tables: hil_report.py).

Sections (all by default; `--only speed,laws,...`):
  speed        plant cost per step, lockstep tick cost, bridge speed on the real firmware,
               simulated seconds per wall second of the 3 s two-arm run (the default firmware
               at 200 Hz and at the study's 20 Hz, the study's psa1; median of 3), and where
               the default firmware's awake cycles go (scout_bench.profile); beside them what
               the simulator's own parts are expected to cost (SPEED_EXPECTED) and whether they did
  laws         the firmware's own control-update cost (SCOUT_TELEMETRY.cycles, SCOUT_STATUS
               .cycles_max, marker pins) per law configuration, each built by
               `make firmware LAW=... BUILD=build/hil/fw-LAW`, in the closed loop
  table        peak errors, one arm 0.09 kg / both arms 0.3 kg: both actuator mappings x both
               servo number sets, the servo model (drive "coast", the description's) beside
               the P+D loop it replaced (drive "pd"), and drive "brake" as a sensitivity row
  capacity     load-carrying capacity by bisection, same grid, coast and pd
  sensitivity  capacity with the servo loop's stiffness and damping at -20 % / +20 % and the
               other drive style, for coast and for pd
  flexible     the flexible-joint plant on the study's two cases, coast and pd
  reset        warm resume after a watchdog reset between pulses and during them, coast and pd
  demo         `make demo`'s run (default firmware at 200 Hz, both arms, no load) through the
               pty on the wall clock: true and telemetry peak errors, each drive
  compare      (on request) idle cost and the two-arm run of another build (--compare-elf)
Wall-clock figures depend on the machine's load (printed beside them); CPU times are given too.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")    # BLAS threads spin on a 2-core machine

import numpy as np  # noqa: E402

from . import builds, experiment as ex  # noqa: E402
from scout_hil import servo as ex_servo  # noqa: E402
from .builds import build_firmware  # noqa: E402
from .hil_report import DRIVE, DRIVE_LABEL, OLD_DRIVE, OTHER_DRIVE, write  # noqa: E402
from .hil_speed import SPEED_EXPECTED, SPEED_RUNS, compare, speed  # noqa: E402,F401

REPO = Path(__file__).resolve().parents[2]
LAWS = ["psa1", "psa1x4", "psa1g40", "psa1g40q", "closed"]
SECTIONS = ["speed", "laws", "table", "capacity", "sensitivity", "flexible", "reset", "demo"]
EXTRA = ["compare"]     # only on request: needs --compare-elf


def law_costs(laws) -> list:
    rows = []
    for law in laws:
        elf, info = build_firmware(law)
        if not info["built"]:
            rows.append(info)
            continue
        marks = {0: [], 1: []}
        rise = {}

        def on_reply(sim, r, rise=rise, marks=marks):
            for cyc, idx, level in r.markers:
                if level:
                    rise[idx] = cyc
                elif idx in rise:
                    marks.setdefault(idx, []).append(cyc - rise.pop(idx))

        r = ex.run_line(elf, case="both", payload=0.3, settle=0.5, on_reply=on_reply)
        tel = r.tel
        run = (tel["state"] == 3) | (tel["state"] == 5)
        cyc = tel["cycles"][run]
        info.update({
            "update_cycles_median": int(statistics.median(cyc)), "update_cycles_max": int(cyc.max()),
            "status_cycles_max": r.cycles_max, "update_ms_max": round(float(cyc.max()) / 16000, 2),
            "law_cycles_marker_max": max(marks.get(1) or [0]),
            "update_cycles_marker_max": max(marks.get(0) or [0]),
            "overruns": r.overruns, "cpu_load_at_50ms": round(float(cyc.max()) / 800000, 3),
            "peak_err_true_mm": round(1e3 * r.peak_err_true, 1),
            "peak_err_meas_mm": round(1e3 * r.peak_err_meas, 1),
            "final_err_mm": round(1e3 * r.final_err, 1), "x_real_time": round(r.sim_s / r.wall_s, 2)})
        old = ex.run_line(elf, case="both", payload=0.3, settle=0.5, keep=False, drive=OLD_DRIVE)
        info.update({"peak_err_true_mm_pd": round(1e3 * old.peak_err_true, 1),
                     "peak_err_meas_mm_pd": round(1e3 * old.peak_err_meas, 1)})
        rows.append(info)
        print(f"  law {law}: {info}", flush=True)
    return rows


def table(elf) -> list:
    grid = [(servo_set, act, drive) for servo_set in ("study", "datasheet")
            for act in ("speed", "stiffness") for drive in (DRIVE, OLD_DRIVE)]
    grid += [("study", "speed", OTHER_DRIVE)]
    rows = []
    for servo_set, act, drive in grid:
        for case, m in (("one", 0.09), ("both", 0.3)):
            r = ex.run_line(elf, case=case, payload=m, servo_set=servo_set, act_mode=act,
                            keep=False, settle=1.0, drive=drive)
            s = r.summary()
            s.update(servo_set=servo_set, act_mode=act, drive=drive, study_peak=ex.STUDY_PEAK[case])
            rows.append(s)
            print(f"  {servo_set} {act} {drive} {case} {m}: peak {s['peak_err_true']} ok {s['ok']}",
                  flush=True)
    return rows


def capacities(elf, grid, tol) -> list:
    rows = []
    for label, kw in grid:
        for case in ("one", "both"):
            start = 0.09 if case == "one" else 0.3
            c = ex.capacity(elf, case=case, start=start, tol=tol, settle=0.5, **kw)
            c.update(label=label, **{k: v for k, v in kw.items()})
            rows.append(c)
            print(f"  capacity {label} {case}: {c['capacity']} kg ({len(c['runs'])} runs)", flush=True)
    return rows


def flexible(elf) -> list:
    rows = []
    for drive in (DRIVE, OLD_DRIVE):
        for case, m in (("one", 0.09), ("both", 0.3)):
            s = ex.run_line(elf, case=case, payload=m, flexible=True, keep=False, drive=drive).summary()
            s["drive"] = drive
            rows.append(s)
    return rows


def resets(elf, drive=None) -> dict:
    out = {"drive": drive or DRIVE}
    runs = {}
    for name, phase in (("between_pulses", 5000), ("during_pulses", 1000)):
        rises = set()

        def hook(sim, rep, rises=rises):
            rises.add(rep.servos[0].last_rise)
        r = ex.run_line(elf, case="both", payload=0.3, reset_at=1.5, reset_phase_us=phase,
                        settle=0.3, on_reply=hook, drive=drive)
        rs = sorted(x for x in rises if x)
        gaps = np.diff(rs) / 16e3
        (cycle, kind, mcusr), = r.events["resets"]
        t_r = cycle / 16e6
        rec = r.rec
        k = np.searchsorted(rec["t"], t_r)
        P = rec["pulse_us"]
        det = ~rec["attached"][k:].all(axis=1)
        runs[name] = (rec, k)
        z = ex._ee_many(ex.robot_of(), 0, rec["q"][k:k + 150, :3])[:, 2]
        out[name] = {"reset_s": round(t_r, 4), "kind": kind, "mcusr": mcusr,
                     "pulse_change_us_max": round(float(np.max(np.abs(P[k:] - P[k - 1]))), 3),
                     "first_reply_pulse_us": P[k].round(2).tolist(),
                     "servos_limp_ms": int(det.sum()),
                     "longest_pulse_gap_ms": round(float(gaps.max()), 2),
                     "ee_z_change_150ms_mm": round(1e3 * float(z[-1] - z[0]), 2)}
    (ra, ka), (rb, kb) = runs["between_pulses"], runs["during_pulses"]
    n = 100
    d = np.abs(rb["q"][kb:kb + n] - ra["q"][ka:ka + n]).max(axis=0)
    out["runt_effect_rad_100ms"] = d.round(4).tolist()
    return out


def demo() -> list:
    """`make demo` is `scout-host run line_traj --arms both` on the simulator: the default
    firmware (build/firmware/scout.elf) at its 200 Hz, no load, through the pty on the wall clock.
    The same run through run_line gives the plant's true error beside the telemetry's."""
    from scout_hil.api import DEFAULT_ELF
    rows = []
    for drive in (DRIVE, OLD_DRIVE, OTHER_DRIVE):
        r = ex.run_line(DEFAULT_ELF, case="both", payload=0.0, params={"CTRL_PERIOD_MS": 5},
                        uart="pty", clock="wall", keep=False, drive=drive)
        s = r.summary()
        s.update(drive=drive, elf=str(DEFAULT_ELF))
        rows.append(s)
        print(f"  demo {drive}: true {s['peak_err_true']} meas {s['peak_err_meas']}", flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scout_bench.hil", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help="comma-separated sections (also: compare, with --compare-elf)")
    ap.add_argument("--compare-elf", help="section compare: another firmware ELF to time against")
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--tol", type=float, default=0.005, help="capacity bisection tolerance, kg")
    ap.add_argument("--fw-root", default=str(builds.BUILD_ROOT),
                    help="firmware builds go to FW_ROOT/fw-LAW (default build/hil)")
    ap.add_argument("--no-build", action="store_true",
                    help="use the ELFs already in FW_ROOT/fw-LAW (do not run make)")
    a = ap.parse_args(argv)
    builds.configure(a.fw_root, a.no_build)
    out = Path(a.out)
    only = [s for s in a.only.split(",") if s]
    bad = set(only) - set(SECTIONS) - set(EXTRA)
    if bad:
        ap.error(f"unknown sections {sorted(bad)}")
    if "compare" in only and not a.compare_elf:
        ap.error("--only compare needs --compare-elf ELF")
    elf, info = build_firmware("psa1")
    if not info["built"]:
        print(f"scout_bench.hil: make firmware failed: {info.get('error')}", file=sys.stderr)
        return 1
    prev = out / "hil.json"
    res = json.loads(prev.read_text()) if prev.exists() and set(only) != set(SECTIONS) else {}
    res.update(date=time.strftime("%Y-%m-%d %H:%M"), elf=str(elf))
    t0 = time.perf_counter()
    for sec in only:
        print(f"scout_bench.hil: {sec} ...", flush=True)
        if sec == "speed":
            res["speed"] = speed(elf)
        elif sec == "laws":
            res["laws"] = law_costs([x for x in a.laws.split(",") if x])
        elif sec == "table":
            res["table"] = table(elf)
        elif sec == "capacity":
            grid = [(f"{ss} numbers, {am} mapping, {DRIVE_LABEL[d]}",
                     {"servo_set": ss, "act_mode": am, "drive": d})
                    for ss in ("study", "datasheet") for am in ("speed", "stiffness")
                    for d in (DRIVE, OLD_DRIVE)]
            res["capacity"] = capacities(elf, grid, a.tol)
        elif sec == "sensitivity":
            grid = []
            for d in (DRIVE, OLD_DRIVE):
                damp = ("motor damping stall/w_nl" if d != OLD_DRIVE else
                        f"loop damping {ex_servo.PD_LOOP_DAMPING} N m s/rad")
                grid += [(f"{DRIVE_LABEL[d]}: nominal (stall at 40 us, {damp})", {"drive": d})]
                grid += [(f"{DRIVE_LABEL[d]}: stiffness x {s}", {"drive": d, "stiffness_scale": s})
                         for s in (0.8, 1.2)]
                grid += [(f"{DRIVE_LABEL[d]}: {damp.split(' ')[0]} damping x {s}",
                          {"drive": d, "damping_scale": s}) for s in (0.8, 1.2)]
                if d == DRIVE:
                    grid += [(f"{DRIVE_LABEL[OTHER_DRIVE]}: nominal", {"drive": OTHER_DRIVE})]
            res["sensitivity"] = capacities(elf, grid, a.tol)
        elif sec == "flexible":
            res["flexible"] = flexible(elf)
        elif sec == "reset":
            res["reset"] = resets(elf)
            res["reset_pd"] = resets(elf, OLD_DRIVE)
        elif sec == "demo":
            res["demo"] = demo()
        elif sec == "compare":
            res["compare"] = compare(elf, a.compare_elf)
        write(res, out)
    res["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    write(res, out)
    print((out / "hil.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
