"""The firmware's behaviour on the host: MAVLink in and out of the real logic, a stub HAL below."""
import ctypes
import random

import pytest

from fwtest import NCH, P_COUNT, START_POSE, line_items

START, STOP, HOLD, RESUME, ATTACH, DETACH, PARAM_RESET, RESET_STATS, REBOOT = range(1, 10)
ST_BOOT, ST_DETACHED, ST_IDLE, ST_RUNNING, ST_HOLD, ST_DONE = range(6)


def ticks_of(c, q):
    """Pulse ticks for angle q with the default calibration of channel c."""
    pmin, pmax = [(600, 2400), (570, 2430), (570, 2430)][c % 3]
    amin, amax = [(-1.5707963, 1.5707963), (-3.1415927, 0.0), (0.0, 3.1415927)][c % 3]
    t = 2 * pmin + (q - amin) * (2 * (pmax - pmin)) / (amax - amin)
    return int(min(max(t, 2 * pmin), 2 * pmax) + 0.5)


def test_boot_holds_at_measured_angles(fw):
    assert fw.lib.app_state() == ST_IDLE
    cur = fw.arr("stub_servo_cur", ctypes.c_uint16, NCH)
    want = fw.var("stub_servo_want", ctypes.c_uint8).value
    assert want == 0x3F
    for c in range(NCH):
        # the pot reading, not a default pose: no jump at power-on (within one ADC count)
        assert abs(cur[c] - ticks_of(c, START_POSE[c])) <= 4


def test_boot_detached_when_asked(fw):
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"BOOT_HOLD", 0.0, 9))
    fw.step(1500)  # EEPROM save
    fw.boot(keep_eeprom=True)
    assert fw.lib.app_state() == ST_DETACHED
    assert fw.var("stub_servo_want", ctypes.c_uint8).value == 0
    ack = fw.command(ATTACH)
    assert (ack.result, ack.state) == (0, ST_IDLE)


def test_warm_reset_resumes_exact_pulses(fw):
    ticks = fw.arr("stub_resume_ticks", ctypes.c_uint16, NCH)
    fw.lib.stub_reset()
    for c in range(NCH):
        ticks[c] = 3000 + 10 * c
    fw.var("stub_resume_mask", ctypes.c_uint8).value = 0x3F
    fw.set_angles(START_POSE)
    fw.take()
    fw.lib.app_init(0x08)  # watchdog reset
    fw.step(5)
    cur = fw.arr("stub_servo_cur", ctypes.c_uint16, NCH)
    assert [cur[c] for c in range(NCH)] == [3000 + 10 * c for c in range(NCH)]
    st = fw.wait_for("SCOUT_STATUS")
    assert st.flags & 512 and st.reset_cause == 8
    # after a power-on reset the same record is not trusted
    fw.lib.stub_reset()
    fw.var("stub_resume_mask", ctypes.c_uint8).value = 0x3F
    fw.set_angles(START_POSE)
    fw.lib.app_init(0x01)
    fw.step(5)
    assert abs(fw.arr("stub_servo_cur", ctypes.c_uint16, NCH)[0] - ticks_of(0, START_POSE[0])) <= 4


def test_heartbeat_and_status_at_1hz(fw):
    fw.take()
    fw.step(3000)
    hb = fw.take("HEARTBEAT")
    assert len(hb) == 3
    assert hb[0].custom_mode == ST_IDLE and hb[0].get_srcSystem() == 1
    st = fw.take("SCOUT_STATUS")
    assert len(st) == 3 and st[-1].traj_capacity == 64 and st[-1].law.startswith("psa")
    assert st[-1].param_status == 1  # blank EEPROM -> defaults
    assert st[-1].flags & 128


def test_telemetry_rate_and_content(fw):
    fw.step(1000)
    tm = fw.take("SCOUT_TELEMETRY")
    assert 19 <= len(tm) <= 21  # TELEM_RATE_HZ 20 (default), whatever the control period
    t = tm[-1]
    assert t.state == ST_IDLE
    assert t.q[2] == pytest.approx(START_POSE[2] * 1e4, abs=40)
    assert list(t.pulse) == list(t.pulse_target)


def upload_ok(fw, items, traj_id=1, **kw):
    ack = fw.upload(items, traj_id=traj_id, **kw)
    assert ack.result == 0, ack
    assert ack.seq == len(items)
    return ack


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


def run_to_state(fw, state, limit_ms=10000):
    for _ in range(limit_ms):
        if fw.lib.app_state() == state:
            return
        fw.step(1, heartbeat_every=200)
    raise AssertionError(f"state {state} not reached, now {fw.lib.app_state()}")


def test_start_run_done_and_acks(fw):
    ack = fw.command(START, nonce=1, traj_id=1)
    assert ack.result == 2  # no trajectory
    items = line_items()
    upload_ok(fw, items, traj_id=1)
    assert fw.command(START, nonce=2, traj_id=1).result == 5  # no host heartbeat yet
    fw.heartbeat()
    assert fw.command(START, nonce=3, traj_id=9).result == 3  # wrong trajectory id
    ack = fw.command(START, nonce=4, traj_id=1)
    assert (ack.result, ack.state) == (0, ST_RUNNING)
    again = fw.command(START, nonce=4, traj_id=1)  # a retry: same answer, not "already running"
    assert (again.result, again.state) == (0, ST_RUNNING)
    assert fw.command(START, nonce=5, traj_id=1).result == 1
    run_to_state(fw, ST_DONE)
    assert 3000 <= fw.now <= 3400
    tm = fw.take("SCOUT_TELEMETRY")
    assert tm and all(1 <= s <= 255 for t in tm for s in t.speed)
    assert fw.command(STOP, nonce=6).state == ST_IDLE


def test_speed_command_follows_the_map(fw):
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.take()
    fw.step(500, heartbeat_every=200)
    tm = [t for t in fw.take("SCOUT_TELEMETRY") if t.state == ST_RUNNING]
    assert tm
    limits = [550, 960, 960] * 2
    for t in tm:
        for c in range(NCH):
            assert t.speed[c] == max(1, min(255, abs(t.u[c]) * 254 // limits[c] + 1))


def test_heartbeat_loss_holds(fw):
    upload_ok(fw, line_items(20, 3000), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(400, heartbeat_every=200)
    assert fw.lib.app_state() == ST_RUNNING
    t_last = fw.now
    fw.take()
    for _ in range(1000):  # host goes silent
        fw.step(1)
        if fw.lib.app_state() == ST_HOLD:
            break
    assert fw.lib.app_state() == ST_HOLD
    assert 500 < fw.now - (t_last - t_last % 200) <= 560
    text = fw.take("STATUSTEXT")
    assert text and "heartbeat" in text[0].text
    cur = list(fw.arr("stub_servo_cur", ctypes.c_uint16, NCH))
    fw.step(200)  # frozen: pulses do not move
    assert list(fw.arr("stub_servo_cur", ctypes.c_uint16, NCH)) == cur
    st = fw.wait_for("SCOUT_STATUS")
    assert st.link_losses == 1 and st.flags & 16
    assert fw.command(RESUME, nonce=2).result == 5  # link still down
    fw.heartbeat()
    ack = fw.command(RESUME, nonce=3)
    assert (ack.result, ack.state) == (0, ST_RUNNING)


def test_hold_resume_and_detach_rules(fw):
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(100, heartbeat_every=100)
    assert fw.command(DETACH, nonce=2).result == 1  # not while running
    assert fw.command(HOLD, nonce=3).state == ST_HOLD
    assert fw.command(PARAM_RESET, nonce=4).result == 1
    assert fw.command(RESUME, nonce=5).state == ST_RUNNING
    assert fw.command(STOP, nonce=6).state == ST_IDLE
    assert fw.command(DETACH, nonce=7).state == ST_DETACHED
    assert fw.var("stub_servo_want", ctypes.c_uint8).value == 0
    assert fw.command(99, nonce=8).result == 4


def test_upload_refused_while_running(fw):
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.send(fw.m.MAVLink_scout_traj_count_message(1, 1, 2, 5, 0.0))
    assert fw.take("SCOUT_TRAJ_ACK")[0].result == 2


def test_soft_limits_clamp_commands(fw):
    # a target inside the limits, then the limit moved inside it: every command is clamped
    upload_ok(fw, line_items(), traj_id=1)
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"L3_Q_MAX", 2.0, 9))
    assert fw.take("PARAM_VALUE")[0].param_value == pytest.approx(2.0)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(200, heartbeat_every=100)
    tgt = fw.arr("stub_servo_target", ctypes.c_uint16, NCH)
    assert tgt[2] <= ticks_of(2, 2.0)
    tm = fw.take("SCOUT_TELEMETRY")[-1]
    assert tm.flags & 32


def test_stiffness_mapping_offsets_target(fw):
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"ACT_MODE", 1.0, 9))
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"WP_HANDOFF", 2.0, 9))
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(300, heartbeat_every=100)
    t = [m for m in fw.take("SCOUT_TELEMETRY") if m.state == ST_RUNNING][-1]
    k = [7.8781697, 14.209353, 14.209353] * 2
    # The pre-load is the law's torque at zero error, u_add(x_des) = g(q_des) + Coulomb(qd_des),
    # not its feedback (PROTOCOL.md): gravity from the model; the Coulomb part (<= 0.01 N m, its
    # sign unknown here: telemetry has no qd_des) is within the 3-tick tolerance.
    from scout_model import load_robot
    robot = load_robot("scout3")
    for a in range(2):
        q_des = [t.q_des[3 * a + j] * 1e-4 for j in range(3)]
        g = robot.g(q_des)
        for j in range(3):
            c = 3 * a + j
            expect = ticks_of(c, min(max(q_des[j] + g[j] / k[c], [-1.5708, -3.1416, 0.0][j]),
                                     [1.5708, 0.0, 3.1416][j]))
            assert abs(t.pulse_target[c] - expect) <= 3


def test_params_list_read_set(fw):
    fw.send(fw.m.MAVLink_param_request_list_message(1, 1))
    fw.step(300)
    vals = fw.take("PARAM_VALUE")
    assert len(vals) == P_COUNT and len({v.param_index for v in vals}) == P_COUNT
    names = {v.param_id: v.param_value for v in vals}
    assert names["CTRL_PERIOD_MS"] == 5 and names["HB_TIMEOUT_MS"] == 500  # 200 Hz default
    assert names["L1_PULSE_MIN"] == 600 and names["R3_PULSE_MAX"] == 2430
    assert names["R1_Q_MIN"] == pytest.approx(-1.5708) and names["L2_U_LIMIT"] == pytest.approx(0.96)
    fw.send(fw.m.MAVLink_param_request_read_message(1, 1, b"TELEM_RATE_HZ", -1))
    assert fw.take("PARAM_VALUE")[0].param_value == 20
    for bad in [(b"CTRL_PERIOD_MS", 0.0), (b"CTRL_PERIOD_MS", 5.5), (b"L1_PULSE_MIN", 2500.0),
                (b"L1_POT_GAIN", float("nan"))]:
        fw.send(fw.m.MAVLink_param_set_message(1, 1, bad[0], bad[1], 9))
        v = fw.take("PARAM_VALUE")[0]
        assert v.param_value == names[bad[0].decode()] or v.param_value != v.param_value
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"CTRL_PERIOD_MS", 50.0, 9))  # the study's
    assert fw.take("PARAM_VALUE")[0].param_value == 50
    fw.step(1000)
    st = fw.take("SCOUT_STATUS")[-1]
    assert st.period_ms == 50


def test_params_persist_and_bad_checksum_rejected(fw):
    fw.var("stub_eeprom_busy_polls", ctypes.c_uint8).value = 3
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"HB_TIMEOUT_MS", 800.0, 9))
    fw.step(2000)
    assert fw.take("SCOUT_STATUS")[-1].flags & 256 == 0  # save finished
    fw.boot(keep_eeprom=True)
    fw.step(1000)
    st = fw.take("SCOUT_STATUS")[-1]
    assert st.param_status == 0 and not st.flags & 128
    fw.send(fw.m.MAVLink_param_request_read_message(1, 1, b"HB_TIMEOUT_MS", -1))
    assert fw.take("PARAM_VALUE")[0].param_value == 800
    # flip one value byte: the record is rejected, defaults are used and reported
    ee = fw.arr("stub_eeprom", ctypes.c_uint8, 4096)
    ee[0x10 + 4 + 4 * 3] ^= 0x01
    fw.boot(keep_eeprom=True)
    fw.step(1000)
    st = fw.take("SCOUT_STATUS")[-1]
    assert st.param_status == 3 and st.flags & 128
    fw.send(fw.m.MAVLink_param_request_read_message(1, 1, b"HB_TIMEOUT_MS", -1))
    assert fw.take("PARAM_VALUE")[0].param_value == 500
    ee[0x10 + 2] = 99  # another layout version
    fw.boot(keep_eeprom=True)
    fw.step(1000)
    assert fw.take("SCOUT_STATUS")[-1].param_status == 2


def test_unchanged_bytes_not_rewritten(fw):
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"WP_LEAD_MS", 40.0, 9))
    fw.step(1000)
    first = fw.var("stub_eeprom_writes", ctypes.c_uint32).value
    assert first >= 282 - 10
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"WP_LEAD_MS", 60.0, 9))
    fw.step(1000)
    assert fw.var("stub_eeprom_writes", ctypes.c_uint32).value - first <= 4  # 1 value byte + CRC


def test_garbage_and_unknown_messages_counted(fw):
    rng = random.Random(5)
    fw.send_bytes(bytes(rng.randrange(256) for _ in range(5000)))
    # a valid frame of a message the firmware does not handle, and one for another system
    fw.send(fw.m.MAVLink_system_time_message(0, 0))
    fw.send(fw.m.MAVLink_scout_command_message(7, 1, START, 1, 1))
    good = fw.m.MAVLink_scout_command_message(1, 1, RESET_STATS, 77, 0).pack(fw.host)
    bad = bytearray(good)
    bad[12] ^= 0xFF
    fw.send_bytes(bytes(bad))
    fw.step(1000)
    st = fw.take("SCOUT_STATUS")[-1]
    assert st.rx_bad >= 1 and st.rx_ignored >= 2
    assert not fw.take("SCOUT_COMMAND_ACK")  # neither the corrupted nor the foreign command ran
    fw.send_bytes(good)
    assert fw.take("SCOUT_COMMAND_ACK")[0].nonce == 77


def test_overruns_counted(fw):
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"CTRL_PERIOD_MS", 5.0, 9))
    fw.step(100)
    ms = fw.var("stub_ms", ctypes.c_uint32)
    fw.take()
    ms.value += 17  # the loop was blocked for 17 ms: 3 periods missed, one update late
    fw.step(1000)
    st = fw.take("SCOUT_STATUS")[-1]
    assert st.overruns == 4 and st.flags & 64


def test_full_tx_buffer_drops_and_counts(fw):
    fw.var("stub_tx_space", ctypes.c_uint16).value = 10
    fw.step(2000)
    fw.var("stub_tx_space", ctypes.c_uint16).value = 255
    fw.step(1000)
    st = fw.take("SCOUT_STATUS")[-1]
    assert st.tx_dropped >= 40


def test_reboot_command(fw):
    assert fw.command(REBOOT, nonce=1).result == 0
    fw.step(100)
    assert fw.var("stub_reboots", ctypes.c_uint32).value >= 1


def test_every_param_found_by_name(fw):
    fw.send(fw.m.MAVLink_param_request_list_message(1, 1))
    fw.step(300)
    vals = fw.take("PARAM_VALUE")
    for v in vals:
        fw.send(fw.m.MAVLink_param_request_read_message(1, 1, v.param_id.encode(), -1))
        got = fw.take("PARAM_VALUE")
        assert len(got) == 1 and got[0].param_index == v.param_index
    for bad in (b"L4_Q_MIN", b"R1_Q_MINX", b"X1_Q_MIN", b"SYSID"):
        fw.send(fw.m.MAVLink_param_request_read_message(1, 1, bad, -1))
        assert not fw.take("PARAM_VALUE")


def test_start_refused_far_from_first_waypoint(fw):
    far = list(START_POSE)
    far[2] += 0.5
    items = line_items(start=far)
    upload_ok(fw, items, traj_id=1)
    fw.heartbeat()
    assert fw.command(START, nonce=1, traj_id=1).result == 7
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"START_TOL_RAD", 0.0, 9))
    assert fw.command(START, nonce=2, traj_id=1).result == 0


def test_lost_eeprom_writes_are_rewritten(fw):
    fw.var("stub_eeprom_fail_writes", ctypes.c_uint8).value = 7
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"VEL_TAU_MS", 35.0, 9))
    fw.step(3000)
    assert fw.var("stub_eeprom_fail_writes", ctypes.c_uint8).value == 0
    fw.boot(keep_eeprom=True)
    fw.step(1000)
    assert fw.take("SCOUT_STATUS")[-1].param_status == 0
    fw.send(fw.m.MAVLink_param_request_read_message(1, 1, b"VEL_TAU_MS", -1))
    assert fw.take("PARAM_VALUE")[0].param_value == 35


def test_pot_block_requested_just_before_each_update(fw):
    """The ADC idles between blocks (so the CPU sleeps): the logic requests one block within
    HAL_ADC_BLOCK_MS (3 ms) before each control update, and none in the rest of the period."""
    starts = fw.var("stub_adc_starts", ctypes.c_uint16)
    ms = fw.var("stub_ms", ctypes.c_uint32)
    requested, updates = [], []
    for _ in range(400):
        ms.value += 1
        before = starts.value
        fw.lib.app_poll()
        if starts.value != before:
            requested.append(ms.value)
        if fw.lib.app_control_due():
            updates.append(ms.value)
            fw.lib.app_control_update()
        fw.drain()
    # the default period, 5 ms (200 Hz)
    assert len(updates) >= 70 and all(b - a == 5 for a, b in zip(updates, updates[1:]))
    for t in updates:
        window = [r for r in requested if t - 3 <= r <= t]
        assert window, f"no block requested before the update at {t} ms"
    # (requests after the last update are for the next one, past the end of the loop)
    between = [r for r in requested
               if r <= updates[-1] and all(not (t - 3 <= r <= t) for t in updates)]
    assert between == []
