"""What a run measured: peak and RMS error per arm, torques, speed commands, overruns, link
figures (summary.json), and the summary's text."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .link.contract import CHANNELS


def metrics(out: Path, plan, main_info, rec) -> dict:
    """Peak and RMS error per arm, final error, torques, speeds, overruns, telemetry counts."""
    from .record import load_csv
    d = load_csv(out / "telemetry.csv")
    res = {"telemetry_rows": int(len(d.get("phase", [])))}
    if not d:
        return res
    main = d["phase"] == "main"
    res["telemetry_rows_main"] = int(main.sum())
    if not main.any():
        return res
    t = d["traj_time_ms"][main] * 1e-3
    peak, rms, final, t_peak = {}, {}, {}, {}
    for a, on in zip(plan.arm_names, plan.active):
        if not on:
            continue
        e = d[f"err_{a}_mm"][main]
        ok = np.isfinite(e)
        if not ok.any():
            peak[a] = rms[a] = final[a] = None
            continue
        peak[a] = float(np.max(e[ok]))
        t_peak[a] = float(t[ok][np.argmax(e[ok])])
        moving = ok & (t <= plan.duration)
        rms[a] = float(np.sqrt(np.mean(e[moving] ** 2))) if moving.any() else None
        final[a] = float(e[ok][-1])
    chans = [c for c in CHANNELS if plan.active[CHANNELS.index(c) // plan.robot.n]]
    u = {c: float(np.max(np.abs(d[f"u_{c}"][main]))) for c in chans}
    sp = {c: d[f"speed_{c}"][main] for c in chans}
    res.update({"peak_error_mm": peak, "rms_error_mm": rms, "final_error_mm": final,
                "peak_error_time_s": t_peak, "peak_torque_nm": u,
                "peak_torque_max_nm": max(u.values()) if u else None,
                "speed_255_fraction": {c: float(np.mean(v >= 255)) for c, v in sp.items()},
                "speed_median": {c: float(np.median(v)) for c, v in sp.items()},
                "cycles_max_update": int(np.max(d["cycles"][main]))})
    if main_info:
        s0, s1 = main_info.get("status_start"), main_info.get("status_end")
        if s0 is not None and s1 is not None:
            res["overruns"] = int(s1.overruns - s0.overruns)
            res["cycles_max"] = int(s1.cycles_max)
            res["firmware_rx_bad"] = int(s1.rx_bad)
            res["firmware_tx_dropped"] = int(s1.tx_dropped)
        up = main_info["upload"]
        res["upload"] = {"seconds": round(up.seconds, 4), "retries": up.retries,
                         "requests": up.requests, "crc": f"{up.crc:#06x}", "traj_id": up.traj_id}
    if plan.internal is not None:
        res["internal_force_peak_n"] = float(np.max(np.linalg.norm(plan.internal, axis=1)))
    return res


def json_safe(x):
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def summary_text(s: dict) -> str:
    L = [f"summary: {s['trajectory']} ({s['points']} waypoints, {s['duration_s']:g} s), arms "
         f"{s['arms']}, load {s['load_kg']:g} kg, on {s['target']}"]
    L.append(f"  outcome: {s['outcome'].upper()} - {s['message']}")
    for a, v in (s.get("peak_error_mm") or {}).items():
        if v is None:
            continue
        L.append(f"  {a:5s} arm: peak error {v:6.1f} mm at t = {s['peak_error_time_s'][a]:.2f} s, "
                 f"RMS {s['rms_error_mm'][a]:5.1f} mm, final {s['final_error_mm'][a]:5.1f} mm")
    if s.get("study"):
        L.append(f"  reference: {s['study']}")
    if s.get("peak_torque_nm"):
        L.append("  peak torque command: " + ", ".join(f"{c} {v:.2f}" for c, v in
                                                      s["peak_torque_nm"].items()) + " N m")
        L.append("  speed command at 255: " + ", ".join(f"{c} {100 * v:.0f}%" for c, v in
                                                       s["speed_255_fraction"].items()))
    if "overruns" in s:
        L.append(f"  control: {s.get('overruns')} overruns, max update {s.get('cycles_max')} cycles "
                 f"({s.get('cycles_max', 0) / 16e3:.2f} ms at 16 MHz)")
    if "internal_force_peak_n" in s:
        L.append(f"  load sharing {s['share']}: peak internal (squeeze) force "
                 f"{s['internal_force_peak_n']:.2f} N")
    if s.get("stream"):
        st = s["stream"]
        L.append(f"  stream: {st['points_taken']} of {st['points']} points taken, "
                 f"{st['underruns']} underruns, queue depth min {st['depth_min']} / median "
                 f"{st['depth_median']} of 64 while streaming, {st['resends']} resends, "
                 f"{100 * st['link_share']:.1f} % of the link (stream.csv)")
    if s.get("link"):
        k = s["link"]
        up = s.get("upload", {})
        L.append(f"  link: {k['rx_frames']} frames in, {k['invalid_frames']} invalid, "
                 f"{k['lost_frames']} lost, {k['retries']} retries, RTT median "
                 f"{k['rtt_ms_median']} ms / max {k['rtt_ms_max']} ms"
                 + (f"; upload {1e3 * up['seconds']:.0f} ms" if up else ""))
    return "\n".join(L)
