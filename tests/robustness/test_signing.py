"""Signed commands (MAVLink 2 signing) through the host-compiled firmware logic: SHA-256 against
hashlib, key provisioning and its EEPROM records, acceptance of signed frames, refusal (and
counting) of unsigned, wrongly signed and replayed ones, replay protection across resets, and
telemetry that stays unsigned and readable."""
import ctypes
import hashlib
import random

import pytest

from fwtest import START_POSE, line_items

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
T0 = 400_000_000_000  # signing timestamp (10 us units since 2015): about 2016-04
START, STOP, HOLD, RESUME, ATTACH, DETACH = range(1, 7)
ST_IDLE, ST_RUNNING, ST_HOLD, ST_DETACHED = 2, 3, 4, 1
CR_AUTH, TRAJ_ERR_AUTH = 8, 9
KEY_ADDR0, KEY_ADDR1, TS_ADDR0, TS_ADDR1 = 0x200, 0x230, 0x260, 0x270


def sha(core, data, chunks=None):
    ctx = ctypes.create_string_buffer(256)
    core.sha256_init(ctx)
    pos = 0
    for n in chunks or [len(data)]:
        core.sha256_update(ctx, data[pos:pos + n], n)
        pos += n
    out = ctypes.create_string_buffer(32)
    core.sha256_final(ctx, out, 32)
    return out.raw


def test_sha256_matches_hashlib(core):
    vectors = [b"", b"abc", b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq",
               b"abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopq"
               b"klmnopqrlmnopqrsmnopqrstnopqrstu"]
    assert sha(core, b"abc").hex() == \
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"  # FIPS 180-2 B.1
    rng = random.Random(8)
    for n in list(range(0, 130)) + [183, 1000, 4095]:
        vectors.append(bytes(rng.randrange(256) for _ in range(n)))
    for v in vectors:
        assert sha(core, v) == hashlib.sha256(v).digest(), len(v)
    # the same bytes fed in odd pieces (block boundaries inside updates)
    v = bytes(rng.randrange(256) for _ in range(300))
    assert sha(core, v, [1, 62, 2, 63, 64, 65, 43]) == hashlib.sha256(v).digest()
    million = b"a" * 1_000_000  # FIPS 180-2 B.3, in 40000-byte updates
    assert sha(core, million, [40000] * 25).hex() == \
        "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"
    # 48-bit truncation as the signing uses it
    out = ctypes.create_string_buffer(6)
    ctx = ctypes.create_string_buffer(256)
    core.sha256_init(ctx)
    core.sha256_update(ctx, b"abc", 3)
    core.sha256_final(ctx, out, 6)
    assert out.raw == hashlib.sha256(b"abc").digest()[:6]


# ---------------------------------------------------------------------------------------------

def signer(m, key=KEY, ts=T0 + 1000, link_id=0, sysid=255, compid=190):
    """A pymavlink sender that signs every frame (the firmware checks; it never signs)."""
    s = m.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    s.signing.secret_key = key
    s.signing.link_id = link_id
    s.signing.timestamp = ts
    s.signing.sign_outgoing = True
    return s


def unsigned(m):
    return m.MAVLink(None, srcSystem=255, srcComponent=190)


def send(fw, sender, msg, settle_ms=30):
    """Pack with sender (signed or not), feed it in, let the firmware check and answer."""
    data = msg.pack(sender)
    fw.send_bytes(data)
    fw.step(settle_ms)
    return data


def status(fw):
    return fw.wait_for("SCOUT_STATUS", 1100)


def provision(fw, key=KEY, ts=T0):
    fw.take()
    send(fw, unsigned(fw.m), fw.m.MAVLink_setup_signing_message(1, 1, list(key), ts), 300)
    texts = [t.text for t in fw.take("STATUSTEXT")]
    assert "Scout: signing key set" in texts, texts
    return signer(fw.m, key, ts + 1000)


def test_first_frame_may_carry_the_initial_timestamp(fw):
    """pymavlink's setup_signing signs its first frame with initial_timestamp itself."""
    provision(fw, ts=T0)
    host = signer(fw.m, ts=T0)
    acks = command(fw, host, DETACH, 1)
    assert acks and acks[0].result == 0
    assert status(fw).sign_timestamp == T0


def command(fw, sender, cmd, nonce, traj_id=0):
    fw.take("SCOUT_COMMAND_ACK")
    send(fw, sender, fw.m.MAVLink_scout_command_message(1, 1, cmd, nonce, traj_id))
    return fw.take("SCOUT_COMMAND_ACK")


def eeprom(fw):
    return bytes(fw.arr("stub_eeprom", ctypes.c_uint8, 4096))


def test_without_key_everything_is_taken(fw):
    st = status(fw)
    assert st.signing == 0 and st.rx_unsigned == 0
    acks = command(fw, unsigned(fw.m), DETACH, 1)
    assert acks and acks[0].result == 0
    # a signed frame is taken without a check while no key is provisioned
    acks = command(fw, signer(fw.m, OTHER_KEY), ATTACH, 2)
    assert acks and acks[0].result == 0 and acks[0].state == ST_IDLE


def test_provisioned_key_is_stored_never_sent(fw):
    host = provision(fw)
    st = status(fw)
    assert st.signing == 1 and st.sign_timestamp == T0 - 1
    ee = eeprom(fw)
    assert ee[KEY_ADDR1:KEY_ADDR1 + 4] == b"SK\x01\x01" and ee[KEY_ADDR1 + 4:KEY_ADDR1 + 36] == KEY
    # every byte the firmware sends, through a full parameter list: the key is not among them
    sent = bytearray()
    tx = fw.var("stub_tx_len", ctypes.c_uint32)
    fw.send(fw.m.MAVLink_param_request_list_message(1, 1))
    for _ in range(1500):
        fw.lib.app_poll()
        sent += bytes(fw.arr("stub_tx", ctypes.c_uint8, tx.value))
        tx.value = 0
        fw.var("stub_ms", ctypes.c_uint32).value += 1
    assert len(sent) > 70 * 37 and KEY[:8] not in sent and KEY[8:16] not in sent
    # after a reset the key is in force again
    fw.boot(keep_eeprom=True)
    assert status(fw).signing == 1
    acks = command(fw, unsigned(fw.m), DETACH, 3)
    assert acks[0].result == CR_AUTH
    acks = command(fw, host, DETACH, 4)
    assert acks[0].result == 0


def test_signed_accepted_unsigned_bad_replayed_refused(fw):
    host = provision(fw)
    acks = command(fw, host, DETACH, 1)
    assert (acks[0].result, acks[0].state) == (0, ST_DETACHED)
    # unsigned: refused with a reason, counted, nothing done
    acks = command(fw, unsigned(fw.m), ATTACH, 2)
    assert (acks[0].result, acks[0].state) == (CR_AUTH, ST_DETACHED)
    # signed with another key: refused, counted
    acks = command(fw, signer(fw.m, OTHER_KEY, T0 + 5000), ATTACH, 3)
    assert (acks[0].result, acks[0].state) == (CR_AUTH, ST_DETACHED)
    # one bit of the signature flipped
    data = bytearray(fw.m.MAVLink_scout_command_message(1, 1, ATTACH, 4, 0).pack(host))
    data[-1] ^= 0x01
    fw.take()
    fw.send_bytes(bytes(data))
    fw.step(30)
    assert fw.take("SCOUT_COMMAND_ACK")[0].result == CR_AUTH
    # a valid signed ATTACH, then the very same bytes again (a replay): taken once
    fw.take()
    good = send(fw, host, fw.m.MAVLink_scout_command_message(1, 1, ATTACH, 5, 0))
    acks = fw.take("SCOUT_COMMAND_ACK")
    assert (acks[0].result, acks[0].state) == (0, ST_IDLE)
    command(fw, host, DETACH, 6)
    fw.take()
    fw.send_bytes(good)
    fw.step(30)
    assert fw.take("SCOUT_COMMAND_ACK") == []  # dropped silently
    assert fw.lib.app_state() == ST_DETACHED
    st = status(fw)
    assert (st.rx_unsigned, st.rx_bad_sig, st.rx_replay) == (1, 2, 1)
    assert st.sig_cycles > 0 or fw.var("stub_cycles_per_call", ctypes.c_uint32).value == 0
    assert fw.var("stub_marker_sig_edges", ctypes.c_uint32).value >= 2 * 5


def test_old_timestamp_refused_for_a_new_stream(fw):
    host = provision(fw)
    command(fw, host, DETACH, 1)  # timestamp now about T0 + 1000
    # a new stream (another link id) more than a minute behind what was seen: refused
    late = signer(fw.m, ts=T0 + 1000 - 6_000_001, link_id=7)
    assert command(fw, late, ATTACH, 2) == []
    # within the minute, but not newer than the saved timestamp: refused too
    assert command(fw, signer(fw.m, ts=T0 + 500, link_id=8), ATTACH, 3) == []
    assert status(fw).rx_replay == 2
    ok = signer(fw.m, ts=T0 + 2000, link_id=9)
    assert command(fw, ok, ATTACH, 4)[0].result == 0


def test_signed_upload_params_and_heartbeat(fw):
    host = provision(fw)
    m = fw.m
    items = line_items(5)
    fw.host = host  # HostFirmware's helpers now sign everything they send
    ack = fw.upload(items, traj_id=3)
    assert ack.result == 0
    # an unsigned upload is refused at COUNT; the loaded trajectory stays
    fw.host = unsigned(m)
    fw.take()
    send(fw, fw.host, m.MAVLink_scout_traj_count_message(1, 1, 4, 5, 0.0))
    acks = fw.take("SCOUT_TRAJ_ACK")
    assert (acks[0].traj_id, acks[0].result) == (4, TRAJ_ERR_AUTH)
    st = status(fw)
    assert (st.traj_id, st.traj_count) == (3, 5)
    # parameters: unsigned PARAM_SET answered with the unchanged value, signed one applied
    send(fw, fw.host, m.MAVLink_param_set_message(1, 1, b"TELEM_RATE_HZ", 5.0, 9))
    assert fw.take("PARAM_VALUE")[-1].param_value == 20.0
    send(fw, host, m.MAVLink_param_set_message(1, 1, b"TELEM_RATE_HZ", 5.0, 9))
    assert fw.take("PARAM_VALUE")[-1].param_value == 5.0
    # reading parameters needs no signature
    send(fw, fw.host, m.MAVLink_param_request_read_message(1, 1, b"TELEM_RATE_HZ", -1))
    assert fw.take("PARAM_VALUE")[-1].param_value == 5.0
    # a run needs signed heartbeats: unsigned ones do not count as the host's
    fw.host = host
    fw.heartbeat()
    ack = fw.command(START, nonce=10, traj_id=3)
    assert ack.result == 0
    unsigned_hb = m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    for _ in range(4):
        send(fw, unsigned(m), unsigned_hb, 200)
    assert fw.lib.app_state() == ST_HOLD
    assert status(fw).flags & 16  # HOLD_LINK


def test_setup_signing_needs_the_current_key(fw):
    host = provision(fw)
    fw.take()
    # an unsigned new key: refused, the old one stays
    send(fw, unsigned(fw.m), fw.m.MAVLink_setup_signing_message(1, 1, list(OTHER_KEY), T0), 300)
    assert any("refused" in t.text for t in fw.take("STATUSTEXT"))
    assert command(fw, host, DETACH, 1)[0].result == 0
    # signed with the current key: a new key
    send(fw, host, fw.m.MAVLink_setup_signing_message(1, 1, list(OTHER_KEY), 0), 300)
    assert command(fw, host, ATTACH, 2)[0].result == CR_AUTH
    other = signer(fw.m, OTHER_KEY, host.signing.timestamp)
    assert command(fw, other, ATTACH, 3)[0].result == 0
    # all-zero key and timestamp (signed): signing off, unsigned frames taken again
    send(fw, other, fw.m.MAVLink_setup_signing_message(1, 1, [0] * 32, 0), 300)
    assert "Scout: signing off" in [t.text for t in fw.take("STATUSTEXT")]
    assert command(fw, unsigned(fw.m), DETACH, 4)[0].result == 0
    fw.boot(keep_eeprom=True)
    assert status(fw).signing == 0


def test_replay_after_reset_refused(fw):
    host = provision(fw)
    fw.heartbeat()
    start_like = send(fw, host, fw.m.MAVLink_scout_command_message(1, 1, DETACH, 1, 0), 100)
    assert fw.lib.app_state() == ST_DETACHED
    hb = send(fw, host, fw.m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    fw.step(100)  # the command's timestamp was saved at once
    ee = eeprom(fw)
    saved = max(int.from_bytes(ee[a + 1:a + 7], "little") for a in (TS_ADDR0, TS_ADDR1)
                if ee[a] == ord("T"))
    assert saved == T0 + 1000  # the DETACH's
    fw.boot(keep_eeprom=True)  # a reset: stream table lost, timestamps restored
    command(fw, host, ATTACH, 2)
    assert fw.lib.app_state() == ST_IDLE
    fw.boot(keep_eeprom=True)
    assert fw.lib.app_state() == ST_IDLE
    fw.take()
    fw.send_bytes(start_like)  # the old DETACH, replayed after the reset
    fw.step(30)
    assert fw.take("SCOUT_COMMAND_ACK") == [] and fw.lib.app_state() == ST_IDLE
    assert status(fw).rx_replay == 1
    # heartbeats are not saved at once, but at least once a minute while signed frames arrive
    fw.host = host
    fw.step(61_000, heartbeat_every=1000)
    ee = eeprom(fw)
    saved2 = max(int.from_bytes(ee[a + 1:a + 7], "little") for a in (TS_ADDR0, TS_ADDR1)
                 if ee[a] == ord("T"))
    assert saved2 > saved + 50
    del hb


def test_torn_key_write_keeps_the_old_key(fw):
    host = provision(fw)
    # a new key, with a reset after the first few EEPROM writes of its record
    before = eeprom(fw)
    send(fw, host, fw.m.MAVLink_setup_signing_message(1, 1, list(OTHER_KEY), 0), 0)
    for _ in range(200):  # the frame's check runs in steps; stop at the first EEPROM write
        fw.step(1)
        if eeprom(fw) != before:
            break
    fw.step(1)
    fw.boot(keep_eeprom=True)
    assert eeprom(fw) != before  # the write had begun
    assert status(fw).signing == 1
    assert command(fw, host, DETACH, 5)[0].result == 0  # the old key is in force
    assert command(fw, signer(fw.m, OTHER_KEY, T0 + 9000), ATTACH, 6)[0].result == CR_AUTH


def test_unreadable_key_records_fail_closed(fw):
    provision(fw)
    ee = fw.arr("stub_eeprom", ctypes.c_uint8, 4096)
    for a in (KEY_ADDR0, KEY_ADDR1):
        ee[a + 10] ^= 0xFF  # both copies damaged (the writer never does this: EEPROM wear)
    fw.boot(keep_eeprom=True)
    st = status(fw)
    assert st.signing == 2
    assert command(fw, unsigned(fw.m), DETACH, 1)[0].result == CR_AUTH
    assert command(fw, signer(fw.m), DETACH, 2)[0].result == CR_AUTH
    send(fw, unsigned(fw.m), fw.m.MAVLink_setup_signing_message(1, 1, list(KEY), T0), 300)
    assert status(fw).signing == 2  # no way in over the link


def test_telemetry_stays_unsigned_and_readable(fw):
    host = provision(fw)
    fw.host = host
    fw.step(1100, heartbeat_every=200)
    raw = bytearray()
    tx = fw.var("stub_tx_len", ctypes.c_uint32)
    for _ in range(1100):
        fw.var("stub_ms", ctypes.c_uint32).value += 1
        fw.lib.app_poll()
        if fw.lib.app_control_due():
            fw.lib.app_control_update()
        raw += bytes(fw.arr("stub_tx", ctypes.c_uint8, tx.value))
        tx.value = 0
    for reader in (fw.m.MAVLink(None), signer(fw.m)):  # a stock parser; one with the key
        reader.robust_parsing = True
        if reader.signing.secret_key:
            reader.signing.allow_unsigned_callback = lambda mav, msgid: True
        msgs = reader.parse_buffer(bytes(raw)) or []
        kinds = {x.get_type() for x in msgs}
        assert {"HEARTBEAT", "SCOUT_STATUS", "SCOUT_TELEMETRY"} <= kinds and "BAD_DATA" not in kinds
        assert all(x._header.incompat_flags == 0 for x in msgs)  # none carries a signature


def test_deferred_check_and_counters_survive_reset_stats(fw):
    host = provision(fw)
    fw.host = host
    fw.heartbeat()
    command(fw, unsigned(fw.m), DETACH, 1)
    assert status(fw).rx_unsigned == 1
    assert command(fw, host, 8, 2)[0].result == 0  # RESET_STATS (signed)
    assert status(fw).rx_unsigned == 0
    # a signed frame is held and checked in steps between control updates (a step runs only
    # with slack before the next update is due), and no bytes are taken while a frame is held
    # (main.c leaves them in the UART ring meanwhile)
    lib = fw.lib
    lib.app_rx_ready.restype = ctypes.c_uint8
    fw.take()
    while not fw.take("SCOUT_TELEMETRY"):  # a control update just ran
        fw.step(1)
    updates = fw.var("stub_marker_update_edges", ctypes.c_uint32)
    sigs = fw.var("stub_marker_sig_edges", ctypes.c_uint32)
    u0, s0 = updates.value, sigs.value
    for b in fw.m.MAVLink_scout_command_message(1, 1, ATTACH, 3, 0).pack(host):
        lib.app_rx_byte(b)
    assert lib.app_rx_ready() == 0  # held
    trace = []  # (update edges, check edges) after each ms, until the answer
    for _ in range(200):
        fw.step(1)
        trace.append((updates.value - u0, sigs.value - s0))
        if fw.received and any(m.get_type() == "SCOUT_COMMAND_ACK" for m in fw.received):
            break
    assert updates.value % 2 == 0 and sigs.value % 2 == 0  # every marker span closed
    steps = (sigs.value - s0) // 2
    assert steps >= 2  # the check ran in several steps, not in one go
    assert lib.app_rx_ready() == 1  # bytes are taken again once the verdict is out
    assert fw.take("SCOUT_COMMAND_ACK")[-1].result == 0
    send(fw, fw.host, fw.m.MAVLink_param_request_read_message(1, 1, b"CTRL_PERIOD_MS", -1))
    period = round(fw.take("PARAM_VALUE")[-1].param_value)
    # the updates kept their schedule (one per CTRL_PERIOD_MS) while the check ran
    assert trace[-1][0] // 2 >= len(trace) // period - 1
