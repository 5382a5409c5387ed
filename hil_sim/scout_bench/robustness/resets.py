"""Random resets of the simulated MCU during runs: at seeded instants of each run (a share of the
cycles), the RESET pin or a watchdog time-out. Measured from the pulses the bridge captures (every
complete pulse of every servo, cycle-stamped):
- pulse-width continuity: the width of the first pulse after the reset against the last whole
  one before it, per servo (a servo that jumps would see a different width), and the longest
  interval between two pulses (the servo gets no pulse meanwhile; a hobby servo holds ~20 ms);
- a pulse cut short by the reset (a runt, what the servo sees as the reset instant);
- the firmware comes back holding: its first SCOUT_STATUS after the reset is IDLE, ATTACHED,
  WARM_RESUME, with the reset's cause;
- the host detects it (the boot clock went back) and carries on: the run in progress is lost
  (trajectories never survive a reset), so it moves back to a start and uploads again.
"""
from __future__ import annotations

import numpy as np

from scout_host.link import Link, Recorder
from .soak import Soak, line_cycle_items

KINDS = ("pin", "watchdog")
MCUSR_BIT = {"pin": 0x02, "watchdog": 0x08}


class PulseLog:
    """on_reply hook: every complete pulse per servo, (rise cycle, width us, cut by a reset)."""

    def __init__(self, n: int = 6, f_cpu: int = 16_000_000):
        self.pulses = [[] for _ in range(n)]
        self.us = 1e6 / f_cpu

    def __call__(self, sim, r) -> None:
        for i, s in enumerate(r.servos):
            if s.n_new:
                self.pulses[i].append((s.last_rise, s.width_cycles * self.us, bool(s.flags & 4)))

    def around(self, cycle: int, f_cpu: int = 16_000_000) -> dict:
        """Per servo: last whole pulse before `cycle`, first after, the gap, any runt."""
        out = {"jump_us": [], "step_before_us": [], "gap_ms": [], "runt": []}
        for p in self.pulses:
            before = [x for x in p if x[0] < cycle and not x[2]]
            runt = [x for x in p if x[2] and abs(x[0] - cycle) < 0.03 * f_cpu]
            after = [x for x in p if x[0] > cycle]
            if not before or not after:
                out["jump_us"].append(None)
                out["step_before_us"].append(None)
                out["gap_ms"].append(None)
                out["runt"].append(bool(runt))
                continue
            out["jump_us"].append(round(abs(after[0][1] - before[-1][1]), 3))
            out["step_before_us"].append(round(abs(before[-1][1] - before[-2][1]), 3)
                                         if len(before) > 1 else None)
            out["gap_ms"].append(round((after[0][0] - before[-1][0]) * 1e3 / f_cpu, 3))
            out["runt"].append(bool(runt))
        return out

    def normal_step_us(self) -> float:
        """Largest frame-to-frame width change of any servo over the whole run (the ramp)."""
        m = 0.0
        for p in self.pulses:
            w = np.array([x[1] for x in p if not x[2]])
            if len(w) > 1:
                m = max(m, float(np.max(np.abs(np.diff(w)))))
        return round(m, 3)


def after_boot(log, n_status: int, n_tel: int):
    """The boot SCOUT_STATUS and the first telemetry after the boot clock went back (searching
    from the given list positions): what the firmware says right after a reset."""
    def first_after_drop(seq, start, key):
        for j in range(max(1, start), len(seq)):
            if key(seq[j]) < key(seq[j - 1]):
                return seq[j]
        return None
    st = first_after_drop(log.statuses, n_status, lambda m: m.time_boot_ms)
    tel = first_after_drop(log.telemetry, n_tel, lambda t: t.msg.time_boot_ms)
    return st, (tel.msg if tel is not None else None)


def run_resets(n_resets: int = 10, *, seed: int = 3, elf=None) -> dict:
    """Cycles there and back; a reset at a random instant of the run in every other cycle, until
    `n_resets` happened. Returns per-reset measurements and the soak report."""
    import scout_hil
    from scout_bench.experiment import robot_of, start_pose
    rng = np.random.default_rng(seed)
    run = scout_hil.start(elf, uart="stream", q0=start_pose(robot_of()), seed=seed)
    pulses = PulseLog()
    run.sim.on_reply = pulses
    planned = []
    try:
        link = Link(run.stream, nonce=0)
        log = Recorder(link)
        link.connect(5.0)
        m = link.mavlink
        soak = Soak(link, log, run.sim)

        def on_start(s, items):
            if len(planned) < n_resets and s.rep.cycles % 2 == 1:
                at = s.link.now() + float(rng.uniform(0.05, items[-1][0] / 1000.0))
                kind = KINDS[int(rng.integers(0, 2))]
                run.stream.schedule_reset(at, kind)
                planned.append((at, kind, len(log.statuses), len(log.telemetry)))
        soak.on_start = on_start
        there, back = line_cycle_items()
        k = 0
        while len(run.sim.resets) < n_resets or k % 2 == 1:
            soak.cycle(there if k % 2 == 0 else back, 300 + k)
            k += 1
            if k > 4 * n_resets + 4:
                break
        rep = soak.finish()
        f = run.sim.bridge.f_cpu
        per = []
        for (at, kind, n_st, n_tel), (cycle, bkind, mcusr) in zip(planned, run.sim.resets):
            st, tel = after_boot(log, n_st, n_tel)
            p = pulses.around(cycle, f)
            per.append({
                "t_s": round(cycle / f, 6), "kind": kind, "bridge_kind": bkind, "mcusr": mcusr,
                "pulse_jump_us_max": max((x for x in p["jump_us"] if x is not None), default=None),
                "pulse_jump_us": p["jump_us"], "pulse_step_before_us": p["step_before_us"],
                "pulse_gap_ms_max": max((x for x in p["gap_ms"] if x is not None), default=None),
                "runt_pulses": int(sum(p["runt"])),
                "reset_cause": None if st is None else st.reset_cause,
                "first_telemetry": None if tel is None else {
                    "state": tel.state, "flags": tel.flags, "time_boot_ms": tel.time_boot_ms},
                "came_back_holding": bool(tel is not None and tel.state == m.SCOUT_STATE_IDLE
                                          and tel.flags & m.SCOUT_FLAG_ATTACHED
                                          and tel.flags & m.SCOUT_FLAG_WARM_RESUME
                                          and st is not None
                                          and st.reset_cause & MCUSR_BIT[kind]),
            })
    finally:
        run.stop()
    d = rep.as_dict()
    d.update({"resets": per, "normal_pulse_step_us_max": pulses.normal_step_us(),
              "resets_detected_by_host": len(rep.resets_seen_by_host)})
    return d
