"""Streaming a trajectory of any length (firmware/PROTOCOL.md section 5b): the firmware's
trajectory store is a bounded queue, and the host keeps it filled while the motion runs.

Flow control by credit: every SCOUT_STREAM_ACK says which item the firmware expects next
(`seq`) and how many slots are free, so the host may send items seq .. seq + free - 1. The
firmware answers every OPEN and ITEM, and reports unasked when points are consumed (room
freed) or the queue runs dry. Besides the credit, at most IN_FLIGHT_BYTES are sent without an
answer (the firmware's 128-byte receive ring: PROTOCOL.md section 1): two unsigned items, one
signed. A lost item or ACK costs a resend from the first item not acknowledged (go-back-N, after
a few round trips of this link, upload.resend_timeout); an ACK saying ERR_SEQ or ERR_FULL moves
the next send back to what the firmware expects.

Every point is checked before it is first sent (`PointCheck`: the firmware's soft limits, the
servos' speed on the segment that ends at it), and a refused point stops the stream there,
naming its index and time: nothing beyond the last good point is sent, the firmware's queue runs
dry and it holds that point. A stream where points are waiting, the credit allows sending, and
the firmware acknowledges nothing for STALL_S raises StreamStalled.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .connection import LinkLost, result_text
from .contract import CHANNELS, Q_PER_RAD
from .upload import ITEM_TIMEOUT_S, new_traj_id, resend_timeout

IN_FLIGHT_BYTES = 100       # sent and not yet answered, at most (the firmware's receive ring)
STALL_S = 3.0               # points waiting, room for them, no answer this long: stalled
OPEN_BUDGET_S = 3.0         # resend OPEN this long
FRAME_OVERHEAD = 12         # MAVLink 2 header + CRC
SIGNATURE_LEN = 13


class StreamRefused(RuntimeError):
    """A point cannot be sent (the host's check or the firmware's answer names it)."""


class StreamStalled(LinkLost):
    """Points are waiting and the firmware stopped taking them."""


@dataclass
class StreamStats:
    points: int = 0                 # in the stream (so far, for a live one)
    sent: int = 0                   # item frames sent, resends included
    resends: int = 0
    acks: int = 0
    underruns: int = 0              # the firmware's count of dry spells
    bytes_sent: int = 0             # OPEN and ITEM frames, resends included
    refused_full: int = 0           # ERR_FULL answers (the host sent beyond the credit)
    depth: list = field(default_factory=list)   # (link time s, depth, free, next seq, underruns)
    t_open: float | None = None
    t_start: float | None = None    # START taken (set by the owner)
    t_all_in: float | None = None   # the firmware had every point (then the queue drains)
    t_last_ack: float | None = None

    def running_depth(self) -> np.ndarray:
        """Queue depth reports from START until the firmware had every point: what the flow
        control kept (before START it fills, after the last point it drains by design)."""
        t0 = self.t_start if self.t_start is not None else -np.inf
        t1 = self.t_all_in if self.t_all_in is not None else np.inf
        return np.array([r[1] for r in self.depth if t0 <= r[0] < t1], dtype=float)

    def as_dict(self) -> dict:
        d = self.running_depth()
        return {"points": self.points, "sent": self.sent, "resends": self.resends,
                "acks": self.acks, "underruns": self.underruns, "bytes_sent": self.bytes_sent,
                "refused_full": self.refused_full,
                "depth_min": int(d.min()) if d.size else None,
                "depth_median": float(np.median(d)) if d.size else None,
                "depth_max": int(d.max()) if d.size else None, "depth_samples": int(d.size)}


class PointCheck:
    """Refuses a point before it is sent: a joint outside the firmware's soft limits, or a
    segment faster than the servo can turn. lo, hi: (6,) rad; speed: (6,) rad/s (None: no
    speed check); channels that hold (not followed) may be given as None in `follow`."""

    def __init__(self, lo, hi, speed=None):
        self.lo = np.rint(np.asarray(lo, dtype=float) * Q_PER_RAD)
        self.hi = np.rint(np.asarray(hi, dtype=float) * Q_PER_RAD)
        self.speed = None if speed is None else np.asarray(speed, dtype=float)

    def __call__(self, k: int, point, prev) -> None:
        t, q, _ = point
        q = np.asarray(q, dtype=float)
        where = f"point {k} (t = {t / 1000:.3f} s)"
        for c, ch in enumerate(CHANNELS):
            if not self.lo[c] <= q[c] <= self.hi[c]:
                raise StreamRefused(f"{where}: joint {ch} = {q[c] / Q_PER_RAD:.4f} rad is outside "
                                    f"the soft limits [{self.lo[c] / Q_PER_RAD:g}, "
                                    f"{self.hi[c] / Q_PER_RAD:g}] rad (out of reach)")
        if prev is None or self.speed is None:
            return
        t0, q0, _ = prev
        dt = (t - t0) / 1000.0
        if not dt > 0:
            raise StreamRefused(f"{where}: its time is not after point {k - 1}'s")
        v = np.abs(q - np.asarray(q0, dtype=float)) / Q_PER_RAD / dt
        for c, ch in enumerate(CHANNELS):
            if v[c] > self.speed[c]:
                raise StreamRefused(f"{where}: joint {ch} would move at {v[c]:.2f} rad/s from point "
                                    f"{k - 1}, beyond its servo's {self.speed[c]:.2f} rad/s "
                                    "(too fast)")


class Streamer:
    """One stream over a Link. points: a list of (t_ms, q[6] counts, ff[6] counts); a live
    source appends to it (`push`) and calls `finish()` after its last point. The owner polls the
    link and hands every batch of received messages to `service(msgs)`."""

    def __init__(self, link, points=None, ff_scale: float = 0.0, stream_id: int | None = None,
                 check=None, live: bool = False, on_ack=None):
        self.link = link
        self.m = link.mavlink
        self.points = list(points or [])
        self.ff_scale = float(ff_scale)
        self.id = new_traj_id() if stream_id is None else stream_id
        self.check = check
        self.ended = not live            # every point is known (the last one gets the flag)
        self.on_ack = on_ack
        self.stats = StreamStats(points=len(self.points))
        self.acked = 0                   # points the firmware has (next seq expected, unwrapped)
        self.window_end = 0              # the credit: items below this may be sent
        self.next_send = 0
        self.checked = 0                 # points below this passed the check
        self.wait_since = None           # link time since items wait for an answer
        self.last_sent_at = 0.0
        self.free = 0
        self.depth = 0
        frame = FRAME_OVERHEAD + 29 + (SIGNATURE_LEN if link.signing else 0)
        self.frame_len = frame
        self.max_in_flight = max(1, IN_FLIGHT_BYTES // frame)

    # -- the source ---------------------------------------------------------------------
    def push(self, point) -> None:
        self.points.append(point)
        self.stats.points = len(self.points)

    def finish(self) -> None:
        self.ended = True

    @property
    def all_acked(self) -> bool:
        return self.ended and self.acked >= len(self.points)

    # -- wire ---------------------------------------------------------------------------
    def _send(self, msg) -> None:
        self.link.send(msg)
        self.stats.bytes_sent += len(msg.get_msgbuf())

    def _item(self, k: int):
        t, q, ff = self.points[k]
        last = self.m.SCOUT_STREAM_ITEM_LAST if self.ended and k == len(self.points) - 1 else 0
        tg = self.link.target
        return self.m.MAVLink_scout_stream_item_message(
            tg.sysid, tg.compid, self.id, k & 0xFFFF, int(t), [int(v) for v in q],
            [int(v) for v in ff], last)

    def open(self, budget: float = OPEN_BUDGET_S) -> None:
        """SCOUT_STREAM_OPEN until its ACK; StreamRefused if the firmware says no."""
        tg = self.link.target
        msg = self.m.MAVLink_scout_stream_open_message(tg.sysid, tg.compid, self.id, self.ff_scale)
        t0 = self.link.now()
        while self.link.now() - t0 < budget:
            sent = self.link.now()
            self._send(msg)
            ack = self.link.wait_for(lambda a: a.get_type() == "SCOUT_STREAM_ACK"
                                     and a.stream_id == self.id,
                                     resend_timeout(self.link.stats.rtt, ITEM_TIMEOUT_S))
            if ack is None:
                self.link.stats.retries += 1
                continue
            self.link.stats.rtt.append(self.link.now() - sent)
            if ack.result != self.m.SCOUT_STREAM_ACCEPTED:
                hint = self.link.auth_hint() if ack.result == self.m.SCOUT_STREAM_ERR_AUTH else ""
                raise StreamRefused("the firmware refused the stream: "
                                    + result_text(self.m, "SCOUT_STREAM_RESULT", ack.result) + hint)
            self.stats.t_open = self.link.now()
            self._take_ack(ack)
            return
        raise LinkLost(f"no answer to SCOUT_STREAM_OPEN in {budget:g} s")

    def fill(self, timeout: float = 10.0) -> None:
        """Before START: send until the queue is full or every point is there."""
        t0 = self.link.now()
        while not self.all_acked:
            if self.acked >= len(self.points):
                return                  # a live source has nothing more yet
            if self.free == 0 and self.next_send <= self.acked:
                return                  # full
            self.service(self.link.poll(0.01))
            if self.link.now() - t0 > timeout:
                raise StreamStalled(f"filling the stream's queue: {self.acked} of "
                                    f"{len(self.points)} points taken in {timeout:g} s")

    # -- the loop -----------------------------------------------------------------------
    def service(self, msgs) -> None:
        """Take the ACKs among msgs, resend what seems lost, send what the credit allows."""
        for msg in msgs:
            if msg.get_type() == "SCOUT_STREAM_ACK" and msg.stream_id == self.id:
                self._take_ack(msg)
        now = self.link.now()
        in_flight = self.next_send - self.acked
        if in_flight > 0 and now - self.last_sent_at > resend_timeout(self.link.stats.rtt):
            self.stats.resends += in_flight
            self.link.stats.retries += 1
            self.next_send = self.acked             # go back to the first one not taken
        while (self.next_send < min(self.window_end, len(self.points))
               and self.next_send - self.acked < self.max_in_flight):
            k = self.next_send
            if k >= self.checked:
                if self.check is not None:
                    self.check(k, self.points[k], self.points[k - 1] if k else None)
                self.checked = k + 1
            if self.wait_since is None:
                self.wait_since = now
            self._send(self._item(k))
            self.stats.sent += 1
            self.next_send += 1
            self.last_sent_at = now
        if self.wait_since is not None and now - self.wait_since > STALL_S:
            k = self.acked
            t = self.points[k][0] / 1000 if k < len(self.points) else float("nan")
            raise StreamStalled(f"the stream stalled: point {k} (t = {t:.3f} s) not taken in "
                                f"{now - self.wait_since:.1f} s ({self.stats.resends} resends); "
                                f"the firmware's queue held {self.depth} points at its last report "
                                "and holds its last point when they run out")

    def _take_ack(self, ack) -> None:
        m = self.m
        now = self.link.now()
        self.stats.acks += 1
        self.stats.t_last_ack = now
        delta = (ack.seq - self.acked) & 0xFFFF
        r = ack.result
        if r in (m.SCOUT_STREAM_ERR_TIME_ORDER, m.SCOUT_STREAM_ERR_JOINT_LIMIT,
                 m.SCOUT_STREAM_ERR_FF_SCALE, m.SCOUT_STREAM_ERR_NO_STREAM,
                 m.SCOUT_STREAM_ERR_ENDED, m.SCOUT_STREAM_ERR_AUTH, m.SCOUT_STREAM_ERR_BUSY):
            k = self.acked + delta if delta < 0x8000 else self.acked
            t = self.points[k][0] / 1000 if k < len(self.points) else float("nan")
            text = result_text(m, "SCOUT_STREAM_RESULT", r)
            if r == m.SCOUT_STREAM_ERR_JOINT_LIMIT and ack.joint < len(CHANNELS):
                text = f"joint {CHANNELS[ack.joint]} outside the firmware's soft limits"
            hint = self.link.auth_hint() if r == m.SCOUT_STREAM_ERR_AUTH else ""
            raise StreamRefused(f"the firmware refused point {k} (t = {t:.3f} s): {text}{hint}")
        if delta >= 0x8000:
            return                                  # older than what we know: stale
        self.acked += delta
        if self.next_send <= self.acked:
            self.wait_since = None
        elif delta:
            self.wait_since = now
        self.free, self.depth = ack.free, ack.depth
        self.window_end = self.acked + ack.free
        self.stats.underruns = ack.underruns
        if r == m.SCOUT_STREAM_ERR_FULL:
            self.stats.refused_full += 1
        if r in (m.SCOUT_STREAM_ERR_SEQ, m.SCOUT_STREAM_ERR_FULL) or self.next_send < self.acked:
            self.next_send = self.acked
        self.stats.depth.append((now, ack.depth, ack.free, self.acked, ack.underruns))
        if self.all_acked and self.stats.t_all_in is None:
            self.stats.t_all_in = now
        if self.on_ack is not None:
            self.on_ack(now, ack, self.acked)


def points_of(enc) -> list:
    """(t_ms, q, ff) per waypoint of the planner's Encoded (or upload.Waypoints)."""
    return [(int(enc.t_ms[k]), [int(v) for v in enc.q[k]], [int(v) for v in enc.ff[k]])
            for k in range(enc.count)]
