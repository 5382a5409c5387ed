"""scout_host.link's connection logic against a scripted firmware on a clock of its own
(fakefw.py): identification, what goes out before it, heartbeats, silence, commands with their
retries and timeouts, frame loss; and the serial port over a pty."""
import os
import time

import pytest

from fakefw import FW_COMPID, FW_SYSID, FakeFirmware, first, of_type
from scout_host.link import Link, LinkError, LinkLost, SerialPort
from scout_host.link import port as port_mod
from scout_host.link.bootloader import LEAVE

CMD_ATTACH = 5
pytestmark = pytest.mark.usefixtures("dialect_built")


def connected(**kw):
    fw = FakeFirmware(**kw)
    link = Link(fw, nonce=0)
    link.connect(2.0)
    return fw, link


def test_connect_identifies_the_firmware_and_sends_it_nothing_before():
    fw = FakeFirmware(boot_at=0.35)
    link = Link(fw, nonce=0)
    target = link.connect(2.0)
    assert (target.sysid, target.compid) == (FW_SYSID, FW_COMPID)
    assert target.status.get_type() == "SCOUT_STATUS"
    assert 0.35 < fw.t < 0.35 + 0.01                   # as soon as its first STATUS arrived
    # before that only the bootloader's "leave" message went out, every 100 ms from the open
    assert link.stats.boot_nudges == 4 and bytes(fw.raw) == LEAVE * 4
    assert fw.received == []                           # no MAVLink frame


def test_connect_says_what_was_seen_and_waits_on_the_ports_clock():
    fw = FakeFirmware()
    fw.quiet = lambda t: True
    t0 = time.monotonic()
    with pytest.raises(LinkError, match="nothing was received"):
        Link(fw).connect(3.0)
    assert 3.0 <= fw.t < 3.06 and time.monotonic() - t0 < 2.0     # polls of at most 50 ms
    fw = FakeFirmware()
    fw.drop_tx = of_type("SCOUT_STATUS")
    with pytest.raises(LinkError, match=r"HEARTBEATs from \[\(1, 1\)\] but no SCOUT_STATUS"):
        Link(fw).connect(1.5)


def test_heartbeats_keep_their_period_until_stopped():
    fw, link = connected()
    t_connect = fw.t
    link.pump(1.0)
    beats = [t for t, _ in fw.sent_by_host("HEARTBEAT")]
    assert beats[0] - t_connect <= 0.002                 # the first one at once
    gaps = [b - a for a, b in zip(beats, beats[1:])]
    assert len(beats) in (10, 11) and all(0.1 - 1e-9 <= g <= 0.101 + 1e-9 for g in gaps), gaps
    link.heartbeats = False
    n = len(beats)
    link.pump(1.0)
    assert len(fw.sent_by_host("HEARTBEAT")) == n


def test_command_is_resent_until_acknowledged():
    fw, link = connected()
    fw.drop_rx = first(2, of_type("SCOUT_COMMAND"))
    ack = link.command(CMD_ATTACH, timeout=0.5)
    sent = fw.sent_by_host("SCOUT_COMMAND")
    assert [x.nonce for _, x in sent] == [1, 1, 1] and ack.nonce == 1 and ack.command == CMD_ATTACH
    assert [round(b[0] - a[0], 3) for a, b in zip(sent, sent[1:])] == [0.5, 0.5]
    assert link.stats.retries == 2
    assert link.stats.rtt == []           # Karn's rule: the ack of a resent command is not timed
    assert link.command(CMD_ATTACH).nonce == 2            # each command a new nonce
    assert link.stats.rtt == [pytest.approx(fw.latency, abs=0.0015)]   # sent once: timed


def test_command_without_answer_gives_up_after_its_tries():
    fw, link = connected()
    fw.drop_rx = of_type("SCOUT_COMMAND")
    t0 = fw.t
    with pytest.raises(LinkLost, match=r"no acknowledgement of ATTACH after 3 tries \(0.2 s each\)"):
        link.command(CMD_ATTACH, timeout=0.2, retries=2)
    assert fw.t - t0 == pytest.approx(0.6, abs=0.003)
    assert len(fw.sent_by_host("SCOUT_COMMAND")) == 3 and link.stats.retries == 2


def test_a_silent_board_gets_no_mavlink_only_the_bootloader_nudge():
    fw, link = connected()
    link.pump(0.5)
    t_off = fw.t
    fw.quiet = lambda t: t_off <= t < t_off + 1.0      # a reset: the board says nothing for 1 s
    with pytest.raises(LinkLost):
        link.command(CMD_ATTACH, timeout=0.2, retries=2)
    frames = [t for t, _ in fw.received if t_off + 0.3 < t < t_off + 1.0]
    assert frames == [] and link.stats.held_back > 0
    assert link.stats.boot_nudges >= 5                  # every 100 ms while silent
    link.pump(0.5)
    assert [t for t, _ in fw.sent_by_host("HEARTBEAT") if t > t_off + 1.0]   # back: beats again
    assert link.command(CMD_ATTACH).result == 0


def test_lost_frames_are_counted_from_the_sequence_numbers():
    fw, link = connected()
    link.pump(0.5)
    fw.drop_tx = first(7, of_type("SCOUT_TELEMETRY"))
    link.pump(1.5)
    assert link.stats.lost_frames == 7 and link.stats.invalid_frames == 0


def test_serial_port_over_a_pty():
    master, slave = os.openpty()
    try:
        p = SerialPort(os.ttyname(slave))
        os.write(master, b"hello")
        assert p.recv(1.0) == b"hello"
        t0 = time.monotonic()
        assert p.recv(0.05) == b"" and 0.04 < time.monotonic() - t0 < 0.5
        p.write(b"abc")
        assert os.read(master, 10) == b"abc"
        p.close()
    finally:
        os.close(master)
        os.close(slave)


def test_serial_port_on_another_clock(monkeypatch):
    """A wait on another clock (the simulator's) ends by that clock, in short wall slices;
    a clock that stops is reported, not waited on for ever."""
    master, slave = os.openpty()
    try:
        ticks = iter(range(1000))
        p = SerialPort(os.ttyname(slave), clock=lambda: next(ticks) * 0.01)   # 10 ms a look
        t0 = time.monotonic()
        assert p.recv(0.1) == b"" and time.monotonic() - t0 < 0.1
        monkeypatch.setattr(port_mod, "CLOCK_STALL_S", 0.05)
        p.clock = lambda: 1.0
        with pytest.raises(LinkLost, match="clock stopped"):
            p.recv(1.0)
        p.close()
    finally:
        os.close(master)
        os.close(slave)


def test_serial_port_refuses_what_is_not_one(tmp_path):
    with pytest.raises(LinkError, match="does not exist"):
        SerialPort(str(tmp_path / "ttyNONE"))
    (tmp_path / "file").write_text("")
    with pytest.raises(LinkError, match="not a serial port"):
        SerialPort(str(tmp_path / "file"))
