"""What the calibration writes and prints: poses.csv, slews.csv, calibration.toml, the tables."""
from __future__ import annotations

import time
from pathlib import Path

from ..link.contract import CHANNELS
from .fit import SLEW_STRETCH

def write_slews(path: Path, slews: list) -> None:
    if not any(rows for _, rows in slews):
        path.write_text("")
        return
    cols = ["slew", "joint"] + [k for k in slews[0][1][0] if k != "phase"] if slews[0][1] else \
        ["slew", "joint"]
    lines = [",".join(cols)]
    for i, (j, rows) in enumerate(slews):
        for r in rows:
            vals = [i, j + 1] + [r.get(k) for k in cols[2:]]
            lines.append(",".join(f"{v:.7g}" if isinstance(v, float) else str(v) for v in vals))
    path.write_text("\n".join(lines) + "\n")



def write_samples(path: Path, samples) -> None:
    cols = (["pose"] + [f"cmd_{c}" for c in CHANNELS] + [f"q_servo_{c}" for c in CHANNELS]
            + [f"V_{c}" for c in CHANNELS] + [f"q_meas_{c}" for c in CHANNELS]
            + [f"pulse_us_{c}" for c in CHANNELS] + ["samples"])
    lines = [",".join(cols)]
    for i, s in enumerate(samples):
        vals = [i] + list(s["pose"]) + list(s["q_servo"]) + list(s["V"]) + list(s["q_meas"]) \
            + list(s["pulse_us"]) + [s["n"]]
        lines.append(",".join(f"{v:.7g}" if isinstance(v, float) else str(v) for v in vals))
    path.write_text("\n".join(lines) + "\n")


def write_toml(path: Path, res: dict, prm: dict, robot, args, n_poses: int, written: dict) -> None:
    L = [f"# scout-host calibrate, {time.strftime('%Y-%m-%d %H:%M:%S')}, robot {robot.name}, "
         f"{n_poses} poses, load {args.load:g} kg, on "
         f"{'the simulator' if not args.port else args.port}",
         "# Reference: each servo's pulse -> angle map (PULSE_MIN/MAX, ANG_MIN/MAX).",
         "# Apply again with: scout-host calibrate --apply THIS_FILE --port DEV", ""]
    for ch, r in res.items():
        L.append(f"[{ch}]")
        L.append(f"pot_gain = {r['pot_gain']:.7g}        # V/rad (was {prm[f'{ch}_POT_GAIN']:.7g})")
        L.append(f"pot_offset = {r['pot_offset']:.7g}      # V at 0 rad "
                 f"(was {prm[f'{ch}_POT_OFFS']:.7g})")
        if r.get("deadband_rad") is not None:
            L.append(f"deadband_half_rad = {r['deadband_rad']:.5g}")
        if "k_servo" in r and r["k_servo"] is not None:
            L.append(f"k_servo = {r['k_servo']:.7g}         # N m/rad (was {prm[f'{ch}_K_SERVO']:.7g})")
        else:
            L.append("k_servo_observable = false  # no gravity torque on this joint at any pose "
                     "(vertical axis): K_SERVO unchanged")
        L.append(f"poses = {r['poses']}")
        L.append(f"residual_mV = {r['residual_mV']:.3g}")
        if r.get("damping_observable"):
            L.append(f"damping = {r['damping']:.4g}          # N m s/rad at full drive: motor "
                     f"back-EMF + gear viscous (description: {r['damping_model']:.4g})")
            L.append(f"stall_minus_coulomb = {r['stall_eff']:.4g}   # N m")
            L.append(f"no_load_speed = {r['no_load_speed_eff']:.4g}       # rad/s, S / damping")
            L.append(f"slew_stretches = {r['slew_samples']}   # of {SLEW_STRETCH} telemetry intervals, "
                     "each direction")
            L.append(f"slew_residual_Nm = {r['slew_residual_Nm']:.3g}")
        elif "damping_observable" in r:
            L.append(f"damping_observable = false  # {r.get('damping_note', '')}")
        if "damping_observable" in r:
            L.append("# not observable: the damping inside the clip (drive style coast or brake), "
                     "a 10-25 ms lag below the telemetry's timing")
        L.append("")
    L.append("[params]")
    for ch, r in res.items():
        L.append(f"{ch}_POT_GAIN = {r['pot_gain']:.9g}")
        L.append(f"{ch}_POT_OFFS = {r['pot_offset']:.9g}")
        if r.get("k_servo") is not None:
            L.append(f"{ch}_K_SERVO = {r['k_servo']:.9g}")
    L.append("")
    L.append(f"# written to the firmware: {'yes' if written else 'no'}")
    path.write_text("\n".join(L) + "\n")


def print_damping(res: dict) -> None:
    if not any("damping_observable" in r for r in res.values()):
        return
    print(f"{'ch':3s} {'damping N m s/rad':>18s} {'(description)':>13s} {'S N m':>7s} "
          f"{'w_nl rad/s':>10s} {'stretches':>9s}")
    for ch, r in res.items():
        if r.get("damping_observable"):
            print(f"{ch:3s} {r['damping']:18.4f} {r['damping_model']:13.4f} {r['stall_eff']:7.3f} "
                  f"{r['no_load_speed_eff']:10.2f} {'/'.join(str(x) for x in r['slew_samples']):>9s}")
        else:
            print(f"{ch:3s} {'n/a':>18s} {r['damping_model']:13.4f}  {r.get('damping_note', '')}")
    print("not observable: the damping inside the clip (the amplifier's drive style) and the split "
          "between the motor's back-EMF and the gears' viscous friction")


def print_table(res: dict, prm: dict) -> None:
    print(f"{'ch':3s} {'pot gain V/rad':>15s} {'pot offset V':>13s} {'k_servo N m/rad':>16s} "
          f"{'poses':>5s} {'resid mV':>8s}")
    for ch, r in res.items():
        k = r.get("k_servo")
        ks = f"{k:9.3f}" if k is not None else "      n/a"
        print(f"{ch:3s} {r['pot_gain']:8.4f} ({prm[f'{ch}_POT_GAIN']:.4f}) "
              f"{r['pot_offset']:6.4f} ({prm[f'{ch}_POT_OFFS']:.3f}) {ks} "
              f"({prm[f'{ch}_K_SERVO']:6.2f}) {r['poses']:5d} {r['residual_mV']:8.2f}")
