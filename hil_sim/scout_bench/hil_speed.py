"""The speed section of `python -m scout_bench.hil`: the plant's step, the lockstep tick, the
bridge alone, the 3 s two-arm run (idle, beside a competing process, and with the plant stepped
tick by tick in Python), where the firmware's awake cycles go, the simulator's own ceiling."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import experiment as ex
from .builds import build_firmware, children_cpu, test_firmware
from scout_hil.bridge import Bridge, parse_stats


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
