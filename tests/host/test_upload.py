"""scout_host.link's trajectory upload against a scripted firmware (fakefw.py): the handshake of
firmware/PROTOCOL.md section 5 with its CRC, what the host resends and when, the restarts after
the firmware gives up, refusals; and the CRC itself against a bit-by-bit CRC-16/MCRF4XX."""
import numpy as np
import pytest

from fakefw import FakeFirmware, crc_of, first, of_type
from scout_host.link import Link, LinkLost, UploadRejected, Waypoints, upload, wire_crc

pytestmark = pytest.mark.usefixtures("dialect_built")


def mcrf4xx(data: bytes) -> int:
    """CRC-16/MCRF4XX bit by bit: reflected polynomial 0x8408, init 0xFFFF, no final xor."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
    return crc


def items(n=20, seed=0):
    rng = np.random.default_rng(seed)
    return tuple((100 + 150 * k, tuple(int(v) for v in rng.integers(-15000, 15000, 6)),
                  tuple(int(v) for v in rng.integers(-127, 128, 6))) for k in range(n))


def connected(**kw):
    fw = FakeFirmware(**kw)
    link = Link(fw, nonce=0)
    link.connect(2.0)
    return fw, link


def sends(fw, typ="SCOUT_TRAJ_ITEM"):
    return [(t, x) for t, x in fw.sent_by_host(typ)]


def test_the_crc_is_crc16_mcrf4xx_over_the_packed_items():
    assert mcrf4xx(b"123456789") == 0x6F91                  # the catalogued check value
    wp = items(7)
    raw = b"".join(t.to_bytes(2, "little") + b"".join((v & 0xFFFF).to_bytes(2, "little") for v in q)
                   + bytes(v & 0xFF for v in ff) for t, q, ff in wp)
    assert len(raw) == 7 * 20
    assert wire_crc(wp) == mcrf4xx(raw) == Waypoints(wp).crc()
    from scout_host.plan.planner import Encoded
    enc = Encoded(np.array([t for t, _, _ in wp]), np.array([q for _, q, _ in wp]),
                  np.array([f for _, _, f in wp]), 0.01)
    assert enc.crc() == wire_crc(wp)                        # the planner's form, the same bytes


def test_the_handshake_item_by_item_on_request():
    fw, link = connected()
    wp = items(20)
    res = upload(link, Waypoints(wp, ff_scale=0.01), traj_id=42)
    counts = sends(fw, "SCOUT_TRAJ_COUNT")
    assert [(x.traj_id, x.count, round(x.ff_scale, 6)) for _, x in counts] == [(42, 20, 0.01)]
    sent = sends(fw)
    assert [x.seq for _, x in sent] == list(range(20))       # each once, in order, none unasked
    assert [(x.t_ms, tuple(x.q), tuple(x.ff)) for _, x in sent] == list(wp)
    assert fw.uploads[42] == list(wp)
    assert res.crc == crc_of(wp) and res.count == 20 and res.traj_id == 42
    assert (res.requests, res.retries, res.restarts) == (20, 0, 0)
    # every item went out as soon as its request arrived: one round trip each
    assert res.seconds == pytest.approx(21 * fw.latency, abs=0.02)


@pytest.mark.parametrize("latency, wait, lost", [(0.003, 0.05, 1), (0.02, 0.08, 1),
                                                 (0.15, 0.5, 2)])
def test_a_lost_request_costs_one_resend_after_a_few_round_trips(latency, wait, lost):
    """The resend waits 4 median round trips of this link, at least 50 ms, at most 500 ms. (At
    0.15 s the firmware's own re-request 250 ms after it asked would come first: it is lost too.)"""
    fw, link = connected(latency=latency)
    fw.drop_tx = first(lost, lambda x: x.get_type() == "SCOUT_TRAJ_REQUEST" and x.seq == 6)
    res = upload(link, Waypoints(items(10)), traj_id=3)
    fives = [t for t, x in sends(fw) if x.seq == 5]
    assert len(fives) == 3 and res.retries == 1          # a resend goes as two copies
    assert fives[1] - fives[0] == pytest.approx(wait, abs=0.002) and fives[2] == fives[1]
    # both copies answered: the second request for item 6 is not answered again (else every
    # later item would go twice, and each resend would double that)
    assert [x.seq for _, x in sends(fw) if x.seq > 5] == [6, 7, 8, 9]
    assert res.crc == crc_of(fw.uploads[3])


def test_a_lost_count_is_resent_after_the_firmwares_re_request_period():
    """No round trip timed yet: the host waits as long as the firmware does before it asks
    again for an item (250 ms)."""
    fw, link = connected()
    fw.drop_rx = first(1, of_type("SCOUT_TRAJ_COUNT"))
    res = upload(link, Waypoints(items(4)), traj_id=4)
    counts = [t for t, _ in sends(fw, "SCOUT_TRAJ_COUNT")]
    assert len(counts) == 3 and counts[1] - counts[0] == pytest.approx(0.25, abs=0.002)
    assert res.retries == 1 and fw.uploads[4] == list(items(4))


def test_a_lost_final_ack_is_recovered_by_resending_the_last_item():
    fw, link = connected()
    fw.drop_tx = first(1, lambda x: x.get_type() == "SCOUT_TRAJ_ACK")
    res = upload(link, Waypoints(items(5)), traj_id=5)
    assert [x.seq for _, x in sends(fw)] == [0, 1, 2, 3, 4, 4, 4]
    assert res.crc == crc_of(items(5)) and res.retries == 1


def test_after_the_firmware_gives_up_the_host_starts_again_from_count():
    """Item 3 lost for 4 s: the firmware re-requests it every 250 ms, 12 times, then answers
    ERR_TIMEOUT (its trajectory unchanged); the host uploads again from COUNT."""
    fw, link = connected()
    t0 = fw.t
    fw.drop_rx = lambda x: x.get_type() == "SCOUT_TRAJ_ITEM" and x.seq == 3 and fw.t < t0 + 4.0
    res = upload(link, Waypoints(items(6)), traj_id=6)
    counts = [t for t, _ in sends(fw, "SCOUT_TRAJ_COUNT")]
    assert len(counts) == 2 and res.restarts == 1
    # 13 waits of 250 ms from its first request for item 3 (4 round trips after COUNT)
    assert counts[1] - counts[0] == pytest.approx(0.25 * 13 + 4 * fw.latency, abs=0.003)
    assert fw.uploads[6] == list(items(6)) and res.crc == crc_of(items(6))


def test_no_answer_at_all_gives_up_after_the_budget():
    fw, link = connected()
    fw.drop_rx = of_type("SCOUT_TRAJ_COUNT")
    t0 = fw.t
    with pytest.raises(LinkLost, match=r"no answer to COUNT after 12 tries in 3 s; link quality "
                       r"measured: 0 of 23 messages sent answered \(0 %\)"):
        upload(link, Waypoints(items(3)), traj_id=7)
    # 12 waits of 0.25 s on its clock (nothing timed), the resends two copies each
    assert fw.t - t0 == pytest.approx(3.0, abs=0.01)


def test_round_trips_are_timed_only_from_messages_sent_once():
    """Karn's rule. On a slow link (70 ms) the host waits 4 x 70 ms for the request of item 5:
    the firmware's own re-request of item 4, 250 ms after it asked, comes first. It answers
    nothing the host sent, and the request for item 5 may answer either copy of item 4:
    neither is timed. Timed: COUNT, items 0..3 and 5..9 (the last one by the ACK)."""
    fw, link = connected(latency=0.07)
    fw.drop_rx = first(1, lambda x: x.get_type() == "SCOUT_TRAJ_ITEM" and x.seq == 4)
    res = upload(link, Waypoints(items(10)), traj_id=8)
    fours = [t for t, x in sends(fw) if x.seq == 4]
    assert len(fours) == 2 and fours[1] - fours[0] == pytest.approx(0.25, abs=0.002)
    assert res.crc == crc_of(items(10))
    assert link.stats.rtt == [pytest.approx(fw.latency, abs=0.0015)] * 10


def test_a_refused_item_names_its_waypoint_and_channel():
    fw, link = connected()
    fw.check = lambda seq, item: fw.m.SCOUT_TRAJ_ERR_JOINT_LIMIT if seq == 4 else 0
    with pytest.raises(UploadRejected, match="waypoint 4: joint L3 is outside its soft limits"):
        upload(link, Waypoints(items(8)), traj_id=8)
    assert 8 not in fw.uploads


def test_a_trajectory_stored_differently_fails_on_its_crc():
    fw, link = connected()
    fw.store = lambda seq, item: (item[0], (item[1][0] + 1,) + item[1][1:], item[2]) \
        if seq == 2 else item
    with pytest.raises(UploadRejected, match="CRC .* differs from the host's"):
        upload(link, Waypoints(items(4)), traj_id=9)
