"""What each kind of reset costs the arms, on the board as shipped (the stock bootloader first)
and on the direct boot the fast tests use (the firmware's reset vector at 0, no start-up delay).

For power-on (of the MCU; the servos keep their supply), the reset pin, a watchdog time-out, a
brown-out and the port being opened, with one arm holding 0 and 0.09 kg and two arms holding
one 0.3 kg object, all at line_traj's start pose: the firmware boots, holds, and at t = 2.5 s
the reset comes. Measured on the simulated pins and plant:
- the time from the reset until every servo of the held arms pulses again, and the longest time
  a servo went without a pulse;
- the end effectors' drop below where they were at the reset (mm), and where they settle;
- the cause the firmware reports in its first SCOUT_STATUS after the reset, and whether it
  resumed its pulses (SCOUT_FLAG_WARM_RESUME).
The first four kinds run in stream mode (deterministic). The port opening is scout-host's own
link opening the simulated port (auto-reset on, paced to real time, as a user meets it), so its
row includes what the link does about the bootloader.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from scout_model.payload import Payload
from scout_host.flash import flash_simulated_board
from scout_host.link import Link, dialect, reset_cause_text

KINDS = ("power-on", "pin", "watchdog", "brown-out", "port-open")
LOADS = (("one arm, 0 kg", ("left",), Payload()),
         ("one arm, 0.09 kg", ("left",), Payload.point_masses(0.09)),
         ("two arms, 0.3 kg", "both", Payload.held_object(0.3)))
BOARDS = ("direct", "stock")
T_RESET = 2.5              # s: booted (the stock bootloader's wait included) and settled
AFTER = 3.0                # s observed after the reset
WATCH_BEFORE = 0.3         # s of pulses watched before the port opens (port-open rows)
F_CPU = 16_000_000
# what the firmware must report (firmware/src/core/reset.c; the dialect's SCOUT_RESET_CAUSE)
EXPECTED = {
    "direct": {"power-on": (0x01, False), "pin": (0x02, True), "watchdog": (0x08, True),
               "brown-out": (0x04, False), "port-open": (0x02, True)},
    "stock": {"power-on": (0x21, False), "pin": (0x26, False), "watchdog": (0x28, True),
              "brown-out": (0x26, False), "port-open": (0x26, False)},
}


class _Watch:
    """on_reply hook: pulse rise cycles per servo, and the firmware's bytes."""

    def __init__(self):
        self.rises = [[] for _ in range(6)]
        self.falls = [[] for _ in range(6)]
        self.raw = bytearray()

    def __call__(self, sim, r) -> None:
        for i, s in enumerate(r.servos):
            if s.n_new:
                self.rises[i].append(s.last_rise)
                self.falls[i].append(s.last_rise + s.width_cycles)
        self.raw += r.uart_out


def _sim_kw(board, flash, elf, arms, payload):
    from scout_model import load_robot
    from scout_hil.api import line_traj_start
    robot = load_robot("scout3")
    kw = dict(robot=robot, arms=arms, payload=payload, q0=line_traj_start(robot),
              record=True)
    return dict(kw, board="stock", flash=flash) if board == "stock" else dict(kw, elf=elf)


def _measure(sim, watch, reset_cycle, statuses, channels) -> dict:
    from scout_hil.kin import Kinematics
    first, gap = [], []
    for c in channels:
        after = [x for x in watch.rises[c] if x > reset_cycle]
        before = [x for x in watch.falls[c] if x <= reset_cycle]
        first.append((after[0] - reset_cycle) / F_CPU if after else None)
        gap.append((after[0] - before[-1]) / F_CPU if after and before else None)
    rec = sim.record.arrays()
    t, Q = rec["t"], rec["q"]
    n = sim.n
    k = Kinematics(sim.robot, [sim.robot.arms[a].base for a in sim.arm_idx])
    P = np.empty((len(t), len(sim.arm_idx), 3))
    for i, q in enumerate(Q):
        k.q[...] = q.reshape(len(sim.arm_idx), n)
        k.update()
        P[i] = k.p
    t_r = reset_cycle / F_CPU
    i0 = int(np.searchsorted(t, t_r))
    drop = float(np.max(P[i0, :, 2] - P[i0:, :, 2])) * 1e3
    settle = float(np.max(np.linalg.norm(P[-1] - P[i0], axis=1))) * 1e3
    boot = next((b for a, b in zip(statuses, statuses[1:]) if b.time_boot_ms < a.time_boot_ms),
                None)
    ok_first = all(x is not None for x in first)
    return {"first_pulse_ms": round(1e3 * max(first), 1) if ok_first else None,
            "gap_ms_max": round(1e3 * max(g for g in gap if g is not None), 1)
            if any(g is not None for g in gap) else None,
            "drop_mm": round(drop, 2), "settled_offset_mm": round(settle, 2),
            "reset_cause": None if boot is None else boot.reset_cause,
            "warm": None if boot is None else bool(boot.flags & dialect.load().SCOUT_FLAG_WARM_RESUME)}


def _statuses(raw: bytes) -> list:
    m = dialect.load()
    mav = m.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    return [x for x in mav.parse_buffer(bytes(raw)) or [] if x.get_type() == "SCOUT_STATUS"]


def run_injected(board, kind, arms, payload, *, elf=None, flash=None) -> dict:
    """One reset commanded through the bridge at T_RESET (stream mode)."""
    from scout_hil.sim import HilSim
    kw = _sim_kw(board, flash, elf, arms, payload)
    with HilSim(kw.pop("elf", None), uart="stream", **kw) as sim:
        watch = _Watch()
        sim.on_reply = watch
        cycle = int(T_RESET * F_CPU)
        sim.schedule_reset(cycle, kind)
        sim.run(T_RESET + AFTER)
        reset_cycle = sim.resets[0][0]
        return _measure(sim, watch, reset_cycle, _statuses(watch.raw), _channels(sim))


def run_port_open(board, arms, payload, *, elf=None, flash=None) -> dict:
    """scout-host's link opens the port at T_RESET (pty, auto-reset on, real time) and stays
    connected; the reset is the one the open caused."""
    import scout_hil
    kw = _sim_kw(board, flash, elf, arms, payload)
    watch = _Watch()
    run = scout_hil.start(kw.pop("elf", None), uart="pty", pace=1.0, auto_reset=True,
                          boot_s=T_RESET - WATCH_BEFORE, **kw)
    statuses, note = [], None
    try:
        run.sim.on_reply = watch          # the pulses before the reset too, for the gap
        time.sleep(WATCH_BEFORE)          # paced to real time: the simulation runs meanwhile
        link = Link(run.port)
        link.listeners.append(lambda m: statuses.append(m) if m.get_type() == "SCOUT_STATUS"
                              else None)
        try:
            fw = link.connect(10.0)
            note = fw.open_to_boot_s
            t_end = time.monotonic() + AFTER
            while time.monotonic() < t_end:
                link.poll(0.05)
        finally:
            link.close()
    finally:
        run.stop()
    sim = run.sim
    reset_cycle = sim.resets[-1][0]
    # the link heard the firmware only after the reset: its first status is the boot's
    out = _measure(sim, watch, reset_cycle, [_PreBoot()] + statuses, _channels(sim))
    out["host_saw_the_restart"] = note is not None
    return out


class _PreBoot:
    """A status standing for the firmware before the reset (the link was not connected then)."""
    time_boot_ms = 1 << 32
    reset_cause = None
    flags = 0


def _channels(sim) -> list:
    n = sim.n
    return [ai * n + j for ai in sim.arm_idx for j in range(n)]


def run_reset_cost(*, elf=None, hex_path=None, kinds=KINDS, loads=LOADS, boards=BOARDS) -> dict:
    """The whole table (boards x kinds x loads). The stock board is flashed once, for real."""
    from scout_hil.api import DEFAULT_ELF
    elf = Path(elf) if elf else DEFAULT_ELF
    hex_path = Path(hex_path) if hex_path else elf.with_suffix(".hex")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        flashed = None
        if "stock" in boards:                  # what `scout-host flash --sim` does
            flashed = Path(d) / "flashed.flash"
            flash_simulated_board(hex_path, flashed)
        for board in boards:
            for kind in kinds:
                for label, arms, payload in loads:
                    flash = None
                    if board == "stock":          # each run on a fresh copy of the same board
                        flash = Path(d) / "run.flash"
                        shutil.copy(flashed, flash)
                    if kind == "port-open":
                        r = run_port_open(board, arms, payload, elf=elf, flash=flash)
                    else:
                        r = run_injected(board, kind, arms, payload, elf=elf, flash=flash)
                    cause, warm = EXPECTED[board][kind]
                    r.update(board=board, kind=kind, load=label, expected_cause=cause,
                             expected_warm=warm,
                             ok=r["reset_cause"] == cause and r["warm"] == warm
                             and r["first_pulse_ms"] is not None and r["gap_ms_max"] is not None
                             and (kind != "port-open" or r.get("host_saw_the_restart")))
                    m = dialect.load()
                    r["cause_text"] = (reset_cause_text(m, r["reset_cause"])
                                       if r["reset_cause"] is not None else "none seen")
                    rows.append(r)
    return {"rows": rows, "t_reset_s": T_RESET, "observed_s": AFTER}
