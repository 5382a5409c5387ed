"""Received bytes -> MAVLink messages: pymavlink's parser with resynchronisation after a frame it
rejects.

pymavlink takes a frame's length from its header and consumes that many bytes before it checks
the CRC, so a damaged frame takes the start of the frame after it along (a byte dropped, or a
length byte hit, swallows the next start byte), and that one is lost too. Here, when a frame is
rejected (bad CRC, bad signature, flags this MAVLink lacks, a message id the dialect lacks,
or a length its message cannot have), the bytes after its start byte go back in front of the unread ones and are
scanned again for the next start byte: one damaged byte costs one frame, as on the firmware's
side (firmware/src/core/link.c).

pymavlink still does all the decoding (CRC_EXTRA, signing, the message classes); this only
decides where the next frame may start. A header that cannot be one of ours (see
_impossible_header) is rejected as soon as it is in, so that a frame hit in its header does not
hold the frames behind it until as many bytes as its length says have come.
"""
from __future__ import annotations

STX_V1, STX_V2 = 0xFE, 0xFD
HEADER_V1, HEADER_V2 = 6, 10
IFLAG_SIGNED = 0x01


class Framer:
    """`feed(bytes)` returns what pymavlink made of them: messages, BAD_DATA for each frame
    rejected (`.data` its bytes) and for each run of bytes outside any frame, UNKNOWN_* for
    frames of message ids the dialect lacks. In the re-scan of a rejected frame's bytes, the
    runs between frames and the candidates rejected at their header (start bytes in its
    payload, mostly) are not returned: they belong to the frame already counted; a frame
    rejected there by its CRC (the next frame, damaged too) is."""

    def __init__(self, mav, mavlink):
        self.mav = mav                      # a MAVLink instance of the generated module
        self.mav.robust_parsing = True
        self._bad_data = mavlink.MAVLink_bad_data
        self._unknown = mavlink.MAVLink_unknown
        self._max_len = {mid: cls.unpacker.size for mid, cls in mavlink.mavlink_map.items()}
        self._rescan = 0                    # bytes at the front of the unread ones: re-scanned
        self.rejected = 0                   # frames rejected (re-scanned candidates included)
        self.resynced = 0                   # good frames found in re-scanned bytes

    def feed(self, data: bytes) -> list:
        mav = self.mav
        out = []
        if data:
            mav.buf.extend(data)
            mav.total_bytes_received += len(data)
        while True:
            rescanned = self._rescan > 0
            early = self._impossible_header()
            if early is not None:
                m, n = early
                mav.buf_index += 1                  # its start byte; the rest is scanned again
                mav.expected_length = HEADER_V1 + 2
                self._rejected(n)
            else:
                start = mav.buf_index
                m = mav.parse_char(b"")
                if m is None:
                    break
                t = m.get_type()
                if t == "BAD_DATA" and m.reason == "Bad prefix":
                    self._rescan = max(0, self._rescan - (mav.buf_index - start))
                elif t == "BAD_DATA" or t.startswith("UNKNOWN"):
                    # consumed whole (pymavlink may have emptied its buffer): put back all but
                    # the start byte
                    mav.buf = bytearray(m.data[1:]) + mav.buf[mav.buf_index:]
                    mav.buf_index = 0
                    mav.expected_length = HEADER_V1 + 2
                    self._rejected(len(m.data))
                    out.append(m)                   # a frame whose header was plausible
                    continue
                else:
                    self._rescan = max(0, self._rescan - len(m.get_msgbuf()))
                    self.resynced += rescanned
                    out.append(m)
                    continue
            if not rescanned:
                out.append(m)
        return out

    def _rejected(self, n: int) -> None:
        """A candidate frame of n bytes rejected at the read position, its start byte dropped:
        the other n - 1 are re-scanned (and a re-scan region reaching beyond them goes on)."""
        self.rejected += 1
        self._rescan = max(n - 1, self._rescan - 1)

    def _impossible_header(self):
        """(BAD_DATA or UNKNOWN_ message, header bytes) if the frame at the read position cannot
        be one of ours, as soon as its header shows it: flags this MAVLink lacks, a message id
        the dialect lacks (no CRC_EXTRA to check it by), a length longer than its message's
        payload. pymavlink would wait for as many bytes as the length says first."""
        mav = self.mav
        buf, i = mav.buf, mav.buf_index
        n = len(buf) - i
        if n < 3 or buf[i] not in (STX_V1, STX_V2):
            return None
        if buf[i] == STX_V2:
            if buf[i + 2] & ~IFLAG_SIGNED:
                return self._bad_data(bytes(buf[i:i + 3]), "unknown incompat_flags"), 3
            if n < HEADER_V2:
                return None
            msgid, hdr = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16), HEADER_V2
        else:
            if n < HEADER_V1:
                return None
            msgid, hdr = buf[i + 5], HEADER_V1
        header = bytes(buf[i:i + hdr])
        longest = self._max_len.get(msgid)
        if longest is None:
            return self._unknown(msgid, header), hdr
        if buf[i + 1] > longest:
            return self._bad_data(header, "length too long for its message id"), hdr
        return None
