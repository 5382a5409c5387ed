"""One run on an open session: upload, START, record until DONE, with every wait checking for
Ctrl-C, link loss and firmware trouble (a reset, a hold on heartbeat loss), and the progress line."""
from __future__ import annotations

import re
import sys
import time

from .errors import UserError
from .link.contract import Q_PER_RAD, Q_UNIT, firmware_soft_limits

SIM_STALL_S = 30.0            # our simulator this long without progress: give up
TAIL_S = 0.6                  # recording after DONE: the servos finish their ramps


class RunFailed(Exception):
    def __init__(self, outcome: str, message: str):
        super().__init__(message)
        self.outcome = outcome


class Interrupted(Exception):
    pass


class Progress:
    """One status line: elapsed / total, live peak error per arm, state (TTY: redrawn in place)."""

    def __init__(self, total: float, stream=None):
        self.total = total
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.last = 0.0
        self.shown = False

    def update(self, t: float, peaks: dict, state: str, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < (0.1 if self.tty else 1.0):
            return
        self.last = now
        frac = min(1.0, max(0.0, t / self.total)) if self.total > 0 else 1.0
        width = 24
        bar = "#" * int(round(frac * width)) + "-" * (width - int(round(frac * width)))
        errs = "  ".join(f"{a} {v:5.1f} mm" for a, v in peaks.items()) or "-"
        line = f"[{bar}] {t:5.2f} / {self.total:.2f} s  peak error {errs}  {state}"
        if self.tty:
            self.stream.write("\r" + line + "\x1b[K")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.shown = True

    def done(self) -> None:
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()
        self.shown = False


class Runner:
    """One run on an open session; every wait checks for Ctrl-C, link loss and firmware
    trouble (reset, hold on heartbeat loss)."""

    def __init__(self, session, recorder, say):
        self.s = session
        self.link = session.link
        self.m = self.link.mavlink
        self.rec = recorder
        self.say = say
        self.interrupted = False
        self.last_boot_ms = None
        self.started = False
        self.progress = None
        self.silence_s = float(getattr(session.args, "link_timeout", 2.0))
        self._sim_mark = None          # (wall, simulated) time when the firmware went quiet
        self.slow_warned = False

    def state_name(self, st: int) -> str:
        e = self.m.enums["SCOUT_STATE"].get(st)
        return e.name.replace("SCOUT_STATE_", "") if e else str(st)

    def poll(self, timeout: float = 0.05) -> list:
        if self.interrupted:
            raise Interrupted()
        msgs = self.link.poll(timeout)
        if msgs:
            self._sim_mark = None
        if self.link.firmware_silent_for() > self.silence_s and not self._sim_stalled():
            st = self.rec.last_status
            extra = (f"; its last status: tx_dropped {st.tx_dropped}, rx_overflow {st.rx_overflow}, "
                     f"rx_bad {st.rx_bad}" if st is not None else "")
            if self.s.sim is not None:
                extra += ("; the simulator is still running" if self.s.sim.alive()
                          else f"; the simulator stopped ({self.s.sim.error()!r})")
            raise_lost(f"nothing received from the firmware for {self.silence_s:g} s{extra}")
        for msg in msgs:
            t = msg.get_type()
            if t == "SCOUT_TELEMETRY":
                if self.last_boot_ms is not None and msg.time_boot_ms + 1000 < self.last_boot_ms:
                    raise RunFailed("firmware_reset", f"the firmware reset during the run (boot "
                                    f"clock went from {self.last_boot_ms} to {msg.time_boot_ms} ms)")
                self.last_boot_ms = msg.time_boot_ms
        if self.s.sim is not None and not self.s.sim.alive() and not msgs:
            raise_lost(f"the simulator stopped ({self.s.sim.error()!r})")
        return msgs

    def _sim_stalled(self) -> bool:
        """Our own simulator, alive, whose clock has hardly moved while the firmware was quiet:
        the machine is too busy for real time, the link itself is fine (keep waiting)."""
        sim = self.s.sim
        if sim is None or not sim.alive():
            return False
        now, st = time.monotonic(), sim.sim_time()
        if self._sim_mark is None:
            self._sim_mark = (now - self.link.firmware_silent_for(), st)
            return True
        wall = now - self._sim_mark[0]
        moved = st - self._sim_mark[1]
        if wall > SIM_STALL_S:
            raise_lost(f"the simulator made no progress for {wall:.0f} s ({moved:.2f} simulated s)")
        if moved < 0.5 * self.silence_s:
            if not self.slow_warned:
                self.slow_warned = True
                print(f"warning: the simulator is running far slower than real time ({moved:.2f} "
                      f"simulated s in {wall:.1f} s): the machine is busy", file=sys.stderr)
            return True
        return False

    def telemetry(self, timeout: float = 2.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for msg in self.poll():
                if msg.get_type() == "SCOUT_TELEMETRY":
                    return msg
        raise RunFailed("no_telemetry", "no SCOUT_TELEMETRY from the firmware within "
                        f"{timeout:g} s (is TELEM_RATE_HZ 0? scout-host params set TELEM_RATE_HZ 20)")

    def command(self, cmd: int, traj_id: int = 0):
        ack = self.link.command(cmd, traj_id)
        from .link import command_name
        from .link.connection import result_text
        name = command_name(self.m, cmd)
        self.rec.event(f"command {name} -> {result_text(self.m, 'SCOUT_CMD_RESULT', ack.result)} "
                       f"(state {self.state_name(ack.state)})")
        return ack

    def drive(self, enc, duration: float, phase: str, reference=None, active=None,
              progress: Progress | None = None) -> dict:
        """Upload, START, record until DONE plus the tail. Returns timing and counters."""
        t_up = time.monotonic()
        res = self.load(enc, phase)
        status0 = self.rec.last_status
        ack = self.command(self.m.SCOUT_CMD_START, res.traj_id)
        if ack.result != self.m.SCOUT_CMD_ACCEPTED:
            from .link.connection import result_text
            hint = self.link.auth_hint() if ack.result == self.m.SCOUT_CMD_ERR_AUTH else ""
            raise RunFailed("start_refused", f"the firmware refused START: "
                            f"{result_text(self.m, 'SCOUT_CMD_RESULT', ack.result)}{hint}")
        self.started = True
        self.progress = progress
        self.rec.set_phase(phase, reference, active)
        t_start = time.monotonic()
        done_at = None
        rows0 = self.rec.telemetry_rows
        deadline = t_start + duration + 10.0
        last_t = 0.0
        while True:
            for msg in self.poll():
                if msg.get_type() != "SCOUT_TELEMETRY":
                    continue
                st = msg.state
                last_t = msg.traj_time_ms * 1e-3
                if st == self.m.SCOUT_STATE_HOLD:
                    why = ("lost the host's heartbeat and is holding"
                           if msg.flags & self.m.SCOUT_FLAG_HOLD_LINK else "is holding (HOLD)")
                    raise RunFailed("firmware_hold", f"the firmware {why} at t = {last_t:.2f} s")
                if st in (self.m.SCOUT_STATE_IDLE, self.m.SCOUT_STATE_DETACHED,
                          self.m.SCOUT_STATE_BOOT):
                    raise RunFailed("stopped", f"the run ended early at t = {last_t:.2f} s (state "
                                    f"{self.state_name(st)})")
                if st == self.m.SCOUT_STATE_DONE and done_at is None:
                    done_at = time.monotonic()
                if progress is not None:
                    progress.update(min(last_t, duration), self.rec.peak_err_mm,
                                    self.state_name(st))
            if done_at is not None and time.monotonic() - done_at >= TAIL_S:
                break
            if time.monotonic() > deadline:
                raise RunFailed("timeout", f"{phase}: no DONE {duration + 10:.0f} s after START "
                                f"(trajectory time {last_t:.2f} s)")
        if progress is not None:
            progress.update(duration, self.rec.peak_err_mm, "DONE", force=True)
            progress.done()
            self.progress = None
        return {"upload": res, "status_start": status0, "seconds": time.monotonic() - t_start,
                "telemetry_rows": self.rec.telemetry_rows - rows0,
                "upload_wall_s": t_start - t_up}

    def load(self, enc, phase: str):
        """The trajectory into the firmware before START (here: the whole upload)."""
        from .link import UploadRejected, upload
        try:
            res = upload(self.link, enc)
        except UploadRejected as e:
            what = {"approach": "the move to the start pose", "main": "the trajectory"}.get(phase, phase)
            text, n = re.subn(r"waypoint (\d+)", rf"waypoint \1 of {what}", str(e), count=1)
            raise UploadRejected(text if n else f"{text} ({what})") from None
        self.rec.event(f"{phase}: uploaded {res.count} waypoints (id {res.traj_id}, crc "
                       f"{res.crc:#06x}) in {res.seconds * 1e3:.0f} ms, {res.retries} retries")
        return res

    def wait_status(self, timeout: float = 1.5):
        """The next SCOUT_STATUS (1 Hz)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for msg in self.poll():
                if msg.get_type() == "SCOUT_STATUS":
                    return msg
        return self.rec.last_status

    def stop_and_hold(self) -> str:
        """STOP then HOLD (the servos keep their current pulses). Returns what happened."""
        m = self.m
        out = []
        for cmd in (m.SCOUT_CMD_STOP, m.SCOUT_CMD_HOLD):
            try:
                ack = self.link.command(cmd)
                out.append(f"{'STOP' if cmd == m.SCOUT_CMD_STOP else 'HOLD'} "
                           f"{'accepted' if ack.result == m.SCOUT_CMD_ACCEPTED else 'refused'}")
                self.rec.event(f"command {out[-1]} (state {self.state_name(ack.state)})")
            except Exception as e:      # the link may be gone: say so, keep going
                out.append(f"{'STOP' if cmd == m.SCOUT_CMD_STOP else 'HOLD'} not acknowledged ({e})")
                self.rec.event(out[-1])
                break
        return ", ".join(out)


def raise_lost(why: str):
    from .link import LinkLost
    raise LinkLost(why)


def firmware_info(link, fw) -> dict:
    """The firmware's identity and its whole parameter table (into the summary)."""
    from .link import params
    return {"sysid": fw.sysid, "law": fw.status.law, "traj_capacity": fw.status.traj_capacity,
            "period_ms": fw.status.period_ms, "param_status": fw.status.param_status,
            "stack_free": fw.status.stack_free, "ram_static": fw.status.ram_static,
            "params": params.get_all(link)}


def check_firmware_limits(enc, prm: dict, what: str) -> None:
    """Every target inside the firmware's own soft limits (its Q_MIN / Q_MAX parameters, which
    calibration may have changed from the description's): refuse before anything moves."""
    for c, lim in enumerate(firmware_soft_limits(prm)):
        if not lim.known:
            continue
        lo_u, hi_u = round(lim.lo * Q_PER_RAD), round(lim.hi * Q_PER_RAD)
        for k, v in enumerate(enc.q[:, c]):
            if not lo_u <= v <= hi_u:
                raise UserError(f"trajectory refused, nothing moved: {what}: waypoint {k} "
                                f"(t = {enc.t_ms[k] / 1000:.3f} s): joint {lim.channel} = "
                                f"{v * Q_UNIT:.4f} rad is outside the firmware's soft limits "
                                f"{lim.lo_name} = {lim.lo:g}, {lim.hi_name} = {lim.hi:g} rad")
