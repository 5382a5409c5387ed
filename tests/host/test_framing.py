"""The host link's receive side (scout_host.link.framing): after a damaged frame the parser finds
the next frame in the bytes the damaged one took. Frames are packed here by pymavlink with the
generated dialect; what must come out is the list packed, less the damaged frame."""
import random

import pytest

from scout_host.link import dialect
from scout_host.link.framing import Framer
from linkfaults import damage

pytestmark = pytest.mark.usefixtures("dialect_built")


@pytest.fixture(scope="module")
def m():
    return dialect.load()


def packer(m):
    return m.MAVLink(None, srcSystem=1, srcComponent=1)


def framer(m):
    return Framer(m.MAVLink(None, srcSystem=255, srcComponent=190), m)


def frames(m, n, seed=0):
    """n frames of the kinds the firmware sends, with varied lengths and contents."""
    rng = random.Random(seed)
    mav = packer(m)
    out = []
    for k in range(n):
        kind = k % 4
        if kind == 0:
            msg = m.MAVLink_heartbeat_message(0, 0, 1, rng.randrange(6), 3, 3)
        elif kind == 1:
            msg = m.MAVLink_scout_traj_request_message(255, 190, rng.randrange(1, 65535),
                                                       rng.randrange(64))
        elif kind == 2:
            msg = m.MAVLink_scout_traj_ack_message(255, 190, rng.randrange(1, 65535), 0,
                                                   rng.randrange(64), 255,
                                                   rng.randrange(65536))
        else:
            msg = m.MAVLink_statustext_message(6, b"Scout: " + bytes(rng.choices(
                b"abcdefgh", k=rng.randrange(1, 30))), 0, 0)
        mav.seq = k                              # every frame unique
        out.append(bytes(msg.pack(mav)))
    return out


def rejected(x):
    return x.get_type() == "BAD_DATA" or x.get_type().startswith("UNKNOWN")


def good(msgs):
    return [bytes(x.get_msgbuf()) for x in msgs if not rejected(x)]


def bad(msgs):
    """Rejected frames (a damaged message id makes an UNKNOWN_ one)."""
    return [x for x in msgs if rejected(x)]


def test_a_good_frame_after_a_damaged_one_comes_through(m):
    a, b, c = frames(m, 3)
    damaged = b[:7] + b[8:]                      # one byte of b lost: b takes c's start byte
    got = framer(m).feed(a + damaged + c)
    assert good(got) == [a, c]
    assert len(bad(got)) == 1                    # b, counted once (not its re-scanned bytes)
    # what pymavlink alone makes of it: b swallows c's start byte, c is lost with it
    mav = m.MAVLink(None)
    mav.robust_parsing = True
    assert good(mav.parse_buffer(a + damaged + c)) == [a]


def test_a_length_raised_within_its_message_takes_frames_along_and_gives_them_back(m):
    mav = packer(m)
    text = bytes(m.MAVLink_statustext_message(6, b"hi", 0, 0).pack(mav))
    assert text[1] < 40                          # trailing zeros cut: the length can grow
    hb = [bytes(m.MAVLink_heartbeat_message(0, 0, 1, k, 3, 3).pack(mav)) for k in range(3)]
    damaged = text[:1] + bytes([40]) + text[2:]  # 40 + 12 bytes: the next two frames and more
    f = framer(m)
    got = f.feed(damaged + hb[0] + hb[1] + hb[2])
    assert good(got) == hb and len(bad(got)) == 1
    assert f.resynced >= 2


def test_a_length_no_frame_of_its_id_can_have_is_rejected_at_its_header(m):
    a, c = frames(m, 2, seed=3)[0], frames(m, 2, seed=3)[1]
    hb = bytes(m.MAVLink_heartbeat_message(0, 0, 1, 2, 3, 3).pack(packer(m)))
    damaged = hb[:1] + bytes([hb[1] + 20]) + hb[2:]   # HEARTBEAT's payload is 9 bytes at most
    f = framer(m)
    got = f.feed(a + damaged + c)                     # nothing after c: c must not wait for more
    assert good(got) == [a, c] and len(bad(got)) == 1


def test_byte_at_a_time_gives_what_the_whole_buffer_gives(m):
    fs = frames(m, 12, seed=7)
    stream = bytearray(b"".join(fs))
    del stream[len(fs[0]) + 3]                        # frame 1 loses a byte
    stream[sum(map(len, fs[:5])) + 1] ^= 0x10         # frame 5's length byte hit
    whole = good(framer(m).feed(bytes(stream)))
    f = framer(m)
    single = [x for b in stream for x in good(f.feed(bytes([b])))]
    assert whole == single == [x for k, x in enumerate(fs) if k not in (1, 5)]


@pytest.mark.parametrize("seed", range(200))
def test_one_damaged_byte_costs_at_most_its_own_frame(m, seed):
    """Each of a few frames in a stream gets one fault (drop, flip, duplicate, swap with its
    neighbour); every frame not hit arrives, in order, and nothing else does."""
    rng = random.Random(seed)
    fs = frames(m, 16, seed=seed)
    hit = sorted(rng.sample(range(16), 4))
    out = bytearray()
    for k, fr in enumerate(fs):
        out += damage(fr, rng) if k in hit else fr
    got = good(framer(m).feed(bytes(out)))
    intact = [x for k, x in enumerate(fs) if k not in hit]
    assert [x for x in got if x in intact] == intact
    assert all(x in fs for x in got)             # a hit frame may survive (a swap of equal bytes)
