"""The tables of `python -m scout_bench.hil`: build/bench/hil.md from the measured figures
(hil.json), and the notes that explain them."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import experiment as ex

# The servo model (the description's drive, coast for Scout) and the P+D loop it replaced, whose
# rows stay beside it; "brake" is the other drive style, reported as a sensitivity row.
DRIVE, OLD_DRIVE, OTHER_DRIVE = "coast", "pd", "brake"
DRIVE_LABEL = {"coast": "motor, coast", "brake": "motor, brake", "pd": "old P+D loop"}


def write(res: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "hil.json").write_text(json.dumps(res, indent=2, default=_jsonable) + "\n")
    (out / "hil.md").write_text(markdown(res))


def _jsonable(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, bytes):
        return o.hex()
    return str(o)


def _mm(x):
    return "-" if x is None else f"{1e3 * x:.1f}"


SERVO_MODELS = (
    "Servo models (hil_sim/scout_hil/servo.py): 'motor, coast' (the default) and 'motor, brake' "
    "drive the servo's DC motor with a voltage that follows the pulse error beyond the deadband, "
    "clipped at the supply (full supply at 40 us of error), so the motor's back-EMF damps at every "
    "speed the bridge conducts: stall / w_nl = 0.094 N m s/rad (joint 1) and 0.32 (joints 2, 3) with "
    "the study's numbers. 'coast' opens the bridge in the PWM off-time (Scout's analog servos): the "
    "damping is the duty times stall / w_nl, none inside the deadband. 'brake' shorts the motor in "
    "the off-time: stall / w_nl at any duty. 'old P+D loop' is the model these replaced: torque "
    "k (e - band) - 0.02 qd clipped to the motor line, the back-EMF acting only on the clip.")


def holding_duty(payload: float = 0.09) -> list:
    """Per joint of the left arm at line_traj's start with `payload` at the end effector: the
    amplifier's duty that holds gravity (|g| / stall) and the coast drive's damping there."""
    from scout_hil.servo import ServoParams
    r = ex.robot_of()
    g = r.with_payload(payload).g(ex.start_pose(r)[0])
    out = []
    for j, joint in enumerate(r.joints):
        p = ServoParams.from_joint(joint)
        u = abs(g[j]) / p.stall_torque
        out.append((j + 1, u, u * p.motor_damping, p.motor_damping))
    return out


def servo_note(res: dict) -> list:
    """The study's experiment case (study numbers, speed mapping) for each servo model, and why
    the figures move."""
    rows = {(s.get("drive"), s["case"]): s for s in res.get("table", [])
            if s["servo_set"] == "study" and s["act_mode"] == "speed"}
    out = []
    for case, study in (("one", "14 mm"), ("both", "< 20 mm")):
        parts = [f"{DRIVE_LABEL[d]} {_mm(rows[(d, case)]['peak_err_true'])} mm "
                 f"({_mm(rows[(d, case)]['peak_err_meas'])} measured)"
                 for d in (DRIVE, OTHER_DRIVE, OLD_DRIVE) if (d, case) in rows]
        if parts:
            what = "one arm, 0.09 kg" if case == "one" else "both arms, 0.3 kg"
            out.append(f"- Study's experiment, {what}: true peak {', '.join(parts)}; the study "
                       f"{study} (its potentiometers: compare 'measured').")
    hd = ", ".join(f"joint {j} {u:.2f} ({c:.3f} of {full:.3f} N m s/rad)"
                   for j, u, c, full in holding_duty())
    out += ["",
            "Why they move: the final errors (the static sag) are the same for every model, since "
            "the loop's static stiffness is unchanged; the peaks add the motion's lag and its "
            "overshoot at each waypoint, which the damping sets. The old loop's 0.02 N m s/rad left "
            "the arm ringing around each waypoint; the motor damps at stall / w_nl wherever the "
            "bridge conducts. Coasting, that damping is the duty's share: holding line_traj's start "
            f"pose with 0.09 kg the duties are {hd}, so joint 3 is damped but joints 1 (vertical "
            "axis, no gravity) and 2 still overshoot near their targets, and the coast rows keep "
            "part of the old error; braking damps every joint at full strength. Where a servo sits on "
            "its motor line (slewing or stalled: the capacities, the datasheet rows) all three "
            "models are the same line, so those figures barely move. What is left to the study's "
            "14 mm (measured) is not identified here: the loop's stiffness (40 us to full drive, "
            "ASSUMED) sets the sag, the drive style the overshoot, and the study does not give "
            "either."]
    return out


def _cap_cells(one: dict, both: dict) -> list:
    a, b = one.get("capacity"), both.get("capacity")
    ratio = (b / a) if a and b else None
    return [str(a) if a is not None else one.get("note", "-"),
            str(b) if b is not None else both.get("note", "-"),
            "-" if ratio is None else f"{ratio:.2f}"]


def markdown(res: dict) -> str:
    L = ["# Firmware-in-the-loop simulator (hil_sim): figures", "",
         f"Written by `python -m scout_bench.hil` on {res.get('date', '?')}; firmware "
         f"`{res.get('elf', '?')}` (law psa1 unless stated). Study's experiment setup: line_traj "
         "in 20 waypoints over 3 s, law every 50 ms, ACT_MODE 0 (speed map) unless stated, "
         "waypoints handed off ahead (WP_HANDOFF 0), no feed-forward; 'one' = left arm alone with "
         "a point mass at its end effector; 'both' = both arms holding one object through stiff "
         "spring-dampers (grasp.py). Errors: 'meas' = the firmware's telemetry angles through the "
         "FK, 'true' = the plant's, both against line_traj, peak over 0..3 s; 'final' = true, at "
         "the end of the settle time. Success (capacity): DONE, true peak < 40 mm, final < 20 mm.", ""]
    sp = res.get("speed")
    if sp:
        L += ["## Speed", "",
              f"Load average {sp['load_average_before']} -> {sp['load_average_after']} on "
              f"{sp['cpus']} CPUs (other jobs share the machine: wall figures are noisy).", "",
              "| figure | value |", "|---|---|"]
        for key, r in sp.get("runs", {}).items():
            if "error" in r:
                L += [f"| 3 s two-arm run, {r['what']} | not built: {r['error']} |"]
                continue
            L += [f"| 3 s two-arm run (both arms, 0.3 kg, {r['what']}; whole run = boot + upload "
                  f"+ 3 s + 1 s settle = {r['simulated_s']} s simulated) | **{r['x_real_time']} x real "
                  f"time** (median of {r['x_real_time_all']}; wall {r['wall_s']} s) |",
                  f"| same run, per 1 ms tick: bridge simulating (its own clock) / bridge CPU / Python "
                  f"CPU (plant, lockstep, client); CPU includes the polling for the other side | "
                  f"{r.get('bridge_busy_us_per_tick', '-')} us / {r['bridge_cpu_us_per_tick']} us / "
                  f"{r['python_cpu_us_per_tick']} us |",
                  f"| same run, bound by each side alone on its own core (Python: at least) | bridge "
                  f"{r['x_real_time_if_bridge_alone_on_a_core']} x, "
                  f"Python {r['x_real_time_if_python_alone_on_a_core']} x |"]
            if "x_real_time_loaded" in r:
                L += [f"| same run beside one other CPU-bound process (measured in the same bench "
                      f"run) / its ratio to the idle figure | **{r['x_real_time_loaded']} x** "
                      f"(median of {r['x_real_time_loaded_all']}) / {r['loaded_over_idle']} |",
                      f"| same run idle, against the bridge's own ceiling (the bridge alone on a "
                      f"core, above) | {r['of_bridge_ceiling_pct']} % |",
                      f"| same run with the plant in the Python process, tick by tick (as before "
                      f"the plant ran in the bridge) / its Python CPU per tick | "
                      f"{r['x_real_time_per_tick']} x / {r['python_cpu_us_per_tick_per_tick']} us |"]
            if "firmware_awake_pct" in r:
                L += [f"| same run, firmware awake (not in idle sleep) / awake cycles simulated per "
                      f"second of bridge simulating time | {r['firmware_awake_pct']} % / "
                      f"{r['awake_MHz_per_bridge_cpu']} MHz |",
                      f"| same run, control-update cycles max (status) / overruns | "
                      f"{r['update_cycles_max']} / {r['overruns']} |"]
        t = sp["two_arm_3s_test_firmware"]
        L += [f"| first run of a process (one-time set-up: model, IK, dialect; 3.2 s simulated) | "
              f"{sp.get('first_run_wall_s')} s wall |"]
        L += [f"| 3 s two-arm closed loop with a firmware that sleeps (tests/hil/fw): the simulator's "
              f"own ceiling | {t['x_real_time']} x real time |"]
        lt = sp["lockstep_tick_test_firmware"]
        L += [f"| lockstep tick (1 ms, idle test firmware): wall / driver CPU / bridge CPU | "
              f"{lt['tick_wall_us']} / {lt['driver_cpu_us']} / {lt['bridge_cpu_us']} us |"]
        b = sp["bridge_real_firmware"]
        L += [f"| bridge alone, real firmware idle (no host): effective clock | "
              f"{b['effective_MHz_bridge_cpu']} MHz of bridge CPU ({b['bridge_cpu_us_per_tick']} us per 1 ms tick) |"]
        for k, v in sp["plant_step_cpu_us"].items():
            L += [f"| plant, one 1 ms RK4 step, {k} | {v} us CPU |"]
        L += [""]
        if "expected" in sp:
            L += ["Expected of the simulator itself (figures, not test assertions: they follow the "
                  "load average above):", "", "| figure | value | expected | met |",
                  "|---|---|---|---|"]
            L += [f"| {e['figure']} | {e['value']} {e['unit']} | {e['expected']} | "
                  f"{'yes' if e['met'] else '**no**'} |" for e in sp["expected"]]
            L += [""]
        r = sp.get("runs", {}).get("product", {})
        if "firmware_awake_pct" in r:
            L += ["What bounds the speed: the bridge (simavr) executes every cycle the firmware "
                  "is awake (asleep, simulated time jumps to the next event) and, between the "
                  "ticks, steps the plant itself: the Python process's own compiled plant library "
                  "(plant_rhs.c, plant_tick.c), loaded by the bridge, the same bits as stepped in "
                  "Python (tests/hil/test_hil_run.py). The Python side exchanges one RUN per "
                  "firmware frame the host must see (stream mode) instead of one message per 1 ms "
                  "tick, so the bridge alone sets the pace and a competing process takes the other "
                  "core, not this one's. In the product run the firmware is awake "
                  f"{r['firmware_awake_pct']} % = {16 * r['firmware_awake_pct'] / 100:.1f} M cycles "
                  f"per simulated second, which simavr 1.6 executes at ~{r['awake_MHz_per_bridge_cpu']} "
                  f"MHz here: the bridge alone would reach "
                  f"{r['x_real_time_if_bridge_alone_on_a_core']} x (its ceiling). The bridge lets "
                  "simavr run up to 10^6 cycles per call (its default is one instruction: the "
                  "per-call overhead was half the bridge's time; a test checks the replies are "
                  "byte-identical either way).", ""]
        pp = sp.get("profile_product")
        if pp:
            L += [f"Where the product firmware's awake cycles go (`python -m scout_bench.profile`, "
                  f"the same run; {pp['awake_cycles_per_sim_s'] / 1e6:.2f} M cycles per simulated "
                  "second):", "", "| function | cycles / sim s | share | calls / sim s |",
                  "|---|---|---|---|"]
            for e in pp["top"]:
                name = e["function"] + (f" ({e['interrupt']} interrupt)" if "interrupt" in e else "")
                L += [f"| {name} | {e['cycles_per_sim_s']} | {e['pct_awake']} % | "
                      f"{e['calls'] / pp['simulated_s']:.0f} |"]
            L += [""]
    cp = res.get("compare")
    if cp:
        L += ["## Speed against another build (`--only compare --compare-elf ELF`)", "",
              f"Load average {cp['load_average_before']} -> {cp['load_average_after']}; the two "
              "builds alternate.", "",
              "| firmware | idle: bridge CPU per 1 ms tick | two-arm run: x real time | bridge / "
              "Python CPU per tick | firmware awake |", "|---|---|---|---|---|"]
        for r in cp["rounds"]:
            u = r["run"]
            L += [f"| {r['firmware']} ({r['elf']}) | {r['idle']['bridge_cpu_us_per_tick']} us | "
                  f"{u['x_real_time']} | {u['bridge_cpu_us_per_tick']} / "
                  f"{u['python_cpu_us_per_tick']} us | {u.get('firmware_awake_pct', '-')} % |"]
        L += [""]
    laws = res.get("laws")
    if laws:
        L += ["## Control-update cost per law (firmware's own report, closed loop, both arms 0.3 kg)",
              "", "| law | flash B | RAM B | update cycles median / max (telemetry) | status cycles_max "
              "| law cycles (PA1 marker) max | ms max | load at 50 ms | overruns | peak err true / meas mm "
              "| same, old P+D loop | final mm | x real time |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in laws:
            if not r.get("built"):
                L += [f"| {r['law']} | not built: {r.get('error')} |"]
                continue
            L += [f"| {r['law']} | {r.get('flash_bytes')} | {r.get('ram_bytes')} | "
                  f"{r['update_cycles_median']} / {r['update_cycles_max']} | {r['status_cycles_max']} | "
                  f"{r['law_cycles_marker_max']} | {r['update_ms_max']} | {r['cpu_load_at_50ms']} | "
                  f"{r['overruns']} | {r['peak_err_true_mm']} / {r['peak_err_meas_mm']} | "
                  f"{r.get('peak_err_true_mm_pd', '-')} / {r.get('peak_err_meas_mm_pd', '-')} | "
                  f"{r['final_err_mm']} | {r['x_real_time']} |"]
        L += [""]
    tb = res.get("table")
    if tb:
        L += ["## Peak end-effector errors (study: one arm 0.09 kg 14 mm, both arms 0.3 kg < 20 mm)", "",
              SERVO_MODELS, "", *servo_note(res), "",
              "| servo numbers | mapping | case | kg | servo model | peak meas mm | peak true mm | "
              "study mm | final mm | servo on motor line % | stalled at end | success |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        order = {DRIVE: 0, OLD_DRIVE: 1, OTHER_DRIVE: 2}
        for s in sorted(tb, key=lambda s: (s["servo_set"] != "study", s["act_mode"] != "speed",
                                           s["case"] != "one", order.get(s.get("drive"), 3))):
            L += [f"| {s['servo_set']} | {s['act_mode']} | {s['case']} | {s['payload']} | "
                  f"{DRIVE_LABEL.get(s.get('drive'), '?')} | "
                  f"{_mm(s['peak_err_meas'])} | {_mm(s['peak_err_true'])} | {_mm(s['study_peak'])} | "
                  f"{_mm(s['final_err'])} | {'-' if s['sat_fraction'] is None else round(100 * s['sat_fraction'])} | "
                  f"{','.join(s['stalled']) or '-'} | {s['ok']} |"]
        L += [""]
    cap = res.get("capacity")
    if cap:
        L += ["## Load-carrying capacity (bisection over payload)", "",
              "| servo numbers, mapping | one arm kg | both arms kg | both / one | one arm kg, "
              "old P+D loop | both arms kg, old | both / one, old |", "|---|---|---|---|---|---|---|"]
        by = {}
        for c in cap:
            by.setdefault((c.get("servo_set"), c.get("act_mode")), {})[(c.get("drive"), c["case"])] = c
        for (ss, am), d in by.items():
            cells = []
            for drv in (DRIVE, OLD_DRIVE):
                one, both = d.get((drv, "one"), {}), d.get((drv, "both"), {})
                cells += _cap_cells(one, both)
            L += [f"| {ss}, {am} | " + " | ".join(cells) + " |"]
        L += ["", f"Bisection tolerance {cap[0].get('tol')} kg; every trial is a full firmware run "
              "(hil.json lists them with their errors).", ""]
    sens = res.get("sensitivity")
    if sens:
        L += ["## Capacity sensitivity to the servo loop's stiffness and damping (study numbers, "
              "speed mapping)", "",
              "Motor drives: 'motor damping x s' scales stall / w_nl at the same stall torque (the "
              "no-load speed / s); the old P+D loop: its damping 0.02 N m s/rad x s.", "",
              "| configuration | one arm kg | both arms kg | both / one | more than doubles |",
              "|---|---|---|---|---|"]
        by = {}
        for c in sens:
            by.setdefault(c["label"], {})[c["case"]] = c
        for label, d in by.items():
            cells = _cap_cells(d.get("one", {}), d.get("both", {}))
            ratio = cells[2]
            L += [f"| {label} | " + " | ".join(cells) + " | "
                  f"{'-' if ratio == '-' else ('yes' if float(ratio) > 2 else 'no')} |"]
        L += ["", f"Bisection tolerance {sens[0].get('tol')} kg.", ""]
    fx = res.get("flexible")
    if fx:
        L += ["## Flexible-joint plant (scout3_flex: rotor 0.05 kg m^2, spring 100 N m/rad)", "",
              "| case | kg | servo model | peak meas mm | peak true mm | final mm | success |",
              "|---|---|---|---|---|---|---|"]
        for s in sorted(fx, key=lambda s: (s["case"] != "one", s.get("drive") != DRIVE)):
            L += [f"| {s['case']} | {s['payload']} | {DRIVE_LABEL.get(s.get('drive'), '?')} | "
                  f"{_mm(s['peak_err_meas'])} | {_mm(s['peak_err_true'])} "
                  f"| {_mm(s['final_err'])} | {s['ok']} |"]
        L += [""]
    for key in ("reset", "reset_pd"):
        rs = res.get(key)
        if not rs:
            continue
        L += [f"## Watchdog reset 1.5 s into the two-arm motion ({DRIVE_LABEL.get(rs.get('drive'), '?')})",
              "", "| instant | pulse change after (us, max) | longest rise-to-rise gap (L1) | servos "
              "without a pulse beyond the 30 ms attach window | end-effector z change in 150 ms (mm) |",
              "|---|---|---|---|---|"]
        for k in ("between_pulses", "during_pulses"):
            v = rs[k]
            L += [f"| {k.replace('_', ' ')} ({v['reset_s']} s) | {v['pulse_change_us_max']} | "
                  f"{v.get('longest_pulse_gap_ms')} ms | {v['servos_limp_ms']} ms | "
                  f"{v['ee_z_change_150ms_mm']} |"]
        L += ["", f"A reset during the pulses cuts them (runt pulse: the hardware floats every pin): "
              f"joint difference to the clean reset within 100 ms {rs['runt_effect_rad_100ms']} rad.", ""]
    dm = res.get("demo")
    if dm:
        L += ["## The demo's run (`make demo`: default firmware at 200 Hz, both arms, no load, "
              "through the pty on the wall clock)", "",
              "| servo model | peak meas mm (telemetry, 20 Hz) | peak true mm (plant, 1 ms) | final mm "
              "| overruns |", "|---|---|---|---|---|"]
        for s in dm:
            L += [f"| {DRIVE_LABEL.get(s['drive'], '?')} | {_mm(s['peak_err_meas'])} | "
                  f"{_mm(s['peak_err_true'])} | {_mm(s['final_err'])} | {s['overruns']} |"]
        L += [""]
    return "\n".join(L) + "\n"


