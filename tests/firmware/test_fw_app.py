"""The firmware's behaviour on the host (MAVLink in and out of the real logic, a stub HAL below):
boot, status and telemetry, parameters, and the link's and the loop's faults."""
import ctypes
import random

import pytest

from fwtest import (ATTACH, NCH, P_COUNT, RESET_STATS, START, START_POSE, ST_DETACHED, ST_IDLE,
                    ticks_of)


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
