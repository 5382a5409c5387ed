"""Streaming with a signing key provisioned (host-compiled firmware logic): signed OPEN and
items are queued and run; unsigned or wrongly signed ones are refused with ERR_AUTH and change
nothing."""
from fwtest import NCH, START_POSE
from test_signing import KEY, OTHER_KEY, T0, provision, signer, unsigned

SID = 5
ACCEPTED, ERR_AUTH = 0, 9
ST_RUNNING, ST_DONE = 3, 5


def q_at(k):
    q = [round(v * 1e4) for v in START_POSE]
    q[1] += 20 * k
    return q


def ack(fw, sender, msg):
    fw.take()
    fw.send_bytes(msg.pack(sender))
    fw.step(40)
    acks = fw.take("SCOUT_STREAM_ACK")
    assert acks, "no SCOUT_STREAM_ACK"
    return acks[-1]


def test_signed_stream_runs_and_unsigned_items_are_refused(fw):
    m = fw.m
    host = provision(fw)
    opn = m.MAVLink_scout_stream_open_message(1, 1, SID, 0.0)
    assert ack(fw, unsigned(m), opn).result == ERR_AUTH
    assert ack(fw, host, opn).result == ACCEPTED
    item = lambda k, last=0: m.MAVLink_scout_stream_item_message(1, 1, SID, k, 100 * k, q_at(k),
                                                                 [0] * NCH, last)
    a = ack(fw, unsigned(m), item(0))
    assert (a.result, a.seq) == (ERR_AUTH, 0)
    a = ack(fw, signer(m, OTHER_KEY, T0 + 10**9), item(0))
    assert a.result == ERR_AUTH
    for k in range(8):
        a = ack(fw, host, item(k, last=1 if k == 7 else 0))
        assert (a.result, a.seq) == (ACCEPTED, k + 1)
    fw.send_bytes(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(host))
    fw.step(40)
    fw.take()
    fw.send_bytes(m.MAVLink_scout_command_message(1, 1, 1, 1, SID).pack(host))
    fw.step(40)
    assert fw.take("SCOUT_COMMAND_ACK")[-1].result == 0
    for _ in range(10):
        fw.send_bytes(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(host))
        fw.step(100)
    tel = fw.take("SCOUT_TELEMETRY")
    assert tel[-1].state == ST_DONE and tel[-1].traj_time_ms >= 700
