"""The board as shipped: the stock stk500v2 bootloader (Debian's arduino-core-avr) in the boot
section, flashed with the real avrdude through a pty, auto-reset on port open, and what each
kind of reset then does.

References: the ATmega2560 datasheet (start-up time-out 14 CK + 65 ms for the shipped fuses
SUT = 11, CKSEL = 1111: table 10-4; MCUSR, section 12) and the bootloader's source
(stk500boot.c: it waits ~1 s for an upload after any reset but a watchdog's, with the servo pins
as inputs). The firmware's pulses are measured on the simulated pins.
"""
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

import scout_hil
from buildlock import locked_run
from scout_model import Payload
from scout_hil.protocol import RESET_PORT_OPEN
from scout_hil.sim import HilSim
from scout_host.link import Link, dialect

REPO = Path(__file__).resolve().parents[2]
BOOTLOADER = Path("/usr/share/arduino/hardware/arduino/avr/bootloaders/stk500v2/"
                  "stk500boot_v2_mega2560.hex")
F_CPU = 16_000_000
T_OUT_S = 0.065            # the fuses' reset time-out (datasheet table 10-4)
FRAME_S = 0.020


@pytest.fixture(scope="module")
def flashed(tmp_path_factory, bridge_exe):
    """A board flashed the way a user does it: the simulator in bootloader mode on a pty,
    `make flash PORT=<pty>` (scout-host flash, the real avrdude), then the simulator stopped:
    its flash file is the board's flash from then on."""
    if not BOOTLOADER.exists():
        pytest.fail(f"{BOOTLOADER} missing: `make deps` installs arduino-core-avr")
    flash = tmp_path_factory.mktemp("board") / "mega2560.flash"
    # what `make flash` builds, built first under the tests' make lock (tests/buildlock.py), so
    # that the flash itself builds nothing while another test's make may run
    pre = locked_run(["make", "-s", "-C", str(REPO), "firmware"], capture_output=True, text=True)
    assert pre.returncode == 0, pre.stdout[-3000:] + pre.stderr[-3000:]
    with scout_hil.start(board="stock", flash=flash, uart="pty", pace=1.0, boot_s=0.2,
                         process=True) as run:
        proc = subprocess.run(["make", "-s", "-C", str(REPO), "flash", f"PORT={run.port}"],
                              capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert flash.stat().st_size == 256 * 1024
    return flash, proc.stdout


def test_flash_then_run_on_the_stock_board(flashed, tmp_path):
    """The whole first hour: avrdude writes and verifies through the bootloader, and after a
    power cycle (a new simulator on the same flash) scout-host runs line_traj on that board."""
    flash, out = flashed
    assert "avrdude: verifying flash memory" in out and "bytes of flash verified" in out
    assert "flashed and verified" in out
    with scout_hil.start(board="stock", flash=flash, uart="pty", pace=1.0, q0="line_traj",
                         process=True) as run:
        proc = subprocess.run([sys.executable, "-m", "scout_host", "run", "line_traj", "--port",
                               run.port, "--out", str(tmp_path / "run")],
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "outcome: SUCCESS" in proc.stdout
    assert "restarted the board" in proc.stdout           # the open reset it, and it said so


def _pulse_times(sim, seconds, channels=range(3)):
    """(rise time s, channel) of every complete pulse while running `seconds`."""
    out = []
    for _ in range(int(round(seconds / sim.dt))):
        r = sim.step()
        for c in channels:
            s = r.servos[c]
            if s.n_new:
                out.append((s.last_rise / F_CPU, c))
    return out


def _statuses(raw: bytes):
    m = dialect.load()
    mav = m.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    return [x for x in mav.parse_buffer(raw) or [] if x.get_type() == "SCOUT_STATUS"]


@pytest.mark.parametrize("kind,cause,warm", [
    ("watchdog", 0x28, True),      # the bootloader's jump lands on the firmware's pad: at once
    ("pin", 0x26, False),          # pin / DTR / brown-out: the bootloader waits first
    ("brown-out", 0x26, False),
    ("power-on", 0x21, False),     # RAM lost: power-on
])
def test_resets_behind_the_bootloader(flashed, tmp_path, kind, cause, warm):
    flash = tmp_path / "mega2560.flash"
    shutil.copy(flashed[0], flash)
    t_reset = 2.0
    with HilSim(None, board="stock", flash=flash, uart="stream", arms="left",
                payload=Payload.point_masses(0.09)) as sim:
        sim.schedule_reset(int(t_reset * F_CPU), kind)
        raw = bytearray()
        sim.on_reply = lambda s, r: raw.extend(r.uart_out)
        pulses = _pulse_times(sim, t_reset + 2.0)
        assert [k for _, k, _ in sim.resets] == [{"watchdog": 1, "pin": 2, "brown-out": 4,
                                                 "power-on": 5}[kind]]
    after = [t for t, _ in pulses if t > t_reset]
    before = [t for t, _ in pulses if t <= t_reset]
    assert before and after
    gap = after[0] - before[-1]
    st = _statuses(bytes(raw))
    rebooted = [b for a, b in zip(st, st[1:]) if b.time_boot_ms < a.time_boot_ms]
    assert len(rebooted) == 1
    first_boot, second_boot = st[0], rebooted[0]
    assert first_boot.reset_cause == 0x21            # the simulator's start is a power-on
    assert second_boot.reset_cause == cause
    assert bool(second_boot.flags & 512) == warm     # SCOUT_FLAG_WARM_RESUME
    if warm:    # the time-out, then the pad: the pulses continue within one more frame
        assert T_OUT_S < gap < T_OUT_S + FRAME_S + 0.005, gap
    else:       # the time-out, the bootloader's wait (~0.9 s), the boot window
        assert 0.6 < gap < 1.5, gap


def test_port_open_resets_the_board(elf_200hz):
    """Opening the pty is the DTR pulse: with auto-reset on, the board resets (a direct board:
    the firmware reports the reset pin and resumes its pulses); with it off, nothing happens."""
    for auto in (True, False):
        with scout_hil.start(elf_200hz, uart="pty", pace=1.0, auto_reset=auto, boot_s=0.5) as run:
            n0 = len(run.sim.resets)
            with serial.Serial(run.port, 115200, timeout=0):
                time.sleep(0.3)
            kinds = [k for _, k, _ in run.sim.resets[n0:]]
        assert kinds == ([RESET_PORT_OPEN] if auto else []), (auto, kinds)


def test_host_link_waits_for_the_firmware_and_skips_the_bootloaders_wait(flashed, tmp_path):
    """scout-host's link on the stock board: opening the port resets it; nothing in MAVLink is
    sent before the firmware is heard; the bootloader's leave message starts the firmware in a
    fraction of its ~0.9 s wait (and without it the whole wait is seen)."""
    booted = {}
    for nudge in (True, False):
        flash = tmp_path / f"f{nudge}.flash"
        shutil.copy(flashed[0], flash)
        with scout_hil.start(board="stock", flash=flash, uart="pty", pace=1.0, boot_s=1.5,
                             process=True) as run:
            events = []
            link = Link(run.port, boot_nudge=nudge)
            link.taps.append(lambda d, buf: events.append(d))
            try:
                fw = link.connect(5.0)
                link.pump(0.3)
            finally:
                link.close()
        assert fw.open_to_boot_s is not None        # the open reset it, and the link saw that
        assert events[0] == "rx" and "tx" in events  # MAVLink only after the firmware spoke
        booted[nudge] = fw.open_to_boot_s
    assert T_OUT_S < booted[True] < 0.4, booted
    assert 0.8 < booted[False] < 1.2, booted
