"""Repeated trajectories on the simulated robot, watched for what robustness means: the base of
the garbage, reset and long-run checks.

A `Soak` drives scout-host's own Link on simulated time (the stream port, uart="stream":
deterministic) through cycles of upload -> START -> DONE -> STOP with line_traj there and back
(each cycle starts where the previous one ended), and records from everything the firmware
sends (the link's Recorder):
- resets: the bridge's reset events, and the host's own detection: the boot clock of the
  firmware's telemetry going back (what scout-host run watches too);
- heartbeat and telemetry gaps (longest interval between two of the firmware's frames);
- every telemetry q_des of a run against the host's own interpolation of the waypoints it meant
  to send (a corrupted waypoint taken would show here; the upload's CRC is checked too);
- the firmware's counters (rx_bad, rx_overflow, rx_ignored, tx_dropped, link_losses, overruns),
  summed over wrap-arounds of their 16 bits and over reboots;
- the stack high-water mark (SCOUT_STATUS.stack_free) after every cycle;
- cycles that did not reach DONE in time (a stuck state machine).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from scout_host.link import LinkError, UploadRejected, Waypoints, upload, wire_crc

COUNTERS = ("rx_bad", "rx_overflow", "rx_ignored", "tx_dropped", "link_losses", "overruns")
TICK = 0.0                   # poll timeout: one tick of the stream port
LINK_RETRIES = 3             # START again after heartbeats got through (garbage crowds them out)
DONE_MARGIN_S = 3.0          # a cycle not DONE this long after its last waypoint is stuck


def line_cycle_items():
    """line_traj (20 waypoints, 3 s, both arms) and the same way back."""
    from scout_bench.experiment import line_waypoints
    there = line_waypoints()
    times = [t for t, _, _ in there]
    back = [(t, q, ff) for t, (_, q, ff) in zip(times, reversed(there))]
    return there, back


def q_des_reference(items, t_ms: np.ndarray) -> np.ndarray:
    """The desired angles [1e-4 rad] at trajectory times t_ms: linear between waypoints, the
    first / last waypoint outside (firmware/PROTOCOL.md 5a)."""
    ts = np.array([t for t, _, _ in items], dtype=float)
    Q = np.array([q for _, q, _ in items], dtype=float)
    return np.stack([np.interp(t_ms, ts, Q[:, c]) for c in range(Q.shape[1])], axis=1)


@dataclass
class SoakReport:
    cycles: int = 0
    cycles_done: int = 0
    uploads_ok: int = 0
    uploads_failed: list = field(default_factory=list)     # error texts
    stuck: list = field(default_factory=list)              # cycle index, what was seen
    interrupted_by_reset: int = 0                          # runs a reset ended (expected)
    approaches: int = 0                                    # moves back to a start (after resets)
    holds_link: int = 0                                    # HOLD on host-heartbeat loss, resumed
    start_refused_link: int = 0                            # START refused: heartbeats lost (retried)
    resets_bridge: list = field(default_factory=list)      # (t, kind, MCUSR)
    resets_seen_by_host: list = field(default_factory=list)  # t of every boot clock going back
    hb_gap_max_s: float = 0.0
    tel_gap_max_s: float = 0.0
    telemetry: int = 0
    q_des_checked: int = 0
    q_des_err_max: float = 0.0                             # 1e-4 rad counts
    crc_mismatch: int = 0
    counters: dict = field(default_factory=lambda: {k: 0 for k in COUNTERS})
    stack_free: list = field(default_factory=list)         # after each cycle
    stack_lows: list = field(default_factory=list)         # (t, bytes free) at each new low
    sim_s: float = 0.0
    wall_s: float = 0.0

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["hb_gap_max_s"] = round(self.hb_gap_max_s, 4)
        d["tel_gap_max_s"] = round(self.tel_gap_max_s, 4)
        d["sim_s"] = round(self.sim_s, 3)
        d["wall_s"] = round(self.wall_s, 2)
        d["stack_free_min"] = min(self.stack_free) if self.stack_free else None
        d["stack_growth_bytes"] = (self.stack_free[0] - min(self.stack_free)
                                   if self.stack_free else None)
        return d


class Soak:
    """link: scout_host's Link on a stream port (a SimSerial, or a wrapper of one); log: its
    Recorder; sim: the HilSim."""

    def __init__(self, link, log, sim, trim: bool = False):
        self.trim = trim                    # drop the records once looked at (long runs)
        self.link = link
        self.m = link.mavlink
        self.log = log
        self.sim = sim
        self.rep = SoakReport()
        self._last_status = None
        self._last_hb_t = None
        self._last_tel_t = None
        self._boot_ms = None
        self._tel_seen = 0
        self._hb_seen = 0
        self._st_seen = 0
        self.items = None                   # the trajectory the current run follows
        self.wall0 = time.perf_counter()
        self.on_start = None                # callable(soak, items) right after START is taken

    # -- watching ------------------------------------------------------------------------
    def observe(self) -> None:
        """Take in what arrived since the last call."""
        log, r, m = self.log, self.rep, self.m
        for t, msg in log.heartbeats[self._hb_seen:]:
            if self._last_hb_t is not None:
                r.hb_gap_max_s = max(r.hb_gap_max_s, t - self._last_hb_t)
            self._last_hb_t = t
        self._hb_seen = len(log.heartbeats)
        for tel in log.telemetry[self._tel_seen:]:
            msg = tel.msg
            if self._boot_ms is not None and msg.time_boot_ms < self._boot_ms:   # rebooted
                r.resets_seen_by_host.append(round(tel.t, 4))
                self._last_tel_t = None
            self._boot_ms = msg.time_boot_ms
            if self._last_tel_t is not None:
                r.tel_gap_max_s = max(r.tel_gap_max_s, tel.t - self._last_tel_t)
            self._last_tel_t = tel.t
            r.telemetry += 1
            if self.items is not None and msg.state in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_DONE):
                want = q_des_reference(self.items, np.array([msg.traj_time_ms], dtype=float))[0]
                err = float(np.max(np.abs(np.array(msg.q_des, dtype=float) - want)))
                r.q_des_err_max = max(r.q_des_err_max, err)
                r.q_des_checked += 1
        self._tel_seen = len(log.telemetry)
        for st in log.statuses[self._st_seen:]:
            prev = self._last_status
            rebooted = prev is not None and st.time_boot_ms < prev.time_boot_ms  # counters restart
            for k in COUNTERS:
                new = int(getattr(st, k))
                old = 0 if prev is None or rebooted else int(getattr(prev, k))
                r.counters[k] += (new - old) & 0xFFFF if k != "overruns" else max(0, new - old)
            self._last_status = st
        self._st_seen = len(log.statuses)
        r.resets_bridge = [(round(c / self.sim.bridge.f_cpu, 6), kind, mcusr)
                           for c, kind, mcusr in self.sim.resets]
        if self.trim:
            log.trim()
            self._tel_seen, self._hb_seen, self._st_seen = (
                len(log.telemetry), len(log.heartbeats), len(log.statuses))

    def pump_for(self, seconds: float) -> None:
        end = self.link.now() + seconds
        while self.link.now() < end:
            self.link.poll(TICK)
        self.observe()

    def last_telemetry(self):
        return self.log.telemetry[-1].msg if self.log.telemetry else None

    # -- one cycle -----------------------------------------------------------------------
    def cycle(self, items, traj_id: int) -> bool:
        """Upload, START, wait for DONE (resuming a hold on heartbeat loss), STOP. True when the
        trajectory ran to DONE."""
        link, log, r, m = self.link, self.log, self.rep, self.m
        r.cycles += 1
        resets0 = len(r.resets_seen_by_host)
        if not self._upload(items, traj_id):
            return False
        ack = self._start(traj_id)
        if ack is not None and ack.result == m.SCOUT_CMD_ERR_FAR and \
                self.approach(items[0][1], traj_id + 50000):
            if not self._upload(items, traj_id):
                return False
            ack = self._start(traj_id)
        if ack is None or ack.result != m.SCOUT_CMD_ACCEPTED:
            if ack is not None:
                r.stuck.append(f"cycle {r.cycles}: START refused (result {ack.result}, "
                               f"state {ack.state})")
            return False
        if self.on_start is not None:
            self.on_start(self, items)
        self.observe()                      # what came before START is not this run's
        self.items = items
        n0 = len(log.telemetry)
        deadline = link.now() + items[-1][0] / 1000.0 + DONE_MARGIN_S
        done = False
        while link.now() < deadline:
            link.poll(TICK)
            if len(log.telemetry) == n0:
                continue
            msg = log.telemetry[-1].msg
            n0 = len(log.telemetry)
            if msg.state == m.SCOUT_STATE_DONE:
                done = True
                break
            if msg.state == m.SCOUT_STATE_HOLD and msg.flags & m.SCOUT_FLAG_HOLD_LINK:
                r.holds_link += 1
                deadline += 1.0
                try:
                    link.command(m.SCOUT_CMD_RESUME)
                except LinkError:
                    pass
            elif msg.state not in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_HOLD):
                break
        self.observe()
        if not done and len(r.resets_seen_by_host) > resets0:
            r.interrupted_by_reset += 1
        elif not done:
            last = self.last_telemetry()
            r.stuck.append(f"cycle {r.cycles}: no DONE (last state "
                           f"{None if last is None else last.state}, t {link.now():.2f} s)")
        else:
            r.cycles_done += 1
        try:
            link.command(m.SCOUT_CMD_STOP)
        except LinkError as e:
            r.stuck.append(f"cycle {r.cycles}: STOP not acknowledged ({e})")
        self.items = None
        self.pump_for(0.05)
        if self._last_status is not None and self._last_status.stack_free:
            sf = int(self._last_status.stack_free)
            r.stack_free.append(sf)
            if not r.stack_lows or sf < r.stack_lows[-1][1]:
                r.stack_lows.append((round(link.now(), 2), sf))
        return done

    def _upload(self, items, traj_id: int) -> bool:
        r = self.rep
        try:
            res = upload(self.link, Waypoints(tuple(items)), traj_id=traj_id)
        except (LinkError, UploadRejected) as e:
            r.uploads_failed.append(f"cycle {r.cycles}: {e}")
            if "CRC" in str(e):
                r.crc_mismatch += 1
            self.observe()
            return False
        if res.crc != wire_crc(items):
            r.crc_mismatch += 1
        r.uploads_ok += 1
        return True

    def _start(self, traj_id: int):
        m = self.m
        try:
            ack = self.link.command(m.SCOUT_CMD_START, traj_id)
            for _ in range(LINK_RETRIES):  # the safe refusal while our heartbeats were lost
                if ack.result != m.SCOUT_CMD_ERR_LINK:
                    break
                self.rep.start_refused_link += 1
                self.pump_for(0.5)         # heartbeats go out while pumping
                ack = self.link.command(m.SCOUT_CMD_START, traj_id)
            return ack
        except LinkError as e:
            self.rep.stuck.append(f"cycle {self.rep.cycles}: START not acknowledged ({e})")
            return None

    def approach(self, q_target, traj_id: int, seconds: float = 2.0) -> bool:
        """Move from the measured angles to q_target (after a reset left the arms mid-way)."""
        m = self.m
        self.pump_for(0.1)
        last = self.last_telemetry()
        if last is None:
            return False
        items = ((0, tuple(last.q), (0,) * 6), (int(seconds * 1000), tuple(q_target), (0,) * 6))
        try:
            upload(self.link, Waypoints(items), traj_id=traj_id)
            if self.link.command(m.SCOUT_CMD_START, traj_id).result != m.SCOUT_CMD_ACCEPTED:
                return False
        except (LinkError, UploadRejected):
            return False
        self.rep.approaches += 1
        self.pump_for(seconds + 0.3)
        try:
            self.link.command(m.SCOUT_CMD_STOP)
        except LinkError:
            return False
        return True

    def run(self, cycles: int | None = None, sim_seconds: float | None = None,
            first_id: int = 100) -> SoakReport:
        """Cycles there and back until `cycles` ran or `sim_seconds` of simulated time passed."""
        there, back = line_cycle_items()
        k = 0
        while (cycles is None or k < cycles) and \
                (sim_seconds is None or self.link.now() < sim_seconds):
            self.cycle(there if k % 2 == 0 else back, first_id + k)
            k += 1
        return self.finish()

    def finish(self) -> SoakReport:
        self.observe()
        self.rep.sim_s = self.link.now()
        self.rep.wall_s = time.perf_counter() - self.wall0
        return self.rep
