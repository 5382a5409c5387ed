"""The lockstep protocol's codes, read from the bridge's own header (hil_sim/bridge/protocol.h,
the one place they are written), and its replies as Python values (PROTOCOL.md)."""

from __future__ import annotations

import re
import struct
from pathlib import Path
from typing import NamedTuple

PROTOCOL_H = Path(__file__).resolve().parents[1] / "bridge" / "protocol.h"


def read_protocol_h(path: Path = PROTOCOL_H) -> dict[str, int]:
    """The lockstep codes from the bridge's own header (#define NAME value), the one place
    they are written."""
    codes = {}
    for m in re.finditer(r"^#define\s+(\w+)\s+(0x[0-9A-Fa-f]+|\d+)\b", path.read_text(), re.M):
        codes[m.group(1)] = int(m.group(2), 0)
    return codes


_P = read_protocol_h()
# message types
TICK, PEEK, QUIT, PACE, PLANT, RUN = (_P[f"MSG_{n}"] for n in ("TICK", "PEEK", "QUIT", "PACE",
                                                                "PLANT", "RUN"))
HELLO, TICK_REPLY, PEEK_REPLY, BYE, ERROR, PLANT_REPLY, RUN_REPLY = (
    _P[f"MSG_{n}"] for n in ("HELLO", "TICK_REPLY", "PEEK_REPLY", "BYE", "ERROR", "PLANT_REPLY",
                             "RUN_REPLY"))
RUN_HEAD_BYTES, RUN_RECORD, RUN_UNTIL_FRAME, TICK_REPLY_FIXED = (
    _P[n] for n in ("RUN_HEAD_BYTES", "RUN_RECORD", "RUN_UNTIL_FRAME", "TICK_REPLY_FIXED"))

PROTO_VERSION = _P["PROTO_VERSION"]
N_SERVO = _P["N_SERVO"]
N_ADC = _P["N_ADC"]
NO_RESET = _P["NO_RESET"]
MAX_TICK_CYCLES = _P["MAX_TICK_CYCLES"]
MAX_PAYLOAD = _P["MAX_PAYLOAD"]
MAX_UART_PER_TICK = MAX_PAYLOAD - _P["TICK_HEAD_BYTES"]

# servo flags
ATTACHED, PIN_HIGH, TRUNCATED, EVER = (
    _P[f"SERVO_{n}"] for n in ("ATTACHED", "PIN_HIGH", "TRUNCATED", "EVER"))
# reset kinds (reported)
RESET_WATCHDOG, RESET_EXTERNAL, RESET_OTHER, RESET_BROWN_OUT, RESET_POWER_ON, RESET_PORT_OPEN = (
    _P[f"RESET_{n}"] for n in ("WATCHDOG", "EXTERNAL", "OTHER", "BROWN_OUT", "POWER_ON",
                               "PORT_OPEN"))
# reset kinds a TICK can command (reset_at bits 24..31): the RESET pin, a watchdog time-out, a
# brown-out, a power cycle of the MCU (RAM lost), the port's DTR pulse (the Mega's auto-reset)
RESET_KINDS = {k: _P[f"INJECT_{n}"] for k, n in (("pin", "PIN"), ("watchdog", "WATCHDOG"),
                                                  ("brown-out", "BROWN_OUT"),
                                                  ("power-on", "POWER_ON"),
                                                  ("port-open", "PORT_OPEN"))}
BOARDS = ("direct", "stock")
# simavr core states (sim_avr.h)
CPU_RUNNING, CPU_SLEEPING, CPU_DONE, CPU_CRASHED = 2, 3, 6, 7

HEADER = struct.Struct("<BBH")       # every message: type, reserved, payload length
TICK_HEAD = struct.Struct("<II6HH")   # TICK before its UART bytes
_FIXED = struct.Struct("<QBBBBHHI" + "QIBB" * N_SERVO + "5I")   # head, servos, UART counters
_EVENT = struct.Struct("<QBB")
RUN_HEAD = struct.Struct("<IIIHBBdII")  # RUN before the plant's state

class BridgeError(RuntimeError):
    """The bridge refused a message, died, or stopped answering."""


class ServoReading(NamedTuple):
    last_rise: int        # cycle of the rising edge of the last complete pulse
    width_cycles: int     # its width in CPU cycles (0: no pulse yet)
    n_new: int            # pulses completed during this tick
    flags: int

    @property
    def attached(self) -> bool:
        return bool(self.flags & ATTACHED)

    @property
    def truncated(self) -> bool:
        return bool(self.flags & TRUNCATED)


class TickReply(NamedTuple):
    cycle: int
    cpu_state: int
    led: int
    lost_events: int
    servos: tuple[ServoReading, ...]
    tx_total: int
    rx_fed_total: int
    rx_dropped_total: int
    rx_pending: int
    tx_dropped_total: int
    resets: tuple[tuple[int, int, int], ...]     # (cycle, kind, MCUSR)
    markers: tuple[tuple[int, int, int], ...]    # (cycle, marker index, level)
    uart_out: bytes                              # stream mode: bytes the firmware sent
    frame_end: int = 0     # 1: in this tick the firmware ended a MAVLink frame or sent a byte
                           # outside one (what a RUN stops at: PROTOCOL.md "RUN")

    def width_us(self, i: int, f_cpu: int = 16_000_000) -> float:
        return self.servos[i].width_cycles * 1e6 / f_cpu


def parse_tick_reply(p) -> TickReply:
    f = _FIXED.unpack_from(p, 0)
    cycle, state, led, n_res, frame_end, n_mark, n_tx, lost = f[:8]
    new = tuple.__new__
    servos = (new(ServoReading, f[8:12]), new(ServoReading, f[12:16]), new(ServoReading, f[16:20]),
              new(ServoReading, f[20:24]), new(ServoReading, f[24:28]), new(ServoReading, f[28:32]))
    off = _FIXED.size
    es = _EVENT.size
    resets = tuple(_EVENT.unpack_from(p, off + es * i) for i in range(n_res)) if n_res else ()
    off += es * n_res
    markers = tuple(_EVENT.unpack_from(p, off + es * i) for i in range(n_mark)) if n_mark else ()
    off += es * n_mark
    if off + n_tx != len(p):
        raise BridgeError(f"TICK_REPLY of {len(p)} bytes, expected {off + n_tx}")
    return TickReply(cycle, state, led, lost, servos, *f[32:37], resets, markers,
                     bytes(p[off:off + n_tx]), frame_end)
