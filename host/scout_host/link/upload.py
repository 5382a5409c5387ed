"""Trajectory upload, host side (count / request / item / ack, as firmware/PROTOCOL.md and the
MAVLink mission protocol): the firmware asks for each item by seq; the host answers every
request, resends COUNT when no request follows it, resends the last item when neither the next
request nor the ACK arrives, and checks the ACK's CRC against its own copy of the items. When
the firmware abandons the upload (its own timeout: items lost on a noisy link; the loaded
trajectory is then unchanged), or the resends of an item go unanswered, the host starts it again
from COUNT, up to MAX_RESTARTS times in all.

How long to wait before a resend: a few of this link's own round trips (the median of the last
RTT_SAMPLES), between MIN_ITEM_TIMEOUT_S and ITEM_TIMEOUT_S, so a lost frame costs tens of
milliseconds, not half a second; before three are timed, at most the firmware's re-request
period (on a bad link the first round trips timed come late: Karn's rule takes only first
tries that were answered). Round trips are timed by Karn's rule: only exchanges with
one copy each way, i.e. a message that went once, and its answer (the next request, not the
firmware's re-request of the same item) within the firmware's re-request period of 250 ms
(later, it may be the firmware's second copy of a request whose first was lost). Timed, those
made the median a re-request period and every resend as slow. How long to keep resending one message: ITEM_BUDGET_S on the
link's clock, whatever the number of tries (on a link that loses most frames, patience is what
carries an upload through). A resend goes as two copies back to back: on a link that lost the
first try, either copy may arrive, and the firmware answers each (a repeated COUNT or item is
answered with its current request), so that the answer has two chances as well; about twice
the tries' odds, for bytes the link has to spare (the items are a few percent of it). A clean
link never resends: what it carries is unchanged. An upload that fails on the link says what it measured of it
(Quality: answers per message sent, damaged frames, the round trip).
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass

from .connection import LinkLost, result_text
from .contract import CHANNELS

ITEM_TIMEOUT_S = 0.5        # longest wait for an answer
MIN_ITEM_TIMEOUT_S = 0.05   # shortest wait
RTT_FACTOR = 4              # wait this many median round trips before resending
RTT_SAMPLES = 16            # of the most recent round trips of this link
ITEM_BUDGET_S = 3.0         # resend COUNT or the last ITEM for this long before giving up on it
MAX_RESTARTS = 2            # whole uploads again after the firmware's ERR_TIMEOUT
FW_REREQUEST_S = 0.25       # the firmware asks again for an item this long after it asked
RESEND_COPIES = 2           # a resend goes twice, back to back (both under 100 bytes)


class UploadRejected(RuntimeError):
    """The firmware refused the trajectory; the message says which item and why."""


@dataclass
class UploadResult:
    traj_id: int
    count: int
    crc: int
    seconds: float
    retries: int
    requests: int
    restarts: int = 0


@dataclass(frozen=True)
class Waypoints:
    """Items as the wire carries them, [(t_ms, q[6] in 1e-4 rad, ff[6] counts)], for upload()
    (the planner's Encoded is the other form it takes)."""
    items: tuple
    ff_scale: float = 0.0

    @property
    def count(self) -> int:
        return len(self.items)

    @property
    def t_ms(self):
        return [t for t, _, _ in self.items]

    @property
    def q(self):
        return [q for _, q, _ in self.items]

    @property
    def ff(self):
        return [ff for _, _, ff in self.items]

    def crc(self) -> int:
        return wire_crc(self.items)


def wire_crc(items) -> int:
    """SCOUT_TRAJ_ACK.crc of these items (firmware/PROTOCOL.md 5: CRC-16/MCRF4XX over each item's
    t_ms uint16, q int16 x 6, ff int8 x 6, little-endian)."""
    from pymavlink.generator.mavcrc import x25crc
    crc = x25crc()
    for t, q, ff in items:
        crc.accumulate(struct.pack("<H6h6b", int(t), *map(int, q), *map(int, ff)))
    return crc.crc


def new_traj_id() -> int:
    return 1 + int.from_bytes(os.urandom(2), "little") % 65535


def resend_timeout(rtt, longest: float = ITEM_TIMEOUT_S) -> float:
    """Seconds to wait for an answer before a resend, from the link's round trips so far."""
    recent = sorted(rtt[-RTT_SAMPLES:])
    if not recent:                 # not timed yet: no slower than the firmware's own re-request
        return min(longest, FW_REREQUEST_S)
    if len(recent) < 3:            # one or two: trusted to shorten that, not to lengthen it
        longest = min(longest, FW_REREQUEST_S)
    return min(longest, max(MIN_ITEM_TIMEOUT_S, RTT_FACTOR * recent[len(recent) // 2]))


def upload(link, enc, traj_id: int | None = None, timeout: float = ITEM_TIMEOUT_S,
           budget: float = ITEM_BUDGET_S, max_restarts: int = MAX_RESTARTS) -> UploadResult:
    """enc: the planner's Encoded or Waypoints (count, t_ms, q, ff, ff_scale, crc())."""
    m = link.mavlink
    sysid, compid = link.target.sysid, link.target.compid
    traj_id = new_traj_id() if traj_id is None else traj_id
    count = enc.count
    items = [m.MAVLink_scout_traj_item_message(sysid, compid, traj_id, k, int(enc.t_ms[k]),
                                               [int(v) for v in enc.q[k]],
                                               [int(v) for v in enc.ff[k]]) for k in range(count)]
    count_msg = m.MAVLink_scout_traj_count_message(sysid, compid, traj_id, count, float(enc.ff_scale))
    t_start = link.now()
    retries0 = link.stats.retries
    q0 = Quality.of(link)
    last_sent, sent_at, first_sent, tries = count_msg, 0.0, 0.0, 0
    sends = {}                     # message -> times sent (Karn: time only what went once)
    sent = answered = 0            # for the link quality an error names
    requests = 0
    restarts = 0

    def send(msg, first: bool):
        nonlocal last_sent, sent_at, first_sent, tries, sent
        last_sent = msg
        copies = 1 if first else RESEND_COPIES
        for _ in range(copies):
            link.send(msg)
        sent += copies
        sends[id(msg)] = sends.get(id(msg), 0) + copies
        sent_at = link.now()
        if first:
            first_sent, tries = sent_at, 0

    def timed(answers_seq: int) -> None:
        """An answer to last_sent if it is the one last_sent asks for (not the firmware's own
        re-request of an item it missed); a round trip (Karn's rule) only if last_sent went
        once, else the answer may be to an earlier copy, and if it came before the firmware
        re-requests, else it may be the firmware's second copy (its first one lost)."""
        nonlocal answered
        want = 0 if last_sent is count_msg else last_sent.seq + 1
        if answers_seq != want:
            return
        answered += 1
        rtt = link.now() - sent_at
        if sends.get(id(last_sent)) == 1 and rtt < FW_REREQUEST_S:
            link.stats.rtt.append(rtt)

    def restart():
        nonlocal restarts
        restarts += 1
        link.stats.retries += 1
        sends.clear()              # a new upload: its exchanges are new ones
        send(count_msg, True)

    def ours(msg):
        return msg.get_type() in ("SCOUT_TRAJ_REQUEST", "SCOUT_TRAJ_ACK") and msg.traj_id == traj_id

    def quality() -> str:
        return Quality.of(link).since(q0, sent, answered).text()

    send(count_msg, True)
    while True:
        msg = link.wait_for(ours, resend_timeout(link.stats.rtt, timeout))
        if msg is None:
            if link.now() - first_sent >= budget:
                if last_sent is not count_msg and restarts < max_restarts:
                    restart()              # items lost until the firmware gave up: again
                    continue
                what = "COUNT" if last_sent is count_msg else f"item {last_sent.seq}"
                raise LinkLost(f"trajectory upload: no answer to {what} after {tries + 1} tries "
                               f"in {budget:g} s; {quality()}")
            tries += 1
            link.stats.retries += 1
            send(last_sent, False)
            continue
        if msg.get_type() == "SCOUT_TRAJ_REQUEST":
            timed(msg.seq)
            if not 0 <= msg.seq < count:
                raise UploadRejected(f"the firmware requested item {msg.seq} of {count}")
            requests += 1
            if items[msg.seq] is last_sent:
                # A request for the item in flight: the firmware's answer to a second copy of
                # the one before (within a round trip: not answered, or each answer would send
                # the item again and the copies multiply), or its re-request 250 ms after it
                # asked (one copy, so that a late answer taken for one cannot multiply either).
                # Either way it is alive: the budget starts again.
                if link.now() - sent_at >= FW_REREQUEST_S / 2:
                    link.stats.retries += 1
                    send(last_sent, True)
                first_sent, tries = link.now(), 0
                continue
            else:
                send(items[msg.seq], True)  # progress
            continue
        # SCOUT_TRAJ_ACK: the firmware abandoned the upload (its timeout, or it has none in progress
        # for our id because its timeout ACK was lost): the loaded trajectory is unchanged, again
        lost = msg.result in (m.SCOUT_TRAJ_ERR_TIMEOUT, m.SCOUT_TRAJ_ERR_NO_UPLOAD)
        if lost and restarts < max_restarts:
            restart()
            continue
        if msg.result != m.SCOUT_TRAJ_ACCEPTED:
            hint = link.auth_hint() if msg.result == m.SCOUT_TRAJ_ERR_AUTH else ""
            text = reject_text(m, msg, count)
            if lost:
                text = f"{text.rstrip('.')}; {quality()}"
            raise UploadRejected(text + hint)
        timed(msg.seq)
        crc = enc.crc()
        if msg.crc != crc:
            raise UploadRejected(f"the firmware stored a trajectory whose CRC {msg.crc:#06x} differs "
                                 f"from the host's {crc:#06x}: items were corrupted on the way")
        return UploadResult(traj_id, count, crc, link.now() - t_start,
                            link.stats.retries - retries0, requests, restarts)


@dataclass(frozen=True)
class Quality:
    """What the link's counters say about it over an upload: of the messages sent, how many were
    answered; of the frames received, how many were damaged; the round trip."""
    rx_frames: int = 0
    invalid: int = 0
    lost: int = 0
    rtt: tuple = ()
    sent: int = 0
    answered: int = 0

    @classmethod
    def of(cls, link) -> "Quality":
        s = link.stats
        return cls(s.rx_frames, s.invalid_frames, s.lost_frames, tuple(s.rtt))

    def since(self, before: "Quality", sent: int, answered: int) -> "Quality":
        return Quality(self.rx_frames - before.rx_frames, self.invalid - before.invalid,
                       self.lost - before.lost, self.rtt[len(before.rtt):], sent, answered)

    def text(self) -> str:
        got = self.rx_frames + self.invalid
        rtt = sorted(self.rtt)
        return (f"link quality measured: {self.answered} of {self.sent} messages sent answered "
                f"({pct(self.answered, self.sent)}), {self.invalid} of {got} frames received "
                f"damaged ({pct(self.invalid, got)}), {self.lost} lost, round trip "
                + (f"{1e3 * rtt[len(rtt) // 2]:.1f} ms median of {len(rtt)}" if rtt else "not timed"))


def pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.0f} %" if b else "n/a"


def reject_text(m, ack, count: int) -> str:
    r = ack.result
    text = result_text(m, "SCOUT_TRAJ_RESULT", r)
    if r == m.SCOUT_TRAJ_ERR_JOINT_LIMIT:
        ch = CHANNELS[ack.joint] if ack.joint < len(CHANNELS) else f"channel {ack.joint}"
        return (f"the firmware rejected waypoint {ack.seq}: joint {ch} is outside its soft limits "
                "(parameters *_Q_MIN / *_Q_MAX; see `scout-host params get '*_Q_*'`)")
    if r == m.SCOUT_TRAJ_ERR_TIME_ORDER:
        return f"the firmware rejected waypoint {ack.seq}: its time is not after the previous one's"
    if r == m.SCOUT_TRAJ_ERR_COUNT:
        return f"the firmware rejected the count {count}: {text}"
    if r == m.SCOUT_TRAJ_ERR_BUSY:
        return "the firmware is running a trajectory: stop it first (uploads are refused while RUNNING)"
    return f"the firmware rejected the upload (item {ack.seq}): {text}"
