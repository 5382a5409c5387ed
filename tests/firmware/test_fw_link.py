"""The firmware's receive side on the host (core/link.c through app_rx_byte): after a damaged
frame the parser finds the next frame in the bytes the damaged one took. The host's frames are
packed by pymavlink; each command carries its own nonce, so the acknowledgements say exactly
which frames the firmware took: all but the damaged ones."""
import random

import pytest

from fwtest import NCH
from linkfaults import damage

ATTACH, RESET_STATS = 5, 8
STX = 0xFD


def command(fw, nonce, signed=False):
    fw.host.seq = nonce & 0xFF                  # every frame unique
    return bytes(fw.m.MAVLink_scout_command_message(1, 1, ATTACH, nonce, 0).pack(fw.host))


def acked(fw, ms=20):
    fw.step(ms)
    return [a.nonce for a in fw.take("SCOUT_COMMAND_ACK")]


def test_a_good_frame_after_a_damaged_one_is_taken(fw):
    a, b, c = (command(fw, n) for n in (1, 2, 3))
    # b loses a byte of its payload: it takes c's start byte as its last CRC byte
    fw.send_bytes(a + b[:12] + b[13:] + c)
    assert acked(fw) == [1, 3]
    fw.step(1000)
    assert fw.take("SCOUT_STATUS")[-1].rx_bad >= 1


def test_a_length_raised_gives_back_the_frames_it_took(fw):
    """A HEARTBEAT (9 payload bytes) whose length byte reads 40 takes 52 bytes: the command after
    it whole and the start of the next. Both are found when its CRC fails (the first one acted
    on while the scan goes on)."""
    hb = bytearray(fw.m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(fw.host))
    hb[1] = 40
    cmds = [command(fw, n) for n in (10, 11, 12)]
    assert len(hb) + len(cmds[0]) < 12 + 40 < len(hb) + len(cmds[0]) + len(cmds[1])
    fw.send_bytes(bytes(hb) + b"".join(cmds))
    assert acked(fw) == [10, 11, 12]


def test_a_damaged_length_over_the_limit_costs_nothing_after_it(fw):
    a = bytearray(command(fw, 20))
    a[1] = 43                                    # longer than any frame the firmware takes
    fw.send_bytes(bytes(a) + command(fw, 21))
    assert acked(fw) == [21]


def test_a_frame_made_to_look_signed_gives_back_what_its_signature_took(fw):
    """The signed flag set by a hit: the parser would wait for 13 signature bytes after the CRC
    (the next frame's first 13); the CRC fails first and the scan goes on from there."""
    a = bytearray(command(fw, 30))
    a[2] |= 0x01
    fw.send_bytes(bytes(a) + command(fw, 31) + command(fw, 32))
    assert acked(fw) == [31, 32]


def test_byte_by_byte_across_calls_and_a_damaged_frame_at_the_end(fw):
    """The frame under way when the damage shows began in earlier calls (its bytes are in the
    parser's buffer, not in the call's copy): they are scanned again all the same."""
    a, b, c = (command(fw, n) for n in (40, 41, 42))
    stream = a + b[:-1] + c                      # b's last CRC byte lost
    for x in stream:
        fw.send_bytes(bytes([x]))
    assert acked(fw) == [40, 42]


@pytest.mark.parametrize("seed", range(30))
def test_one_damaged_byte_costs_at_most_its_own_frame(fw, seed):
    """A stream of commands (with heartbeats and parameter reads between), a few of them hit
    once each (a byte dropped, flipped, doubled, or swapped with the next); every command not
    hit is acknowledged, in order."""
    rng = random.Random(seed)
    nonces = list(range(100 + 20 * seed, 116 + 20 * seed))
    hit = set(rng.sample(nonces, 4))
    chunks = []
    for n in nonces:
        fr = command(fw, n)
        chunks.append(damage(fr, rng) if n in hit else bytes(fr))
        if rng.random() < 0.3:
            chunks.append(bytes(fw.m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(fw.host)))
    got = []
    for ch in chunks:                            # a few frames at a time: the acks fit the
        fw.send_bytes(ch)                        # transmit buffer
        got += acked(fw, 2)
    got += acked(fw, 20)
    intact = [n for n in nonces if n not in hit]
    assert [n for n in got if n in intact] == intact
    assert set(got) <= set(nonces)


def test_the_copy_scanned_again_is_bounded_by_the_longest_frame(fw):
    """Start bytes and short plausible lengths everywhere (the worst case for the re-scan): the
    firmware takes the good command after them, and nothing in between."""
    junk = bytes([STX, 5, 0, 0, 0, 1, 1, 0, 0, 0] * 6)
    fw.send_bytes(junk + command(fw, 50))
    fw.send_bytes(bytes([STX, 42, 1]) + bytes(range(60)) + command(fw, 51))
    assert acked(fw) == [50, 51]
    assert NCH == 6
