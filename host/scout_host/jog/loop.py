"""The jog loop: keys -> Cartesian steps -> the planner's IK -> a live stream of short-horizon
setpoints into the firmware's queue (link/stream.py, firmware/PROTOCOL.md section 5b).

Rate and horizon: a setpoint every POINT_PERIOD_S (50 ms: 20 points/s, within what a signed
stream carries, ~50/s, and about 7 % of an unsigned 115200-baud link), and at most
HORIZON_POINTS (2) of them ahead of the firmware's trajectory clock, so a released key stops
the motion within 100 ms of what was already sent. A key press adds one step (--step mm) to the
target; the setpoint follows the target at --speed at most; the target may lead the setpoint by
no more than what the horizon holds at that speed (or one step), so a held key never builds a
backlog that keeps moving after it is released.

The deadman is the firmware's dry queue: with no key pressed nothing is sent, the queue runs dry
and the firmware holds the last setpoint at rest (RUNNING, flag STREAM_DRY; each idle spell is
one "underrun"), and the next setpoint continues from there without a jump. A host that stops
altogether stops its heartbeats too (they go out from this loop's polls), and the firmware's
heartbeat rule holds (HOLD, HOLD_LINK) as for any run. So the firmware needs nothing new.

Every setpoint passes the Stepper's workspace checks (jog/stepper.py) and then the Streamer's
PointCheck (soft limits, full servo speed) before it is sent: a refused step is reported
naming the limit, the target falls back to the setpoint, and nothing is sent for it.
"""
from __future__ import annotations

import time

import numpy as np

from ..link.contract import Q_PER_RAD
from ..plan import speed_capacity
from .keys import MOTIONS
from .stepper import JogRefused, Stepper

POINT_PERIOD_S = 0.05
HORIZON_POINTS = 2
POLL_S = 0.005              # a key waits at most this long for the loop
DEFAULT_STEP_MM = 2.0
DEFAULT_SPEED_MM_S = 40.0
STEP_RANGE_MM = (0.1, 20.0)
SPEED_RANGE_MM_S = (1.0, 100.0)
REPEAT_MESSAGE_S = 1.0      # the same refusal again after this long at most


class JogStopped(RuntimeError):
    """The firmware left the jog (it held on link loss, was stopped, or refused a point)."""


class JogLoop:
    """link: a connected scout_host.link.Link; q_all: (A, n) measured pose; active: arms jogged;
    keys: a key source (jog/keys.py); poll: the link poll to use (a Runner's, to catch link
    loss and resets; default link.poll); say: one line of text for the user; on_point(now,
    point): every setpoint handed to the stream (benches time it)."""

    def __init__(self, link, robot, q_all, active, keys, *, prm=None,
                 step_mm: float = DEFAULT_STEP_MM, speed_mm_s: float = DEFAULT_SPEED_MM_S,
                 poll=None, say=print, status=None, log=None, on_point=None, stream_id=None):
        check_options(step_mm, speed_mm_s)
        self.link = link
        self.m = link.mavlink
        self.robot = robot
        self.keys = keys
        self.step = step_mm / 1000.0
        self.speed = speed_mm_s / 1000.0
        self.stepper = Stepper(robot, q_all, active, POINT_PERIOD_S, prm)
        self.poll = poll or link.poll
        self.say = say
        self.status = status
        self.log = log or (lambda text: None)
        self.on_point = on_point
        self.stream_id = stream_id
        self.offset = np.zeros(3)          # the target minus the setpoint (world frame, m)
        self.t_ms = 0
        self.reach_at = 0.0                # link time the firmware's clock reaches our last point
        self.streamer = None
        self.quit = False
        self.refusals = []                 # (link time, message)
        self._last_refusal = (None, -np.inf)
        self.last_telemetry = None

    # -- start ------------------------------------------------------------------------------
    def start(self) -> None:
        """Open the stream with the measured pose as its first point and START it: from here
        the firmware holds that pose until setpoints come."""
        from ..link.stream import PointCheck, Streamer, StreamRefused
        s = self.stepper
        cap = np.tile(speed_capacity(self.robot), len(self.robot.arms))
        st = self.streamer = Streamer(self.link, live=True, stream_id=self.stream_id,
                                      check=PointCheck(s.lo.reshape(-1), s.hi.reshape(-1), cap))
        try:
            st.open()
            st.push(self._point())
            st.fill()
        except StreamRefused as e:
            raise JogStopped(f"the firmware refused the jog's stream: {e}") from None
        ack = self.link.command(self.m.SCOUT_CMD_START, traj_id=st.id)
        if ack.result != self.m.SCOUT_CMD_ACCEPTED:
            from ..link.connection import result_text
            raise JogStopped("the firmware refused START: "
                             + result_text(self.m, "SCOUT_CMD_RESULT", ack.result))
        st.stats.t_start = self.reach_at = self.link.now()
        self.log(f"jog: stream {st.id} started at the measured pose")

    def _point(self):
        q = np.rint(self.stepper.channels() * Q_PER_RAD).astype(int)
        return (self.t_ms, [int(v) for v in q], [0] * len(q))

    # -- the loop ---------------------------------------------------------------------------
    def run(self, until=None) -> None:
        """Until the quit key (or until(now) is true): poll, take keys, send setpoints."""
        while not self.quit and not (until is not None and until(self.link.now())):
            self.iterate()

    def iterate(self) -> None:
        from ..link.stream import StreamRefused
        msgs = self.poll(POLL_S)
        self._watch(msgs)
        now = self.link.now()
        for k in self.keys.read(now):
            self.key(k, now)
        sent = self._emit(now)
        try:
            self.streamer.service(msgs)
        except StreamRefused as e:
            raise JogStopped(f"{e}; the firmware holds the last setpoint it took") from None
        if sent and self.status is not None:
            self.status(self)

    def key(self, name: str, now: float) -> None:
        if name in MOTIONS:
            self.offset += self.step * np.asarray(MOTIONS[name][0], dtype=float)
            lead = max(self.step, self.speed * POINT_PERIOD_S * HORIZON_POINTS)
            n = float(np.linalg.norm(self.offset))
            if n > lead:
                self.offset *= lead / n
        elif name == "finer":
            self.step = max(STEP_RANGE_MM[0] / 1000, self.step / 2)
            self.say(f"step {self.step * 1e3:g} mm")
        elif name == "coarser":
            self.step = min(STEP_RANGE_MM[1] / 1000, self.step * 2)
            self.say(f"step {self.step * 1e3:g} mm")
        elif name == "stop":
            self.offset[:] = 0.0
        elif name == "help":
            from .keys import key_help
            self.say(key_help())
        elif name == "quit":
            self.quit = True

    def _emit(self, now: float) -> bool:
        """One setpoint toward the target when the horizon has room; False when none was sent."""
        if float(np.linalg.norm(self.offset)) < 1e-7:
            return False
        if self.reach_at - now > (HORIZON_POINTS - 1) * POINT_PERIOD_S + 1e-9:
            return False
        want = self.offset.copy()
        n = float(np.linalg.norm(want))
        if n > self.speed * POINT_PERIOD_S:
            want *= self.speed * POINT_PERIOD_S / n
        try:
            taken = self.stepper.advance(want)
        except JogRefused as e:
            self.offset[:] = 0.0
            self._refuse(now, str(e))
            return False
        self.offset -= taken
        if float(np.linalg.norm(self.offset)) < 1e-6:
            self.offset[:] = 0.0
        self.t_ms += int(round(POINT_PERIOD_S * 1000))
        point = self._point()
        self.streamer.push(point)
        self.streamer.service([])           # out now, not at the next poll
        self.reach_at = max(now, self.reach_at) + POINT_PERIOD_S
        if self.on_point is not None:
            self.on_point(now, point)
        return True

    def _refuse(self, now: float, text: str) -> None:
        self.refusals.append((now, text))
        last, at = self._last_refusal
        if text != last or now - at > REPEAT_MESSAGE_S:
            self._last_refusal = (text, now)
            self.say(f"refused (nothing sent, holding): {text}")
            self.log(f"jog: refused: {text}")

    def _watch(self, msgs) -> None:
        m = self.m
        for msg in msgs:
            if msg.get_type() != "SCOUT_TELEMETRY":
                continue
            self.last_telemetry = msg
            if msg.state == m.SCOUT_STATE_HOLD:
                why = ("lost the host's heartbeat" if msg.flags & m.SCOUT_FLAG_HOLD_LINK
                       else "was told to hold")
                raise JogStopped(f"the firmware {why} and holds (HOLD)")
            if msg.state not in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_DONE):
                e = m.enums["SCOUT_STATE"].get(msg.state)
                raise JogStopped("the jog's run ended (state "
                                 f"{e.name.replace('SCOUT_STATE_', '') if e else msg.state})")

    # -- end --------------------------------------------------------------------------------
    def stop(self) -> str:
        """STOP: the run ends and the servos keep their pulses (the robot holds where it is)."""
        try:
            ack = self.link.command(self.m.SCOUT_CMD_STOP)
        except Exception as e:              # the link may be gone: the firmware holds by itself
            return f"STOP not acknowledged ({e}); the firmware holds once heartbeats stop"
        return "STOP " + ("accepted" if ack.result == self.m.SCOUT_CMD_ACCEPTED else "refused")

    def summary(self) -> dict:
        st = self.streamer
        d = st.stats.as_dict() if st is not None else {}
        return {"setpoints": max(0, len(st.points) - 1) if st else 0,
                "taken": st.acked if st else 0, "refusals": len(self.refusals),
                "idle_holds": d.get("underruns"), "resends": d.get("resends"),
                "bytes_sent": d.get("bytes_sent"),
                "end_effector_m": {n: np.round(self.stepper.p[a], 4).tolist()
                                   for a, n in enumerate(self.stepper.arm_names)
                                   if self.stepper.active[a]}}


def check_options(step_mm: float, speed_mm_s: float) -> None:
    """UserError naming a step or speed outside what the jog allows."""
    from ..errors import UserError
    for opt, v, (lo, hi), unit in (("--step", step_mm, STEP_RANGE_MM, "mm"),
                                   ("--speed", speed_mm_s, SPEED_RANGE_MM_S, "mm/s")):
        if not (lo <= v <= hi):
            raise UserError(f"{opt} {v:g}: expected {lo:g} to {hi:g} {unit}")


def wall_clock_status(stream):
    """A status line redrawn in place (a tty) at most 10 times a second."""
    last = [0.0]

    def show(loop: JogLoop) -> None:
        now = time.monotonic()
        if now - last[0] < 0.1:
            return
        last[0] = now
        s = loop.stepper
        pos = "  ".join(f"{n} ({s.p[a][0] * 1e3:6.1f}, {s.p[a][1] * 1e3:6.1f}, {s.p[a][2] * 1e3:6.1f}) mm"
                        for a, n in enumerate(s.arm_names) if s.active[a])
        stream.write(f"\r{pos}  step {loop.step * 1e3:g} mm\x1b[K")
        stream.flush()
    return show
