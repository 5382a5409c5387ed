"""The MAVLink link to the Scout firmware: open, identify, poll, send, commands, statistics.

It runs over a port (port.py): a serial device or the simulator's pty (a path opens a
SerialPort), or the simulator's in-process stream; every time it measures is the port's clock.
Single-threaded: every wait is a loop over `poll()`, which reads what the port has, parses it
with the generated dialect, hands every frame (both directions) to the taps (the .tlog), and
sends the host HEARTBEAT when it is due (the firmware holds a run when it misses them for
HB_TIMEOUT_MS, 500 ms by default, so the host beats at 10 Hz).

No MAVLink goes out while the board is silent: before the firmware has been heard (`connect`;
it announces itself, HEARTBEAT + SCOUT_STATUS at 1 Hz from boot, unasked) and whenever no byte
has come for several times its usual gap (a reset). Opening a Mega's port resets it, and after a
reset its stock bootloader listens ~0.9 s for an upload: a byte then makes it wait for more, and
a host that keeps sending heartbeats keeps it there for good. Meanwhile the link sends the
bootloader its "leave" message every 100 ms (bootloader.py), which starts the firmware at once;
the firmware itself skips those bytes.

Errors a user can act on are LinkError (a port that is missing, busy, not ours); a link that
dies once connected raises LinkLost, so a run can say what happened and keep its records.
"""
from __future__ import annotations

import collections
import os
from dataclasses import dataclass, field

from . import dialect
from .bootloader import LEAVE
from .errors import LinkError, LinkLost
from .framing import Framer
from .port import SerialPort

HOST_SYSID = 255                 # a ground station's system id
HOST_COMPID = 190                # MAV_COMP_ID_MISSIONPLANNER
HB_PERIOD_S = 0.1
BOOT_NUDGE_S = 0.1               # the bootloader's leave message this often while silent
SILENT_MIN_S = 0.25              # silent: no byte for 4 typical gaps, and at least this long


@dataclass
class LinkStats:
    rx_frames: int = 0
    tx_frames: int = 0
    rx_bytes: int = 0
    invalid_frames: int = 0          # bad CRC, bad prefix, bad length (pymavlink's bad_data;
                                     # the re-scan of a rejected frame's bytes adds none)
    invalid_at_connect: int = 0      # the same before the firmware was identified (stale bytes
                                     # from before the port was opened: not link errors)
    unknown_frames: int = 0          # valid frame, message id not in our dialect
    lost_frames: int = 0             # gaps in the firmware's sequence numbers
    retries: int = 0                 # resent commands, counts, items, parameter requests
    held_back: int = 0               # frames not sent because the board was silent (a reset)
    boot_nudges: int = 0             # bootloader leave messages sent while it was silent
    rtt: list = field(default_factory=list)   # s, command -> ack, request -> answer

    def as_dict(self) -> dict:
        r = sorted(self.rtt)
        return {"rx_frames": self.rx_frames, "tx_frames": self.tx_frames, "rx_bytes": self.rx_bytes,
                "invalid_frames": self.invalid_frames, "invalid_at_connect": self.invalid_at_connect,
                "unknown_frames": self.unknown_frames,
                "lost_frames": self.lost_frames, "retries": self.retries,
                "held_back": self.held_back, "boot_nudges": self.boot_nudges,
                "rtt_ms_median": round(1e3 * r[len(r) // 2], 2) if r else None,
                "rtt_ms_max": round(1e3 * r[-1], 2) if r else None, "rtt_samples": len(r)}

    def line(self) -> str:
        d = self.as_dict()
        rtt = (f"RTT median {d['rtt_ms_median']} ms, max {d['rtt_ms_max']} ms"
               if d["rtt_samples"] else "RTT n/a")
        return (f"{d['rx_frames']} frames in, {d['tx_frames']} out, {d['invalid_frames']} invalid, "
                f"{d['lost_frames']} lost, {d['retries']} retries, {rtt}")


@dataclass(frozen=True)
class Firmware:
    sysid: int
    compid: int
    status: object          # the first SCOUT_STATUS
    open_to_boot_s: float | None = None   # the firmware booted this long after the port
                                          # opened: the open reset the board (None: it did not)


class Link:
    """One open port speaking the Scout dialect.

    port: a path (a serial device or the simulator's pty, opened as a SerialPort at `baud`) or
    a port object (port.py). nonce: the first command's nonce is this + 1 (default random, so a
    restarted host does not repeat the last one's; a fixed one makes a simulated run repeat
    byte for byte). `heartbeats = False` stops the host's heartbeat (a link-loss test)."""

    def __init__(self, port, baud: int = 115200, *, hb_period: float = HB_PERIOD_S,
                 sign_key: bytes | None = None, boot_nudge: bool = True, nonce: int | None = None):
        self.mavlink = dialect.load()
        self.baud = baud
        self.stats = LinkStats()
        self.taps = []                     # callables tap(direction 'rx'|'tx', frame bytes)
        self.listeners = []                # callables listener(msg) for every received message
        self.hb_period = hb_period
        self.heartbeats = True
        self._next_hb = 0.0
        self.boot_nudge = boot_nudge       # send the bootloader's leave message while silent
        self._next_nudge = 0.0
        self._rx_gaps = collections.deque(maxlen=32)   # s between reads that brought bytes
        self._seq = {}
        self._nonce = int.from_bytes(os.urandom(2), "little") if nonce is None else nonce
        self.target = None                 # Firmware once identified
        self.last_fw_hb = None
        self.last_fw_rx = None             # any valid frame from the firmware (it is alive)
        self.closed = False
        self.port = SerialPort(port, baud) if isinstance(port, (str, os.PathLike)) else port
        self.last_rx = self.opened_at = self.port.now()
        self.mav = self.mavlink.MAVLink(self._Writer(self), HOST_SYSID, HOST_COMPID)
        self.framer = Framer(self.mav, self.mavlink)   # pymavlink's parser, resynchronised
        self.signing = sign_key is not None    # every frame we send signed (section 9)
        if sign_key is not None:
            from .signing import enable
            enable(self.mav, sign_key)
        try:
            self.port.reset_input_buffer()   # bytes nobody read while we were away are stale
        except Exception:
            pass

    class _Writer:
        def __init__(self, link):
            self.link = link

        def write(self, buf: bytes) -> None:
            self.link._write(bytes(buf))

    def now(self) -> float:
        """The port's clock (wall-clock or simulated seconds)."""
        return self.port.now()

    # -- bytes ---------------------------------------------------------------------------
    def silent(self, now: float | None = None) -> bool:
        """Nothing heard yet, or no byte for several usual gaps: the board may be in reset or
        in its bootloader, where MAVLink must not go."""
        if self.target is None:
            return True
        now = self.now() if now is None else now
        if now - self.last_rx <= SILENT_MIN_S:     # the usual case, without the median
            return False
        gaps = sorted(self._rx_gaps)
        typical = gaps[len(gaps) // 2] if gaps else 0.0
        return now - self.last_rx > max(SILENT_MIN_S, 4.0 * typical)

    def _write(self, buf: bytes) -> None:
        if self.silent():
            self.stats.held_back += 1
            return
        self._write_raw(buf)
        self.stats.tx_frames += 1
        for tap in self.taps:
            tap("tx", buf)

    def _write_raw(self, buf: bytes) -> None:
        if self.closed:
            raise LinkLost("the link is closed")
        self.port.write(buf)

    def _read(self, timeout: float) -> bytes:
        if self.closed:
            raise LinkLost("the link is closed")
        return self.port.recv(max(0.0, timeout))

    # -- messages ------------------------------------------------------------------------
    def send(self, msg) -> None:
        self.mav.send(msg)

    def heartbeat(self) -> None:
        m = self.mavlink
        self.send(m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0,
                                              m.MAV_STATE_ACTIVE, 3))
        self._next_hb = self.now() + self.hb_period

    def poll(self, timeout: float = 0.02) -> list:
        """Read, parse, record; beat when due (once the firmware is identified). Returns the good
        messages received."""
        now = self.now()
        if self.silent(now):
            if self.boot_nudge and now >= self._next_nudge:
                self._write_raw(LEAVE)
                self.stats.boot_nudges += 1
                self._next_nudge = now + BOOT_NUDGE_S
            wait = min(timeout, max(0.0, self._next_nudge - now)) if self.boot_nudge else timeout
        elif self.heartbeats:
            if now >= self._next_hb:
                self.heartbeat()
            wait = min(timeout, max(0.0, self._next_hb - now))
        else:
            wait = timeout
        data = self._read(wait)
        if not data:
            return []
        self.stats.rx_bytes += len(data)
        t = self.now()
        self._rx_gaps.append(t - self.last_rx)
        self.last_rx = t
        out = []
        for msg in self.framer.feed(data):
            t = msg.get_type()
            if t == "BAD_DATA":
                self.stats.invalid_frames += 1
                continue
            if t.startswith("UNKNOWN"):
                self.stats.unknown_frames += 1
                continue
            self.stats.rx_frames += 1
            buf = bytes(msg.get_msgbuf())
            for tap in self.taps:
                tap("rx", buf)
            self._track_seq(msg)
            if self.target and msg.get_srcSystem() == self.target.sysid:
                # any valid frame proves the firmware alive: on a noisy link its 1 Hz heartbeat
                # alone can be lost twice in a row while its 20 Hz telemetry gets through
                self.last_fw_rx = self.last_rx
                if t == "HEARTBEAT":
                    self.last_fw_hb = self.last_rx
            for listener in self.listeners:
                listener(msg)
            out.append(msg)
        return out

    def _track_seq(self, msg) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        last = self._seq.get(key)
        if last is not None:
            gap = (seq - last - 1) % 256
            if gap < 128:                 # a large jump backwards is a restart, not loss
                self.stats.lost_frames += gap
        self._seq[key] = seq

    def wait_for(self, pred, timeout: float):
        """First received message with pred(msg) true within timeout s, else None."""
        deadline = self.now() + timeout
        while True:
            for msg in self.poll(min(0.05, max(0.0, deadline - self.now()))):
                if pred(msg):
                    return msg
            if self.now() >= deadline:
                return None

    def pump(self, seconds: float) -> None:
        deadline = self.now() + seconds
        while self.now() < deadline:
            self.poll(min(0.05, deadline - self.now()))

    # -- identification ------------------------------------------------------------------
    def connect(self, timeout: float = 5.0) -> Firmware:
        """Wait for the Scout firmware, sending nothing: a HEARTBEAT and a SCOUT_STATUS (our
        dialect, its CRC_EXTRA checked) from the same system. Raises LinkError saying what was
        seen."""
        hb = {}
        deadline = self.now() + timeout
        while self.now() < deadline:
            for msg in self.poll(0.05):
                t = msg.get_type()
                key = (msg.get_srcSystem(), msg.get_srcComponent())
                if t == "HEARTBEAT":
                    hb[key] = msg
                elif t == "SCOUT_STATUS" and key in hb:
                    # the firmware's clock against ours: booted after the open means the open
                    # reset it (the Mega's DTR auto-reset); the frame is at most ~1 ms old
                    since_open = self.last_rx - self.opened_at
                    booted = since_open - msg.time_boot_ms / 1000.0
                    self.target = Firmware(key[0], key[1], msg,
                                           booted if booted > -0.05 else None)
                    self.last_fw_hb = self.last_fw_rx = self.now()
                    self.stats.invalid_at_connect = self.stats.invalid_frames
                    self.stats.invalid_frames = 0
                    return self.target
        s = self.stats
        if s.rx_bytes == 0:
            why = "nothing was received (wrong port, board not powered, or no firmware running)"
        elif s.rx_frames == 0:
            why = (f"{s.rx_bytes} bytes but no valid MAVLink frame ({s.invalid_frames} invalid): "
                   f"not MAVLink, or not at {self.baud} baud")
        elif hb and s.invalid_frames > s.rx_frames:
            why = (f"MAVLink HEARTBEATs from {sorted(hb)} but no SCOUT_STATUS, and more invalid "
                   f"frames ({s.invalid_frames}) than valid ones ({s.rx_frames}): the link is "
                   "corrupting frames (cable, radio, baud rate?)")
        elif hb:
            why = (f"MAVLink HEARTBEATs from {sorted(hb)} but no SCOUT_STATUS "
                   f"({s.invalid_frames} frames with a bad CRC): another MAVLink device, or "
                   "firmware built from another dialect (reflash: make flash PORT=...)")
        else:
            why = f"{s.rx_frames} MAVLink frames but no HEARTBEAT"
        raise LinkError(f"no Scout firmware on {self.port.name} within {timeout:g} s: {why}")

    def auth_hint(self) -> str:
        """Why a protected command may have been refused: the firmware wants signed frames."""
        st = self.target.status if self.target else None
        if st is None or not getattr(st, "signing", 0):
            return ""
        if getattr(st, "signing", 0) == 2:
            return (" (the firmware's signing key record is unreadable: it refuses every "
                    "protected frame until EEPROM 0x200..0x27F is erased, firmware/PROTOCOL.md 9)")
        if not self.signing:
            return (" (the firmware has a signing key and takes commands only signed with it: "
                    "pass --sign-key FILE)")
        return " (the firmware has a signing key: is --sign-key the key it holds?)"

    def firmware_silent_for(self) -> float:
        return self.now() - (self.last_fw_rx or self.last_rx)

    # -- commands ------------------------------------------------------------------------
    def command(self, cmd: int, traj_id: int = 0, timeout: float = 0.5, retries: int = 4):
        """SCOUT_COMMAND until its SCOUT_COMMAND_ACK (matched by command and nonce)."""
        m = self.mavlink
        self._nonce = (self._nonce + 1) & 0xFFFF
        nonce = self._nonce
        msg = m.MAVLink_scout_command_message(self.target.sysid, self.target.compid, cmd, nonce,
                                              traj_id)
        for attempt in range(retries + 1):
            if attempt:
                self.stats.retries += 1
            t0 = self.now()
            self.send(msg)
            ack = self.wait_for(lambda a: a.get_type() == "SCOUT_COMMAND_ACK" and a.command == cmd
                                and a.nonce == nonce, timeout)
            if ack is not None:
                if not attempt:    # Karn's rule: an answer after a resend may be to either copy
                    self.stats.rtt.append(self.now() - t0)
                return ack
        raise LinkLost(f"no acknowledgement of {command_name(m, cmd)} after {retries + 1} tries "
                       f"({timeout:g} s each)")

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self.port.close()
            except Exception:
                pass


def command_name(m, cmd: int) -> str:
    e = m.enums["SCOUT_CMD"].get(cmd)
    return e.name.replace("SCOUT_CMD_", "") if e else str(cmd)


def result_text(m, enum: str, value: int) -> str:
    e = m.enums[enum].get(value)
    return e.description if e else f"code {value}"


def reset_cause_text(m, cause: int) -> str:
    """SCOUT_STATUS.reset_cause in words (the dialect's SCOUT_RESET_CAUSE bits)."""
    names = {e.name: v for v, e in m.enums["SCOUT_RESET_CAUSE"].items()
             if v and not e.name.endswith("_ENUM_END")}
    bit = {n.replace("SCOUT_RESET_", ""): v for n, v in names.items()}
    via = " (the stock bootloader ran first and cleared the chip's flags: inferred)" \
        if cause & bit["BOOTLOADER"] else ""
    if cause & bit["BOOTLOADER"] and cause & bit["EXTERNAL"] and cause & bit["BROWN_OUT"]:
        what = "the reset pin, the port's DTR auto-reset or a brown-out"
    else:
        what = " + ".join(n.lower().replace("_", "-") for n, v in bit.items()
                          if cause & v and n != "BOOTLOADER") or "unknown"
    return f"{what}{via}"

