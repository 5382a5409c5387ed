"""MAVLink 2 message signing on the host (firmware/PROTOCOL.md section 9): a key file, and a
pymavlink MAVLink object set to sign what it sends with it.

Key file: the 32-byte key as 64 hexadecimal digits on one line (`scout-host signing keygen`
writes one, mode 0600). Timestamps: pymavlink's convention, 10 us units since 2015-01-01 UTC,
taken from the wall clock when the link opens and advanced by one per frame, so every new
session's frames are newer than the last one's (the firmware refuses older ones as replays).
"""
from __future__ import annotations

import os
import re
import time
from pathlib import Path

EPOCH_2015 = 1420070400          # 2015-01-01 00:00:00 UTC
KEY_BYTES = 32


class KeyFileError(ValueError):
    """The key file is missing, unreadable or not a key."""


def load_key(path) -> bytes:
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        raise KeyFileError(f"signing key file {p} does not exist (make one with `scout-host "
                           "signing keygen FILE`)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise KeyFileError(f"signing key file {p}: cannot read it ({e})") from None
    if not re.fullmatch(r"[0-9a-fA-F]{64}", text):
        raise KeyFileError(f"signing key file {p}: expected 64 hexadecimal digits (a 32-byte key) "
                           f"on one line, found {len(text)} characters")
    key = bytes.fromhex(text)
    if key == bytes(KEY_BYTES):
        raise KeyFileError(f"signing key file {p}: the all-zero key means 'signing off', it "
                           "cannot sign (scout-host signing off turns signing off)")
    return key


def write_new_key(path) -> bytes:
    """A random key into a new file (never overwrites: a lost key locks the robot out)."""
    p = Path(path)
    key = os.urandom(KEY_BYTES)
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise KeyFileError(f"{p} exists: not overwritten (the robot may hold that key)") from None
    except OSError as e:
        raise KeyFileError(f"cannot create {p}: {e}") from None
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key


def timestamp_now() -> int:
    """The signing timestamp of this instant (10 us units since 2015)."""
    return int((time.time() - EPOCH_2015) * 100_000)


def enable(mav, key: bytes, link_id: int = 0) -> None:
    """Sign every frame `mav` sends; accept the firmware's unsigned ones (it never signs)."""
    s = mav.signing
    s.secret_key = bytes(key)
    s.link_id = link_id
    s.timestamp = max(s.timestamp, timestamp_now())
    s.sign_outgoing = True
    s.allow_unsigned_callback = lambda _mav, _msgid: True
