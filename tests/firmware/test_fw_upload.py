"""The firmware's trajectory upload on the host (the real logic, a stub HAL below): CRC, link
faults, retries and timeouts, refused waypoints and counts."""
import random

import pytest

from fwtest import START, line_items, upload_ok


def wire_crc(items):
    from pymavlink.generator.mavcrc import x25crc
    import struct
    crc = x25crc()
    for t, q, ff in items:
        crc.accumulate(struct.pack("<H6h6b", t, *q, *ff))
    return crc.crc


def test_upload_and_crc(fw):
    items = line_items()
    ack = upload_ok(fw, items, traj_id=42)
    assert ack.crc == wire_crc(items)
    st = fw.wait_for("SCOUT_STATUS")
    assert (st.traj_id, st.traj_count) == (42, 20) and st.flags & 2


@pytest.mark.parametrize("kind", ["drop", "duplicate", "reorder", "mixed"])
def test_upload_survives_faults(fw, kind):
    rng = random.Random(kind)
    items = line_items(64, 6300)
    sent = []

    def fault(m):
        sent.append(m)
        r = rng.random()
        if kind in ("drop", "mixed") and r < 0.2:
            return []
        if kind in ("duplicate", "mixed") and r > 0.8:
            return [m, m]
        if kind in ("reorder", "mixed") and 0.4 < r < 0.6 and len(sent) > 2:
            return [sent[rng.randrange(len(sent) - 1)], m]  # a stale item first
        return [m]

    ack = upload_ok(fw, items, traj_id=9, fault=fault)
    assert ack.crc == wire_crc(items)


def test_lost_final_ack_is_answered_again(fw):
    items = line_items(5)
    upload_ok(fw, items, traj_id=3)
    t, q, ff = items[-1]
    fw.send(fw.m.MAVLink_scout_traj_item_message(1, 1, 3, 4, t, q, ff))  # host retries last item
    again = fw.take("SCOUT_TRAJ_ACK")
    assert len(again) == 1 and again[0].result == 0 and again[0].crc == wire_crc(items)


def test_upload_timeout_keeps_old_trajectory(fw):
    upload_ok(fw, line_items(5), traj_id=1)
    fw.send(fw.m.MAVLink_scout_traj_count_message(1, 1, 2, 10, 0.0))
    requests, ack = [], None
    for ms in range(4000):                      # PROTOCOL.md: 250 ms, 12 re-requests, then ACK
        fw.step(1)
        requests += [ms for r in fw.take("SCOUT_TRAJ_REQUEST") if r.traj_id == 2 and r.seq == 0]
        got = fw.take("SCOUT_TRAJ_ACK")
        if got:
            ack, t_ack = got[0], ms
            break
    assert ack is not None and ack.traj_id == 2 and ack.result == 6 and ack.seq == 0  # TIMEOUT
    assert len(requests) == 1 + 12 and 3250 - 5 <= t_ack - requests[0] <= 3250 + 5, (requests, t_ack)
    st = fw.wait_for("SCOUT_STATUS")
    assert st.traj_id == 1 and st.traj_count == 5  # the loaded one untouched


def test_repeated_item_is_answered_with_the_request_again(fw):
    """The host repeats the item just stored when the REQUEST for the next one was lost: the
    firmware asks again at once (not after its 250 ms timeout). An older item (reordered or
    stale) is ignored: nothing until the timeout."""
    items = line_items(5)
    m = fw.m

    def item(k):
        t, q, ff = items[k]
        return m.MAVLink_scout_traj_item_message(1, 1, 3, k, t, list(q), list(ff))

    def requests_within(ms):
        out = []
        for _ in range(ms):
            fw.step(1)
            out += [r.seq for r in fw.take("SCOUT_TRAJ_REQUEST") if r.traj_id == 3]
        return out

    fw.send(m.MAVLink_scout_traj_count_message(1, 1, 3, len(items), 0.0))
    assert requests_within(20) == [0]
    fw.send(item(0))
    assert requests_within(20) == [1]
    fw.send(item(0))                      # "REQUEST(1) was lost": asked again at once
    assert requests_within(20) == [1]
    fw.send(item(1))
    assert requests_within(20) == [2]
    fw.send(item(0))                      # stale: ignored, the timeout re-requests 2
    assert requests_within(200) == []
    assert requests_within(100) == [2]
    for k in range(2, len(items)):
        fw.send(item(k))
        fw.step(20)
    ack = fw.wait_for("SCOUT_TRAJ_ACK", 100)
    assert ack.traj_id == 3 and ack.result == 0 and ack.seq == len(items)


@pytest.mark.parametrize("mutate, result, seq, joint", [
    (lambda it: it[3].__setitem__(0, it[2][0]), 3, 3, 255),              # time not increasing
    (lambda it: it[5][1].__setitem__(2, 31417), 4, 5, 2),               # L3 above Q_MAX
    (lambda it: it[0][1].__setitem__(4, 1), 4, 0, 4),                   # R2 above 0 rad
    (lambda it: it[7][2].__setitem__(0, 5), 5, 7, 255),                 # ff without ff_scale
])
def test_bad_waypoints_rejected_with_reason(fw, mutate, result, seq, joint):
    upload_ok(fw, line_items(5), traj_id=1)
    items = [[t, list(q), list(ff)] for t, q, ff in line_items(10)]
    mutate(items)
    ack = fw.upload([tuple(i) for i in items], traj_id=5)
    assert (ack.result, ack.seq, ack.joint) == (result, seq, joint)
    st = fw.wait_for("SCOUT_STATUS")
    assert st.traj_id == 1  # old trajectory kept (atomic replace)


def test_count_errors(fw):
    fw.send(fw.m.MAVLink_scout_traj_count_message(1, 1, 4, 0, 0.0))
    assert fw.take("SCOUT_TRAJ_ACK")[0].result == 1
    fw.send(fw.m.MAVLink_scout_traj_count_message(1, 1, 4, 65, 0.0))
    assert fw.take("SCOUT_TRAJ_ACK")[0].result == 1
    fw.send(fw.m.MAVLink_scout_traj_count_message(1, 1, 4, 5, -1.0))
    assert fw.take("SCOUT_TRAJ_ACK")[0].result == 5
    fw.send(fw.m.MAVLink_scout_traj_item_message(1, 1, 77, 0, 0, [0] * 6, [0] * 6))
    assert fw.take("SCOUT_TRAJ_ACK")[0].result == 8  # no upload for that id


def test_upload_refused_while_running(fw):
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.send(fw.m.MAVLink_scout_traj_count_message(1, 1, 2, 5, 0.0))
    assert fw.take("SCOUT_TRAJ_ACK")[0].result == 2
