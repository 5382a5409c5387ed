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
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")    # BLAS threads spin on a 2-core machine

import numpy as np  # noqa: E402

from . import experiment as ex  # noqa: E402
from scout_hil import servo as ex_servo  # noqa: E402
from scout_hil.bridge import Bridge, parse_stats  # noqa: E402
from .hil_report import DRIVE, DRIVE_LABEL, OLD_DRIVE, OTHER_DRIVE, write  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
LAWS = ["psa1", "psa1x4", "psa1g40", "psa1g40q", "closed"]
SECTIONS = ["speed", "laws", "table", "capacity", "sensitivity", "flexible", "reset", "demo"]
EXTRA = ["compare"]     # only on request: needs --compare-elf
TEST_FW = REPO / "tests" / "hil" / "fw" / "hil_testfw.c"


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


BUILD_ROOT = Path("build") / "hil"       # BUILD_ROOT/fw-LAW (relative to the repository)
NO_BUILD = False


def build_firmware(law: str) -> tuple[Path, dict]:
    build = BUILD_ROOT / f"fw-{law}"
    if NO_BUILD:
        elf = (REPO / build / "firmware" / "scout.elf")
        info = {"law": law, "built": elf.exists(), "elf": str(elf)}
        if not elf.exists():
            info["error"] = "no ELF (--no-build)"
        return elf, info
    proc = subprocess.run(["make", "-s", "firmware", f"LAW={law}", f"BUILD={build}"], cwd=REPO,
                          capture_output=True, text=True)
    info = {"law": law, "built": proc.returncode == 0}
    m = re.search(r"flash (\d+) B .* static RAM (\d+) B", proc.stdout)
    if m:
        info["flash_bytes"], info["ram_bytes"] = int(m.group(1)), int(m.group(2))
    info["elf"] = str(build / "firmware" / "scout.elf")
    if proc.returncode:
        info["error"] = (proc.stderr.strip().splitlines() or ["?"])[-1]
    return REPO / build / "firmware" / "scout.elf", info


def test_firmware() -> Path:
    out = REPO / "build" / "hil" / "bench" / "hil_testfw.elf"
    out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-Os", "-o", str(out),
                    str(TEST_FW)], check=True)
    return out

def plant_costs() -> dict:
    from scout_hil.grasp import GraspedObject
    from scout_hil.plant import ArmPlant, Plant
    from scout_hil.servo import ServoBank, ServoParams
    out = {}
    q0 = ex.start_pose()
    for name, rname, arms, grasp, flex in (("one arm, rigid", "scout3", 1, False, False),
                                           ("two arms, rigid", "scout3", 2, False, False),
                                           ("two arms, grasp", "scout3", 2, True, False),
                                           ("two arms, flexible, grasp", "scout3_flex", 2, True, True)):
        r = ex.robot_of(rname)
        pa = [ArmPlant(a.name, r.with_payload(0.0 if grasp else 0.09), q0[i], a.base)
              for i, a in enumerate(r.arms[:arms])]
        sv = ServoBank([ServoParams.from_joint(j) for _ in pa for j in r.joints])
        p = Plant(pa, sv, None, coupling=GraspedObject(0.3) if grasp else None, flexible=flex)
        p.command([s.angle_to_pulse(x) for s, x in zip(sv.params, p.theta + 0.2)], [True] * sv.n)
        for _ in range(50):
            p.step(1e-3)
        t = time.process_time()
        for _ in range(2000):
            p.step(1e-3)
        out[name] = round((time.process_time() - t) / 2000 * 1e6, 1)
    return out


def lockstep_tick(fw: Path, seconds: float = 3.0) -> dict:
    c0 = children_cpu()
    with Bridge(fw, uart="stream") as b:
        adc = np.array([2500] * 6)
        for _ in range(20):
            b.tick(adc)
        n = int(seconds * 1000)
        t0, p0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            b.tick(adc)
        wall, py = time.perf_counter() - t0, time.process_time() - p0
    return {"firmware": fw.name, "ticks": n, "tick_wall_us": round(wall / n * 1e6, 1),
            "driver_cpu_us": round(py / n * 1e6, 1),
            "bridge_cpu_us": round((children_cpu() - c0) / n * 1e6, 1)}


def bridge_speed(elf: Path, seconds: float = 3.0) -> dict:
    c0 = children_cpu()
    with Bridge(elf, uart="stream") as b:
        adc = np.array([2500, 1500, 3500, 2500, 1500, 3500])
        t0 = time.perf_counter()
        for _ in range(int(seconds * 1000)):
            b.tick(adc)
        wall = time.perf_counter() - t0
    cpu = children_cpu() - c0
    return {"firmware": str(elf), "state": "idle (no run, no host)",
            "simulated_s": seconds, "wall_s": round(wall, 3),
            "effective_MHz_bridge_cpu": round(seconds * 16 / cpu, 1),
            "bridge_cpu_us_per_tick": round(cpu / seconds / 1000 * 1e6, 1)}


def timed_run(elf, **kw) -> dict:
    c0, p0 = children_cpu(), time.process_time()
    r = ex.run_line(elf, keep=False, stats=True, **kw)
    cpu_b, cpu_p = children_cpu() - c0, time.process_time() - p0
    ticks = r.sim_s * 1000
    out = {"case": kw.get("case"), "payload": kw.get("payload"), "params": kw.get("params"),
           "simulated_s": round(r.sim_s, 3), "wall_s": round(r.wall_s, 3),
           "x_real_time": round(r.sim_s / r.wall_s, 2),
           "python_cpu_us_per_tick": round(cpu_p / ticks * 1e6, 1),
           "bridge_cpu_us_per_tick": round(cpu_b / ticks * 1e6, 1),
           "x_real_time_if_bridge_alone_on_a_core": round(r.sim_s / cpu_b, 2),
           "x_real_time_if_python_alone_on_a_core": round(r.sim_s / cpu_p, 2),
           "done": r.done, "overruns": r.overruns, "update_cycles_max": r.cycles_max}
    st = parse_stats(r.bridge_log)
    out.update({k: st[k] for k in ("firmware_awake_pct", "awake_cycles") if k in st})
    # the bridge's own clock of its simulating time (its CPU time also holds the polling for
    # the next tick, bridge.c wait_input)
    busy = st.get("simulating_s", 0.0)
    if busy > 0:
        out["bridge_busy_us_per_tick"] = round(busy / ticks * 1e6, 1)
        out["x_real_time_if_bridge_alone_on_a_core"] = round(r.sim_s / busy, 2)
        if "awake_cycles" in st:   # simavr executes the awake cycles; asleep, time jumps ahead
            out["awake_MHz_per_bridge_cpu"] = round(st["awake_cycles"] / busy / 1e6, 1)
    return out


def median_run(elf, period_ms: int, **kw) -> dict:
    """timed_run of the 3 s two-arm run, REPEATS times: the median row, with every figure."""
    rows = [timed_run(elf, case="both", payload=0.3, settle=1.0,
                      params={"CTRL_PERIOD_MS": period_ms}, **kw) for _ in range(REPEATS)]
    rows.sort(key=lambda r: r["x_real_time"])
    med = dict(rows[len(rows) // 2])
    med["x_real_time_all"] = [r["x_real_time"] for r in rows]
    return med


class competing_process:
    """One other CPU-bound process on the machine for the duration (a Python busy loop)."""

    def __enter__(self):
        self.p = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        time.sleep(0.2)
        return self

    def __exit__(self, *exc):
        self.p.kill()
        self.p.wait()


# The 3 s two-arm run on: the firmware a user flashes at its own rate (the goal's row), the same
# firmware at the study's rate, and the study's law and rate. Each timed REPEATS times (median).
SPEED_RUNS = (("product", "psa1g40q", 5, "the default firmware (LAW=psa1g40q) at its 200 Hz"),
              ("product_study_rate", "psa1g40q", 50, "the default firmware at the study's 20 Hz"),
              ("study", "psa1", 50, "the study's law (psa1) and rate (20 Hz)"))
REPEATS = 3

# What the simulator's own parts are expected to cost: (figure, where in the speed section,
# unit, bound). Written as figures beside the load average, not asserted: wall time follows
# whatever else the machine runs, and CPU time per step less so but still the machine's.
SPEED_EXPECTED = (
    ("plant, one 1 ms RK4 step, two arms, grasp", ("plant_step_cpu_us", "two arms, grasp"),
     "us CPU", "<", 100),
    ("lockstep tick (idle test firmware), driver CPU", ("lockstep_tick_test_firmware",
                                                        "driver_cpu_us"), "us", "<", 100),
    ("3 s two-arm closed loop with a firmware that sleeps",
     ("two_arm_3s_test_firmware", "x_real_time"), "x real time", ">", 2),
)


def expectations(sp: dict) -> list:
    """SPEED_EXPECTED against the speed section's figures: value, bound, met."""
    rows = []
    for what, (section, key), unit, op, bound in SPEED_EXPECTED:
        v = sp[section][key]
        rows.append({"figure": what, "value": v, "unit": unit, "expected": f"{op} {bound}",
                     "met": v < bound if op == "<" else v > bound})
    return rows


def speed(elf) -> dict:
    from . import profile
    fw = test_firmware()
    res = {"load_average_before": [round(x, 2) for x in os.getloadavg()], "cpus": os.cpu_count(),
           "plant_step_cpu_us": plant_costs(),
           "lockstep_tick_test_firmware": lockstep_tick(fw),
           "bridge_real_firmware": bridge_speed(elf)}
    w0 = time.perf_counter()
    ex.run_line(elf, case="both", payload=0.3, settle=0.0, keep=False)   # warm-up: model, IK, dialect
    res["first_run_wall_s"] = round(time.perf_counter() - w0, 2)
    res["runs"] = {}
    for key, law, period, what in SPEED_RUNS:
        e, info = build_firmware(law)
        if not info["built"]:
            res["runs"][key] = {"what": what, "error": info.get("error")}
            continue
        med = median_run(e, period)
        with competing_process():
            loaded = median_run(e, period)
        # the plant in the Python process, tick by tick (an on_reply hook asks for every tick)
        per_tick = median_run(e, period, on_reply=lambda s, r: None)
        med.update(what=what, law=law, period_ms=period, elf=str(e),
                   x_real_time_loaded=loaded["x_real_time"],
                   x_real_time_loaded_all=loaded["x_real_time_all"],
                   loaded_over_idle=round(loaded["x_real_time"] / med["x_real_time"], 2),
                   of_bridge_ceiling_pct=round(100 * med["x_real_time"]
                                               / med["x_real_time_if_bridge_alone_on_a_core"], 1),
                   x_real_time_per_tick=per_tick["x_real_time"],
                   python_cpu_us_per_tick_per_tick=per_tick["python_cpu_us_per_tick"])
        res["runs"][key] = med
    # where the product firmware's awake cycles go (the bridge's --profile; slower, not timed)
    product = res["runs"]["product"]
    if "error" not in product:
        p = profile.run(Path(product["elf"]), product["period_ms"])
        res["profile_product"] = {k: v for k, v in p.items() if k != "functions"}
        res["profile_product"]["top"] = p["functions"][:12]
    # the simulator's own ceiling: the same plant and lockstep with a firmware that sleeps
    from scout_model.payload import Payload
    from scout_hil.sim import HilSim
    c0, p0, w0 = children_cpu(), time.process_time(), time.perf_counter()
    with HilSim(fw, ex.robot_of(), q0=ex.start_pose(), payload=Payload.held_object(0.3),
                record=False) as sim:
        sim.run(3.0)
    w = time.perf_counter() - w0
    res["two_arm_3s_test_firmware"] = {"simulated_s": 3.0, "wall_s": round(w, 3),
                                       "x_real_time": round(3.0 / w, 2),
                                       "python_cpu_us_per_tick": round((time.process_time() - p0) / 3000 * 1e6, 1),
                                       "bridge_cpu_us_per_tick": round((children_cpu() - c0) / 3000 * 1e6, 1)}
    res["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    res["expected"] = expectations(res)
    return res


def compare(elf, other, rounds: int = 2) -> dict:
    """Idle bridge cost and the 3 s two-arm run for another firmware build (e.g. one before a
    change) and this one, alternately, so that both see the same machine load."""
    out = {"load_average_before": [round(x, 2) for x in os.getloadavg()], "rounds": []}
    for _ in range(rounds):
        for name, e in (("other", Path(other)), ("this", Path(elf))):
            ex.run_line(e, case="both", payload=0.3, settle=0.0, keep=False)      # warm-up
            out["rounds"].append({"firmware": name, "elf": str(e), "idle": bridge_speed(e),
                                  "run": timed_run(e, case="both", payload=0.3, settle=1.0)})
    out["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    return out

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
    global BUILD_ROOT, NO_BUILD
    ap = argparse.ArgumentParser(prog="python -m scout_bench.hil", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help="comma-separated sections (also: compare, with --compare-elf)")
    ap.add_argument("--compare-elf", help="section compare: another firmware ELF to time against")
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--tol", type=float, default=0.005, help="capacity bisection tolerance, kg")
    ap.add_argument("--fw-root", default=str(BUILD_ROOT),
                    help="firmware builds go to FW_ROOT/fw-LAW (default build/hil)")
    ap.add_argument("--no-build", action="store_true",
                    help="use the ELFs already in FW_ROOT/fw-LAW (do not run make)")
    a = ap.parse_args(argv)
    BUILD_ROOT, NO_BUILD = Path(a.fw_root), a.no_build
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
