"""Streaming on the host-compiled firmware logic: the queue, its flow control, what happens when
it runs dry, and the refusals (firmware/PROTOCOL.md section 5b). Expected values are worked out
here from the points sent (linear interpolation, the clock's arithmetic), not read back from
the firmware's own computations."""
from fwtest import NCH, START_POSE

START, STOP = 1, 2
ST_IDLE, ST_RUNNING, ST_DONE = 2, 3, 5
CAP = 64
FLAG_STREAMING, FLAG_DRY = 4096, 8192
ACCEPTED, ERR_BUSY, ERR_NO_STREAM, ERR_SEQ, ERR_FULL, ERR_TIME_ORDER, ERR_JOINT_LIMIT, ERR_ENDED, \
    ERR_AUTH = 0, 1, 3, 4, 5, 6, 7, 8, 9
LAST = 1
SID = 21
Q0 = [round(v * 1e4) for v in START_POSE]


def point(k, dt_ms=100, step=20):
    """Point k: joint 2 of both arms moves `step` counts (2 mrad) per point, every dt_ms."""
    q = list(Q0)
    q[1] += step * k
    q[4] += step * k
    return k * dt_ms, q


def open_stream(fw, sid=SID, ff_scale=0.0):
    fw.take()
    fw.send(fw.m.MAVLink_scout_stream_open_message(1, 1, sid, ff_scale))
    return fw.wait_for("SCOUT_STREAM_ACK", 50)


def item(fw, seq, t_ms, q, last=0, sid=SID, sender=None):
    msg = fw.m.MAVLink_scout_stream_item_message(1, 1, sid, seq & 0xFFFF, t_ms, list(q), [0] * NCH,
                                                 last)
    if sender is None:
        fw.send(msg)
    else:
        fw.send_bytes(msg.pack(sender))
        fw.step(30)
    acks = [a for a in fw.take("SCOUT_STREAM_ACK") if a.stream_id == sid]
    assert acks, "no SCOUT_STREAM_ACK"
    return acks[-1]


def interp(points, t):
    """Desired angles at stream time t: linear between the points (the reference)."""
    for (ta, qa), (tb, qb) in zip(points, points[1:]):
        if ta <= t < tb:
            s = (t - ta) / (tb - ta)
            return [a + s * (b - a) for a, b in zip(qa, qb)]
    return list(points[-1][1] if t >= points[-1][0] else points[0][1])


def test_a_stream_longer_than_the_store_runs_to_the_end(fw):
    n = 200                                      # 20 s, three times the store
    pts = [point(k) for k in range(n)]
    ack = open_stream(fw)
    assert (ack.result, ack.seq, ack.free, ack.depth) == (ACCEPTED, 0, CAP, 0)
    fw.heartbeat()
    sent = 0
    while sent < CAP:                            # prefill: what the credit allows
        a = item(fw, sent, *pts[sent])
        assert a.result == ACCEPTED and a.seq == sent + 1 and a.free + a.depth == CAP
        sent += 1
    a = item(fw, sent, *pts[sent])               # one more: no room before START
    assert (a.result, a.seq, a.free) == (ERR_FULL, CAP, 0)
    assert fw.command(START, nonce=1, traj_id=SID).result == 0
    tel, depth, window = [], [], CAP
    for _ in range(30000):
        fw.step(1, heartbeat_every=100)
        for a in fw.take("SCOUT_STREAM_ACK"):    # consumed points free room: send into it
            window = a.seq + a.free
            depth.append(a.depth)
        while sent < min(window, n):
            a = item(fw, sent, *pts[sent], last=LAST if sent == n - 1 else 0)
            assert a.result == ACCEPTED, a
            window = a.seq + a.free
            sent += 1
        tel += fw.take("SCOUT_TELEMETRY")
        if tel and tel[-1].state == ST_DONE:
            break
    assert sent == n
    assert tel[-1].state == ST_DONE and tel[-1].traj_time_ms >= pts[-1][0]
    run = [t for t in tel if t.state == ST_RUNNING]
    assert all(t.flags & FLAG_STREAMING and not t.flags & FLAG_DRY for t in run)
    # the desired angles follow the points all the way, far past the store's 64 (6.4 s)
    for t in run[5::7]:
        ref = interp(pts, t.traj_time_ms)
        assert max(abs(a - b) for a, b in zip(t.q_des, ref)) <= 1, (t.traj_time_ms, t.q_des, ref)
    assert run[-1].traj_time_ms > 19000
    assert min(depth[:-CAP]) >= CAP - 2          # the host kept the queue full until its end


def test_a_dry_queue_holds_the_last_point_and_resumes_without_a_jump(fw):
    pts = [point(k) for k in range(5)]           # 0 .. 400 ms
    open_stream(fw)
    fw.heartbeat()
    for k, (t, q) in enumerate(pts):
        item(fw, k, t, q)
    assert fw.command(START, nonce=1, traj_id=SID).result == 0
    fw.step(900, heartbeat_every=100)            # runs dry at 400 ms
    tel = fw.take("SCOUT_TELEMETRY")
    acks = fw.take("SCOUT_STREAM_ACK")
    dry = [t for t in tel if t.flags & FLAG_DRY]
    assert dry and all(t.state == ST_RUNNING for t in dry)
    assert all(t.traj_time_ms == 400 and list(t.q_des) == pts[-1][1] for t in dry)
    assert [a.underruns for a in acks][-1] == 1   # told unasked, once
    # the next point, 200 ms after the last: the clock continues from 400 ms, not from the wall
    t_new, q_new = 600, point(6)[1]
    a = item(fw, 5, t_new, q_new, last=LAST)
    assert a.result == ACCEPTED and a.underruns == 1
    fw.step(120, heartbeat_every=100)
    tel = [t for t in fw.take("SCOUT_TELEMETRY") if t.state == ST_RUNNING]
    assert tel and all(400 <= t.traj_time_ms < 600 and not t.flags & FLAG_DRY for t in tel)
    for t in tel:
        ref = interp(pts + [(t_new, q_new)], t.traj_time_ms)
        assert max(abs(x - y) for x, y in zip(t.q_des, ref)) <= 1
    fw.step(300, heartbeat_every=100)
    tel = fw.take("SCOUT_TELEMETRY")
    assert tel[-1].state == ST_DONE and not tel[-1].flags & FLAG_DRY   # the last point: DONE
    st = fw.wait_for("SCOUT_STATUS", 1100, heartbeat_every=100)
    assert st.flags & FLAG_STREAMING


def test_stream_refusals_name_the_point(fw):
    assert open_stream(fw, ff_scale=2.0).result == 2              # ERR_FF_SCALE
    open_stream(fw)
    fw.heartbeat()
    t, q = point(0)
    assert item(fw, 0, t, q).result == ACCEPTED
    dup = item(fw, 0, t, q)                                       # its ACK was lost: again
    assert (dup.result, dup.seq) == (ACCEPTED, 1)
    gap = item(fw, 3, *point(3))
    assert (gap.result, gap.seq) == (ERR_SEQ, 1)
    late = item(fw, 1, 0, point(1)[1])
    assert (late.result, late.seq) == (ERR_TIME_ORDER, 1)
    far = list(point(1)[1])
    far[2] = 31416 + 100                                          # L3 beyond its soft limit
    lim = item(fw, 1, 100, far)
    assert (lim.result, lim.seq, lim.joint) == (ERR_JOINT_LIMIT, 1, 2)
    assert item(fw, 1, *point(1)).seq == 2                        # not queued: 1 still next
    assert item(fw, 2, *point(2), sid=SID + 1).result == ERR_NO_STREAM
    assert item(fw, 2, *point(2), last=LAST).result == ACCEPTED
    assert item(fw, 3, *point(3)).result == ERR_ENDED
    assert fw.command(START, nonce=1, traj_id=SID).result == 0
    assert open_stream(fw, sid=SID + 2).result == ERR_BUSY        # while RUNNING
    fw.step(50, heartbeat_every=100)
    assert fw.command(STOP, nonce=2).state == ST_IDLE
    assert fw.command(START, nonce=3, traj_id=SID).result == 2    # consumed: ERR_NO_TRAJ
    assert item(fw, 3, *point(3)).result == ERR_NO_STREAM


def test_a_repeated_open_keeps_the_queue(fw):
    open_stream(fw)
    for k in range(3):
        item(fw, k, *point(k))
    a = open_stream(fw)
    assert (a.result, a.seq, a.depth) == (ACCEPTED, 3, 3)
    a = open_stream(fw, sid=SID + 1)                              # another stream: fresh
    assert (a.result, a.seq, a.depth) == (ACCEPTED, 0, 0)


def test_a_stream_after_an_uploaded_run_keeps_its_first_points(fw):
    """The run before (an approach move, uploaded) leaves its cursor on its last segment: the
    new queue must not lose points to it before START."""
    from fwtest import line_items
    assert fw.upload(line_items(), traj_id=1).result == 0
    fw.heartbeat()
    assert fw.command(START, nonce=1, traj_id=1).result == 0
    for _ in range(3500):
        fw.step(1, heartbeat_every=100)
    assert fw.take("SCOUT_TELEMETRY")[-1].state == ST_DONE
    pts = [point(k) for k in range(10)]
    open_stream(fw)
    for k, (t, q) in enumerate(pts):
        item(fw, k, t, q)
    fw.step(200, heartbeat_every=100)
    a = item(fw, 0, *pts[0])                     # a duplicate: reports the queue
    assert (a.seq, a.depth) == (10, 10)
    assert fw.command(START, nonce=2, traj_id=SID).result == 0
    fw.step(300, heartbeat_every=100)
    tel = [t for t in fw.take("SCOUT_TELEMETRY") if t.state == ST_RUNNING]
    assert tel
    for t in tel:
        ref = interp(pts, t.traj_time_ms)
        assert max(abs(x - y) for x, y in zip(t.q_des, ref)) <= 1
