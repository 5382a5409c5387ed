"""scout-bridge against the purpose-built test firmware (tests/hil/fw/hil_testfw.c)."""

import struct
import threading
import time

import numpy as np
import pytest
import serial

from scout_hil.bridge import Bridge, BridgeError
from scout_hil.protocol import ATTACHED, CPU_DONE, RESET_EXTERNAL, RESET_WATCHDOG, TRUNCATED

ESC = b"\x1b"
BOOT_US = [1000, 1200, 1400, 1600, 1800, 2000]
F = 16_000_000
MS = 16_000                      # cycles per millisecond
IDLE_MV = [2500] * 6
MCUSR_PORF, MCUSR_EXTRF, MCUSR_WDRF = 0x01, 0x02, 0x08


def start(bridge_exe, fw, **kw):
    kw.setdefault("uart", "stream")
    return Bridge(fw, bridge=bridge_exe, timeout=20.0, **kw)


def run_until(b, want: bytes, *, limit_ms=200, adc=IDLE_MV, first=b"", cycles=MS):
    """Tick until `want` has appeared in the UART output; returns (output, replies)."""
    out, replies = bytearray(), []
    send = first
    for _ in range(limit_ms * MS // cycles):
        r = b.tick(adc, cycles, send)
        send = b""
        out += r.uart_out
        replies.append(r)
        if want in out:
            return bytes(out), replies
    raise AssertionError(f"{want!r} not seen; got {bytes(out)!r}")


def more_until(b, out: bytes, want: bytes, limit_ms=20) -> bytes:
    """Extend `out` with further ticks' UART output until `want` is in it."""
    out = bytearray(out)
    for _ in range(limit_ms):
        if want in out:
            return bytes(out)
        out += b.tick(IDLE_MV).uart_out
    raise AssertionError(f"{want!r} not seen; got {bytes(out)!r}")


def boot(b):
    out, _ = run_until(b, b"BOOT", limit_ms=20)
    return out


def test_boot_banner_and_echo(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        out, _ = run_until(b, b"BOOT" + bytes([MCUSR_PORF]), limit_ms=20)
        assert out == b"BOOT\x01"
        msg = bytes(range(32, 127)) * 4          # 380 bytes: more than the UART's 64-byte FIFO
        out, replies = run_until(b, msg, first=msg, limit_ms=200)
        assert out == msg
        assert replies[-1].rx_dropped_total == 0 and replies[-1].rx_pending == 0
        assert replies[-1].tx_total == 5 + len(msg)


def test_pulse_widths_and_frame(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        boot(b)
        rises = [[] for _ in range(6)]
        widths = [[] for _ in range(6)]
        for _ in range(100):
            r = b.tick(IDLE_MV)
            for i, s in enumerate(r.servos):
                if s.n_new:
                    rises[i].append(s.last_rise)
                    widths[i].append(s.width_cycles)
        for i in range(6):
            assert r.servos[i].attached
            assert len(widths[i]) >= 4
            assert np.all(np.abs(np.array(widths[i]) / 16 - BOOT_US[i]) <= 0.5), (i, widths[i])
            frames = np.diff(rises[i]) / 16
            assert np.all(np.abs(frames - 20000) <= 0.5), (i, frames)


def test_pulse_update_at_frame_boundary(bridge_exe, test_fw):
    """New widths land whole: every pulse is either the old or the new width, never a runt."""
    new = [1500, 900, 2100, 1234, 2400, 600]
    with start(bridge_exe, test_fw) as b:
        boot(b)
        for _ in range(30):
            b.tick(IDLE_MV)
        cmd = ESC + b"W" + struct.pack("<6H", *new)
        seen = [[] for _ in range(6)]
        send = cmd
        for k in range(200):
            r = b.tick(IDLE_MV, 3 * MS + 7, send)      # odd tick length: edges fall anywhere
            send = b""
            for i, s in enumerate(r.servos):
                if s.n_new:
                    seen[i].append(s.width_cycles / 16)
        for i in range(6):
            w = np.array(seen[i])
            ok = (np.abs(w - BOOT_US[i]) <= 0.5) | (np.abs(w - new[i]) <= 0.5)
            assert ok.all(), (i, w)
            assert abs(w[-1] - new[i]) <= 0.5
            # once switched it stays switched
            first_new = np.argmax(np.abs(w - new[i]) <= 0.5)
            assert np.all(np.abs(w[first_new:] - new[i]) <= 0.5)


def test_adc_readback(bridge_exe, test_fw):
    rng = np.random.default_rng(3)
    with start(bridge_exe, test_fw) as b:
        boot(b)
        for _ in range(5):
            mv = [int(x) for x in rng.integers(0, 5001, 6)]
            out, _ = run_until(b, b"A", adc=mv, first=ESC + b"A")
            data = out[out.index(b"A") + 1:]
            while len(data) < 12:
                data += b.tick(mv).uart_out
            counts = struct.unpack("<6H", data[:12])
            assert list(counts) == [v * 1023 // 5000 for v in mv]


def test_marker_edges(bridge_exe, test_fw):
    n = 1000
    with start(bridge_exe, test_fw) as b:
        boot(b)
        _, replies = run_until(b, b"m", first=ESC + b"M" + struct.pack("<H", n))
        ev = [e for r in replies for e in r.markers]
        assert [(i, lvl) for _, i, lvl in ev] == [(0, 1), (1, 1), (1, 0), (0, 0)]
        c = [cyc for cyc, _, _ in ev]
        assert c[0] < c[1] < c[2] < c[3]
        assert abs((c[2] - c[1]) - 4 * n) <= 8         # _delay_loop_2: 4 cycles per iteration
        assert (c[3] - c[0]) - (c[2] - c[1]) <= 16     # PA0 encloses PA1 by a few instructions


def test_watchdog_reset(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        boot(b)
        out, replies = run_until(b, b"BOOT" + bytes([MCUSR_WDRF]), first=ESC + b"R", limit_ms=100)
        resets = [e for r in replies for e in r.resets]
        assert len(resets) == 1
        cycle, kind, mcusr = resets[0]
        assert kind == RESET_WATCHDOG and mcusr & MCUSR_WDRF
        # WDTO_15MS is 2048 << 1 cycles of the 128 kHz oscillator: 16 ms
        for _ in range(60):
            r = b.tick(IDLE_MV)
        assert all(s.attached for s in r.servos)
        assert all(abs(r.width_us(i) - BOOT_US[i]) <= 0.5 for i in range(6))
        assert not r.resets


def test_external_reset_cuts_pulse(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        boot(b)
        for _ in range(40):
            r = b.tick(IDLE_MV)
        s5 = r.servos[5]                       # 2000 us pulse, 20 ms frame
        next_rise = s5.last_rise + 20000 * 16
        while next_rise <= b.cycle:
            next_rise += 20000 * 16
        # tick up to 1 ms before that rise, then reset 1000 us into the pulse
        while b.cycle + MS < next_rise - MS:
            b.tick(IDLE_MV)
        at = next_rise + 1000 * 16 - b.cycle
        r = b.tick(IDLE_MV, at + MS, reset_at=at)
        assert len(r.resets) == 1
        cycle, kind, mcusr = r.resets[0]
        assert kind == RESET_EXTERNAL and mcusr & MCUSR_EXTRF
        s = r.servos[5]
        assert s.flags & TRUNCATED
        assert abs(s.width_cycles - 1000 * 16) <= 8
        out = bytes(r.uart_out)
        while len(out) < 5:
            out += b.tick(IDLE_MV).uart_out
        assert out == b"BOOT" + bytes([MCUSR_EXTRF])


def test_detach_and_halt(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        boot(b)
        for _ in range(30):
            r = b.tick(IDLE_MV)
        assert all(s.attached for s in r.servos)
        run_until(b, b"d", first=ESC + b"D")
        for _ in range(40):
            r = b.tick(IDLE_MV)
        assert not any(s.flags & ATTACHED for s in r.servos)
        # halt: interrupts off and sleep; simulated time still passes, a reset revives the core
        b.tick(IDLE_MV, MS, ESC + b"H")
        r = b.tick(IDLE_MV, 5 * MS)
        assert r.cpu_state == CPU_DONE
        c0 = r.cycle
        r = b.tick(IDLE_MV, 5 * MS)
        assert r.cycle >= c0 + 5 * MS
        r = b.tick(IDLE_MV, MS, reset_at=10)
        assert r.cpu_state != CPU_DONE
        more_until(b, r.uart_out, b"BOOT" + bytes([MCUSR_EXTRF]))


def test_rx_before_receiver_enabled(bridge_exe, test_fw):
    """Bytes on the wire before the firmware enables its receiver are lost, unless --hold-rx."""
    with start(bridge_exe, test_fw) as b:
        r = b.tick(IDLE_MV, MS, b"early")
        out = more_until(b, r.uart_out, b"BOOT")
        out += b"".join(b.tick(IDLE_MV).uart_out for _ in range(5))
        assert r.rx_dropped_total == 5
        assert b"early" not in out
    with start(bridge_exe, test_fw, hold_rx=True) as b:
        r = b.tick(IDLE_MV, MS, b"early")
        assert r.rx_dropped_total == 0
        out = more_until(b, r.uart_out, b"early")
        assert out == b"BOOT\x01early"


def test_deterministic(bridge_exe, test_fw):
    def script(mode):
        log = bytearray()
        with start(bridge_exe, test_fw, uart=mode, log=log) as b:
            rng = np.random.default_rng(11)
            for k in range(400):
                mv = [int(x) for x in rng.integers(0, 5001, 6)]
                data = b""
                if mode == "stream":
                    data = {20: b"abc", 50: ESC + b"A", 90: ESC + b"W" + struct.pack("<6H", *[1500] * 6),
                            150: ESC + b"M\x10\x00", 200: ESC + b"R", 300: ESC + b"A"}.get(k, b"")
                b.tick(mv, MS + (k % 7) * 13, data, reset_at=5000 if k == 260 else None)
        return bytes(log)

    a, b_ = script("stream"), script("stream")
    assert len(a) > 400 * 100
    assert a == b_
    assert script("pty") == script("pty")


def test_pty_round_trips(bridge_exe, test_fw):
    with start(bridge_exe, test_fw, uart="pty") as b:
        assert b.pty and b.pty.startswith("/dev/pts/")
        stop = threading.Event()
        errors = []

        def lockstep():
            try:
                while not stop.is_set():
                    b.tick(IDLE_MV)
            except BridgeError as e:          # pragma: no cover - reported below
                errors.append(e)

        port = serial.Serial(b.pty, 115200, timeout=2.0)
        th = threading.Thread(target=lockstep, daemon=True)
        th.start()
        try:
            assert port.read(5) == b"BOOT\x01"
            for i in range(200):
                byte = bytes([33 + i % 90])
                port.write(byte)
                assert port.read(1) == byte, i
            block = bytes(range(33, 123)) * 3
            port.write(block)
            assert port.read(len(block)) == block
        finally:
            stop.set()
            th.join(timeout=10)
            port.close()
        assert not errors


def test_faster_than_real_time_when_sleeping(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        boot(b)
        t0 = time.perf_counter()
        for _ in range(100):
            b.tick(IDLE_MV, 10 * MS)                # 1 s simulated
        assert time.perf_counter() - t0 < 0.5
        run_until(b, b"s", first=ESC + b"S\x00")   # busy polling from now on
        t0 = time.perf_counter()
        for _ in range(20):
            r = b.tick(IDLE_MV, 10 * MS)
        assert time.perf_counter() - t0 < 5.0
        assert all(s.attached for s in r.servos)


def test_peek_and_protocol_errors(bridge_exe, test_fw):
    with start(bridge_exe, test_fw) as b:
        boot(b)
        ddrh, = b.peek(0x101, 1)                   # DDRH: PH3..5 outputs
        assert ddrh & 0x38 == 0x38
        with pytest.raises(BridgeError, match="PEEK outside"):
            b.peek(0x2200, 4)
    with start(bridge_exe, test_fw) as b:
        b._write(struct.pack("<BBH", 0x01, 0, 22) + struct.pack("<II6HH", 0, 0xFFFFFFFF, *IDLE_MV, 0))
        b._inflight += 1
        with pytest.raises(BridgeError, match="1..16000000"):
            b.recv_reply()
    with start(bridge_exe, test_fw, uart="pty") as b:
        with pytest.raises(ValueError):
            b.send_tick(IDLE_MV, MS, b"x")


def test_eeprom_survives_runs(bridge_exe, test_fw, tmp_path):
    ee = tmp_path / "eeprom.bin"
    with start(bridge_exe, test_fw, eeprom=ee) as b:
        boot(b)
        run_until(b, b"e", first=ESC + b"E" + struct.pack("<HB", 0x123, 0x5A), limit_ms=50)
        for _ in range(10):
            b.tick(IDLE_MV)
    assert ee.stat().st_size == 4096
    data = ee.read_bytes()
    assert data[0x123] == 0x5A and data[0x122] == 0xFF      # erased EEPROM reads 0xFF
    with start(bridge_exe, test_fw, eeprom=ee) as b:
        boot(b)
        out, _ = run_until(b, b"G", first=ESC + b"G" + struct.pack("<H", 0x123), limit_ms=50)
        out = more_until(b, out, b"G\x5a")
    ee.write_bytes(b"short")
    with pytest.raises(BridgeError, match="EEPROM"):
        start(bridge_exe, test_fw, eeprom=ee)


def test_missing_firmware(bridge_exe, tmp_path):
    with pytest.raises(BridgeError, match="cannot read firmware"):
        start(bridge_exe, tmp_path / "nope.elf")


def test_pacing_to_wall_time(bridge_exe, test_fw):
    with start(bridge_exe, test_fw, pace=4.0) as b:
        b.tick(IDLE_MV)                            # the pacing clock starts at the first tick
        t0 = time.perf_counter()
        for _ in range(100):
            b.tick(IDLE_MV, 10 * MS)               # 1 s simulated at 4x real time
        wall = time.perf_counter() - t0
    assert 0.24 < wall < 0.6


def test_pace_message_switches_pacing(bridge_exe, test_fw):
    """PACE: flat out for a while (e.g. the boot before a client may connect), then paced again
    with the pacing clock restarted (no burst to catch up with the unpaced part)."""
    with start(bridge_exe, test_fw, pace=4.0) as b:
        b.tick(IDLE_MV)
        b.set_pace(0.0)
        t0 = time.perf_counter()
        for _ in range(100):
            b.tick(IDLE_MV, 10 * MS)               # 1 s simulated, flat out
        flat = time.perf_counter() - t0
        b.set_pace(4.0)
        t0 = time.perf_counter()
        for _ in range(100):
            b.tick(IDLE_MV, 10 * MS)               # 1 s simulated at 4x real time
        paced = time.perf_counter() - t0
    assert paced > 0.24 and flat < paced
    with start(bridge_exe, test_fw) as b:
        b._write(struct.pack("<BBH", 0x04, 0, 4) + b"\0\0\0\0")
        with pytest.raises(BridgeError, match="PACE payload"):
            b.tick(IDLE_MV)


def test_injected_watchdog_reset(bridge_exe, test_fw):
    """A TICK can inject a watchdog time-out (reset_at bits 24..31 = 1): the core resets with
    MCUSR.WDRF, reported as kind watchdog, exactly as simavr's own watchdog reset."""
    with start(bridge_exe, test_fw) as b:
        boot(b)
        r = b.tick(IDLE_MV, MS, reset_at=100, reset_kind="watchdog")
        assert len(r.resets) == 1
        cycle, kind, mcusr = r.resets[0]
        assert kind == RESET_WATCHDOG and mcusr & MCUSR_WDRF and not mcusr & MCUSR_EXTRF
        out = bytes(r.uart_out)
        while len(out) < 5:
            out += b.tick(IDLE_MV).uart_out
        assert out == b"BOOT" + bytes([MCUSR_WDRF])
        with pytest.raises(ValueError):
            b.tick(IDLE_MV, MS, reset_at=10, reset_kind="brownout")
