"""The firmware's control update in the closed loop at a given rate: line_traj with both arms
holding the 0.3 kg object (experiment.run_line), the real firmware on simavr, telemetry on.

Measured on the simulated MCU, not counted from operations:
  update cycles  marker PA0 (hal_marker_update) around app_control_update: potentiometers,
                 velocity estimate, trajectory interpolation and hand-off, the law for both arms,
                 u_add + feed-forward, the torque -> speed map and angle -> pulse mapping, servo
                 commands; interrupts taken meanwhile (ADC, servo timers, UART, 1 kHz tick)
                 included. Telemetry is sent after the marker falls.
  law cycles     marker PA1 (hal_marker_law) around both arms' scout_law_control_q.
  overruns       the firmware's own counter (SCOUT_STATUS.overruns, FL_OVERRUN in telemetry),
                 zeroed by SCOUT_COMMAND RESET_STATS right after START, so it counts the run:
                 an update that starts 1 ms or more after its due time is one overrun.
Only updates from START to the end of the run (motion + settle) are counted.
"""
from __future__ import annotations

import statistics

import numpy as np

from scout_host.link import dialect

from . import experiment as ex

F_CPU = 16_000_000


def _rms_true_mm(res) -> float | None:
    """RMS of the plant's true end-effector error over the motion (the same ticks and window
    as peak_err_true: trajectory time 0 .. its duration)."""
    t, err, t0 = res.rec.get("t"), res.rec.get("ee_err"), res.events.get("traj_t0")
    if t is None or err is None or t0 is None:
        return None
    sel = (t >= t0) & (t <= t0 + ex.DURATION)
    return round(1e3 * float(np.sqrt(np.mean(err[sel] ** 2))), 3) if sel.any() else None


def run(elf, period_ms: int = 5, settle: float = 1.0, payload: float = 0.3, **kw) -> dict:
    """One line_traj run (case "both") at CTRL_PERIOD_MS = period_ms."""
    rise: dict[int, int] = {}
    pulses: dict[int, list[tuple[int, int]]] = {0: [], 1: []}

    def on_reply(sim, r):
        for cyc, idx, level in r.markers:
            if level:
                rise[idx] = cyc
            elif idx in rise:
                start = rise.pop(idx)
                pulses.setdefault(idx, []).append((start, cyc - start))

    reset = {}

    def after_start(link, now):
        if not reset:
            reset["ack"] = link.command(link.mavlink.SCOUT_CMD_RESET_STATS).result
            reset["at"] = link.now()

    res = ex.run_line(elf, case="both", payload=payload, settle=settle, on_reply=on_reply,
                      after_start=after_start, params={"CTRL_PERIOD_MS": period_ms}, **kw)
    t0 = res.events["start"] * F_CPU
    upd = [d for s, d in pulses[0] if s >= t0]
    law = [d for s, d in pulses[1] if s >= t0]
    tel = res.tel
    after = tel["t"] > reset["at"] if reset else np.zeros(len(tel["t"]), bool)
    reset_ms = float(tel["time_boot_ms"][after][0]) if after.any() else float("inf")
    log, m = res.log, dialect.load()
    last = log.statuses[-1] if log.statuses else None
    return {
        "period_ms": period_ms, "updates": len(upd),
        "expected_updates": int((res.events["end"] - res.events["start"]) * 1000 / period_ms),
        "update_cycles_median": int(statistics.median(upd)) if upd else None,
        "update_cycles_max": int(max(upd)) if upd else None,
        "update_ms_max": round(max(upd) / F_CPU * 1e3, 3) if upd else None,
        "law_cycles_median": int(statistics.median(law)) if law else None,
        "law_cycles_max": int(max(law)) if law else None,
        # the firmware's own worst update (SCOUT_STATUS.cycles_max, Timer1 around the same code
        # as PA0) since the RESET_STATS above, from the last status
        "firmware_cycles_max": int(last.cycles_max) if last is not None else None,
        "reset_stats_result": reset.get("ack"),
        # the last SCOUT_STATUS, sent after the reset (else None: no figure)
        "overruns": int(last.overruns) if last is not None and last.time_boot_ms >= reset_ms else None,
        "status_time_after_start_s": round((last.time_boot_ms - reset_ms) / 1e3, 3) if last else None,
        "overrun_flag_seen": bool(np.any((tel["flags"][after].astype(int) & m.SCOUT_FLAG_OVERRUN) != 0)),
        "telemetry_messages": int(after.sum()),
        "done": res.done,
        # a law too slow for the period starves the link (received bytes are taken only with
        # slack before an update): heartbeats go unread, the firmware declares the link lost
        # and holds, and a RESET_STATS read that late zeroes the overruns before it
        "final_state": state_name(m, log.state),
        "statustext": sorted({text for _, text in log.statustext}),
        "peak_err_true_mm": round(1e3 * res.peak_err_true, 2),
        "rms_err_true_mm": _rms_true_mm(res),
        "peak_err_meas_mm": round(1e3 * res.peak_err_meas, 2),
        "final_err_mm": round(1e3 * res.final_err, 2),
        "ok": res.ok,
        "states_running": int(np.isin(tel["state"], (m.SCOUT_STATE_RUNNING,
                                                      m.SCOUT_STATE_DONE)).sum()),
    }


def state_name(m, state):
    """SCOUT_STATE in words ("RUNNING"), or the number when the dialect has no name for it."""
    e = m.enums["SCOUT_STATE"].get(state)
    return e.name.replace("SCOUT_STATE_", "") if e else state
