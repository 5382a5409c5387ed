"""Key sources of the jog loop: the terminal in raw mode, or a script (benches and tests).

A source has `read(now) -> list of key names` (non-blocking) and is a context manager. Keys are
named, not raw bytes, so a script says "x+" where the terminal sends "d" or an arrow's escape
sequence. The terminal's own auto-repeat is what makes a held key repeat (raw mode cannot see
a release); the jog loop bounds how far a held key can run ahead (jog/loop.py).
"""
from __future__ import annotations

import os
import select
import sys

# key name -> (unit direction in the world frame, help text)
MOTIONS = {"x+": ((1, 0, 0), "d or Right"), "x-": ((-1, 0, 0), "a or Left"),
           "y+": ((0, 1, 0), "w or Up"), "y-": ((0, -1, 0), "s or Down"),
           "z+": ((0, 0, 1), "r or Page Up"), "z-": ((0, 0, -1), "f or Page Down")}
COMMANDS = {"finer": "- (halve the step)", "coarser": "+ (double the step)",
            "stop": "space (drop the steps not yet sent)", "help": "h or ?", "quit": "q or Ctrl-C"}

BYTES = {b"d": "x+", b"a": "x-", b"w": "y+", b"s": "y-", b"r": "z+", b"f": "z-",
         b"\x1b[C": "x+", b"\x1b[D": "x-", b"\x1b[A": "y+", b"\x1b[B": "y-",
         b"\x1b[5~": "z+", b"\x1b[6~": "z-", b"-": "finer", b"+": "coarser", b"=": "coarser",
         b" ": "stop", b"h": "help", b"?": "help", b"q": "quit", b"Q": "quit", b"\x03": "quit",
         b"\x04": "quit"}


def key_help() -> str:
    rows = [f"  {name:<8} {how}" for name, (_, how) in MOTIONS.items()]
    rows += [f"  {name:<8} {how}" for name, how in COMMANDS.items()]
    return "keys (world frame of the robot's description; x forward, y left, z up):\n" + \
        "\n".join(rows)


def decode(buf: bytes) -> tuple[list, bytes]:
    """Key names in buf and the bytes of an escape sequence not yet complete. Unknown bytes are
    dropped (a key without a meaning does nothing)."""
    out = []
    i = 0
    while i < len(buf):
        if buf[i:i + 1] == b"\x1b":
            seq = next((s for s in BYTES if s.startswith(b"\x1b") and buf.startswith(s, i)), None)
            if seq is not None:
                out.append(BYTES[seq])
                i += len(seq)
                continue
            rest = buf[i:]
            if any(s.startswith(rest) for s in BYTES if s.startswith(b"\x1b")):
                return out, rest                       # wait for the rest of the sequence
            i += 1
            while i < len(buf) and 0x20 <= buf[i] < 0x40:   # skip an unknown sequence's body
                i += 1
            i += 1 if i < len(buf) and buf[i:i + 1] != b"\x1b" else 0
            continue
        name = BYTES.get(buf[i:i + 1])
        if name is not None:
            out.append(name)
        i += 1
    return out, b""


class TerminalKeys:
    """stdin in raw mode (no line buffering, no echo; signals kept so Ctrl-C still interrupts),
    restored on exit whatever happens."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdin
        self.fd = None
        self.saved = None
        self.pending = b""

    def __enter__(self) -> "TerminalKeys":
        import termios
        fd = self.stream.fileno()
        if not os.isatty(fd):
            raise OSError("scout-host jog reads keys from a terminal: stdin is not a tty")
        self.fd = fd
        self.saved = termios.tcgetattr(fd)
        mode = termios.tcgetattr(fd)
        mode[0] &= ~(termios.IXON | termios.ICRNL | termios.INLCR)        # iflag
        mode[3] &= ~(termios.ICANON | termios.ECHO | termios.IEXTEN)      # lflag (ISIG kept)
        mode[6][termios.VMIN] = 0
        mode[6][termios.VTIME] = 0
        termios.tcsetattr(fd, termios.TCSANOW, mode)
        return self

    def read(self, now: float) -> list:
        keys = []
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64)
            if not data:
                break
            k, self.pending = decode(self.pending + data)
            keys += k
        return keys

    def __exit__(self, *exc) -> None:
        if self.saved is not None:
            import termios
            termios.tcsetattr(self.fd, termios.TCSAFLUSH, self.saved)
            self.saved = None


class ScriptedKeys:
    """Keys at given times of the jog loop's clock: [(t_s, name), ...] with t from the first
    read. `pressed` records (name, clock time it was delivered) for latency measurements."""

    def __init__(self, script):
        self.script = sorted((float(t), str(k)) for t, k in script)
        for _, k in self.script:
            if k not in MOTIONS and k not in COMMANDS:
                raise ValueError(f"scripted key {k!r}: not one of "
                                 f"{', '.join(list(MOTIONS) + list(COMMANDS))}")
        self.t0 = None
        self.i = 0
        self.pressed = []

    def __enter__(self) -> "ScriptedKeys":
        return self

    def __exit__(self, *exc) -> None:
        pass

    @property
    def finished(self) -> bool:
        return self.i >= len(self.script)

    def read(self, now: float) -> list:
        if self.t0 is None:
            self.t0 = now
        out = []
        while self.i < len(self.script) and self.script[self.i][0] <= now - self.t0:
            out.append(self.script[self.i][1])
            self.pressed.append((self.script[self.i][1], now))
            self.i += 1
        return out
