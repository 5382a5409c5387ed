"""Helpers of the firmware tests: make, the host-compiled core via ctypes, a host-side driver of the
firmware logic, and the simavr harness runner."""
import ctypes
import os
import subprocess
from pathlib import Path

import pytest

from buildlock import locked_run

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
GEN = BUILD / "gen"
FW_SRC = ROOT / "firmware" / "src"
HOST_DIR = BUILD / "firmware-host"
HOST_HAL = Path(__file__).resolve().with_name("host_hal.c")

NCH = 6
TRAJ_CAPACITY = 64
P_COUNT = 70


def build_core(lib=HOST_DIR / "libscout_core.so"):
    """firmware/src/core + the generated law + tests/firmware/host_hal.c as a host shared library
    (gcc, UBSan); the headers must have been generated (`make firmware`). Returns its path."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    tmp = lib.with_name(f"{lib.stem}.{os.getpid()}.tmp{lib.suffix}")
    sources = sorted((FW_SRC / "core").glob("*.c")) + [GEN / "scout_law.c", HOST_HAL]
    cmd = ["gcc", "-std=gnu11", "-O1", "-g", "-fPIC", "-shared",
           "-Wall", "-Wextra", "-Werror", "-Wshadow", "-Wno-unused-function",
           "-fsanitize=undefined", "-fno-sanitize-recover=undefined",
           f"-I{FW_SRC}", f"-I{GEN}", "-isystem", str(GEN / "mavlink"),
           *map(str, sources), "-o", str(tmp), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail("host build of the firmware core failed:\n" + proc.stderr)
    os.replace(tmp, lib)        # whole or not at all: another test process may be loading it
    return lib


def run_make(*targets):
    """Run the top Makefile (it includes firmware/firmware.mk); fail the test on error."""
    proc = locked_run(["make", "-s", "-C", str(ROOT), *targets], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"make {' '.join(targets)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc.stdout




class Waypoint(ctypes.Structure):
    _fields_ = [("t_ms", ctypes.c_uint16), ("q", ctypes.c_int16 * NCH), ("ff", ctypes.c_int8 * NCH)]


class Traj(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint16), ("count", ctypes.c_uint16), ("ff_scale", ctypes.c_float),
                ("wp", Waypoint * TRAJ_CAPACITY)]


class TrajSample(ctypes.Structure):
    """[1e-4 rad], [1e-3 rad/s], [1e-3 N m]"""
    _fields_ = [("q", ctypes.c_int16 * NCH), ("qd", ctypes.c_int16 * NCH),
                ("ff", ctypes.c_int16 * NCH)]


class ServoCal(ctypes.Structure):
    _fields_ = [("pmin", ctypes.c_uint16), ("pmax", ctypes.c_uint16), ("amin", ctypes.c_int32),
                ("k", ctypes.c_int32), ("dmax", ctypes.c_uint16)]


class PotCal(ctypes.Structure):
    _fields_ = [("k0", ctypes.c_int32), ("ki", ctypes.c_int16), ("kf", ctypes.c_uint16)]


class JointEst(ctypes.Structure):
    _fields_ = [("q", ctypes.c_int16), ("qd", ctypes.c_int16), ("qd4", ctypes.c_int32),
                ("primed", ctypes.c_uint8)]


class EstCfg(ctypes.Structure):
    _fields_ = [("vk", ctypes.c_int16), ("alpha", ctypes.c_uint16)]


def load_core(path):
    lib = ctypes.CDLL(str(path))
    sig = {
        "servo_ramp_step": (ctypes.c_uint16, [ctypes.c_uint16, ctypes.c_uint16, ctypes.c_uint8]),
        "servo_cal_init": (ctypes.c_uint8, [ctypes.POINTER(ServoCal), ctypes.c_uint16,
                                            ctypes.c_uint16, ctypes.c_float, ctypes.c_float]),
        "servo_angle_to_ticks": (ctypes.c_uint16, [ctypes.POINTER(ServoCal), ctypes.c_float]),
        "servo_ticks_to_angle": (ctypes.c_float, [ctypes.POINTER(ServoCal), ctypes.c_uint16]),
        "servo_units_to_ticks": (ctypes.c_uint16, [ctypes.POINTER(ServoCal), ctypes.c_int16]),
        "scout_map": (ctypes.c_int32, [ctypes.c_int32] * 5),
        "torque_to_mnm": (ctypes.c_int16, [ctypes.c_float]),
        "speed_from_torque": (ctypes.c_uint8, [ctypes.c_int16, ctypes.c_int16]),
        "pot_cal_init": (ctypes.c_uint8, [ctypes.POINTER(PotCal), ctypes.c_float, ctypes.c_float]),
        "pot_units": (ctypes.c_int16, [ctypes.POINTER(PotCal), ctypes.c_uint16]),
        "est_alpha": (ctypes.c_float, [ctypes.c_float, ctypes.c_float]),
        "est_config": (None, [ctypes.POINTER(EstCfg), ctypes.c_uint16, ctypes.c_float]),
        "est_update": (None, [ctypes.POINTER(JointEst), ctypes.c_int16, ctypes.POINTER(EstCfg)]),
        "traj_sample": (None, [ctypes.POINTER(Traj), ctypes.c_uint32,
                               ctypes.POINTER(ctypes.c_uint8), ctypes.POINTER(TrajSample)]),
        "traj_handoff": (None, [ctypes.POINTER(Traj), ctypes.c_int32, ctypes.c_uint8,
                                ctypes.c_int16 * NCH]),
        "traj_handoff_from": (None, [ctypes.POINTER(Traj), ctypes.c_int32, ctypes.c_uint8,
                                     ctypes.c_uint8, ctypes.c_int16 * NCH]),
        "traj_crc": (ctypes.c_uint16, [ctypes.POINTER(Traj)]),
        "crc16_buf": (ctypes.c_uint16, [ctypes.c_uint16, ctypes.c_char_p, ctypes.c_uint16]),
        "app_init": (None, [ctypes.c_uint8]),
        "reset_cause_of": (ctypes.c_uint8, [ctypes.c_uint8, ctypes.c_uint8]),
        "reset_allows_warm_resume": (ctypes.c_uint8, [ctypes.c_uint8]),
        "app_rx_byte": (None, [ctypes.c_uint8]),
        "app_control_due": (ctypes.c_uint8, []),
        "app_control_update": (None, []),
        "app_poll": (None, []),
        "app_state": (ctypes.c_uint8, []),
        "stub_reset": (None, []),
        "stub_servo_frame": (None, []),
    }
    for name, (res, args) in sig.items():
        fn = getattr(lib, name)
        fn.restype = res
        fn.argtypes = args
    return lib


# ---------------------------------------------------------------------------------------------
# The whole firmware logic on the host: app_* driven millisecond by millisecond, MAVLink in/out.

POT_GAIN = [1.2732395, 1.2732395, 1.2732395]
POT_OFFSET = [2.5, 4.5, 0.5]
START_POSE = [-0.6747, -2.4951, 2.3529, 0.6747, -2.4951, 2.3529]


def adc_sum(c, q):
    """ADC sum (4 samples) the firmware sees for joint angle q on channel c (default calibration)."""
    j = c % 3
    volts = POT_OFFSET[j] + POT_GAIN[j] * q
    return 4 * max(0, min(1023, round(volts * 1023 / 5.0)))


class HostFirmware:
    def __init__(self, lib, mavmod):
        self.lib = lib
        self.m = mavmod
        self.host = mavmod.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = mavmod.MAVLink(None)
        self.rx.robust_parsing = True
        self.received = []

    def var(self, name, ctype):
        return ctype.in_dll(self.lib, name)

    def arr(self, name, ctype, n):
        return (ctype * n).in_dll(self.lib, name)

    @property
    def now(self):
        return self.var("stub_ms", ctypes.c_uint32).value

    def boot(self, reset_cause=1, angles=START_POSE, keep_eeprom=False, settle_ms=5):
        eeprom = bytes(self.arr("stub_eeprom", ctypes.c_uint8, 4096)) if keep_eeprom else None
        self.lib.stub_reset()
        if eeprom is not None:
            ctypes.memmove(self.arr("stub_eeprom", ctypes.c_uint8, 4096), eeprom, 4096)
        self.set_angles(angles)
        self.rx = self.m.MAVLink(None)
        self.rx.robust_parsing = True
        self.received = []
        self.lib.app_init(reset_cause)
        self.step(settle_ms)

    def set_angles(self, q):
        sums = self.arr("stub_adc_sum", ctypes.c_uint16, NCH)
        for c in range(NCH):
            sums[c] = adc_sum(c, q[c])

    def send(self, msg):
        self.send_bytes(msg.pack(self.host))

    def send_bytes(self, data):
        for b in data:
            self.lib.app_rx_byte(b)
        self.drain()

    def heartbeat(self):
        self.send(self.m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))

    def step(self, ms=1, heartbeat_every=0):
        ms_var = self.var("stub_ms", ctypes.c_uint32)
        count = self.var("stub_adc_count", ctypes.c_uint16)
        for _ in range(ms):
            ms_var.value += 1
            count.value = (count.value + 10) & 0xFFFF
            if heartbeat_every and ms_var.value % heartbeat_every == 0:
                self.heartbeat()
            if ms_var.value % 20 == 0:
                self.lib.stub_servo_frame()
            self.lib.app_poll()
            if self.lib.app_control_due():
                self.lib.app_control_update()
            self.drain()

    def drain(self):
        n = self.var("stub_tx_len", ctypes.c_uint32)
        if n.value:
            data = bytes(self.arr("stub_tx", ctypes.c_uint8, n.value))
            n.value = 0
            for b in data:
                msg = self.rx.parse_char(bytes([b]))
                if msg is not None:
                    self.received.append(msg)

    def take(self, mtype=None):
        """Messages received so far (of one type), removed from the queue."""
        keep, out = [], []
        for m in self.received:
            (out if mtype is None or m.get_type() == mtype else keep).append(m)
        self.received = keep
        return out

    def wait_for(self, mtype, timeout_ms=2000, heartbeat_every=0):
        for _ in range(timeout_ms):
            got = self.take(mtype)
            if got:
                return got[0]
            self.step(1, heartbeat_every=heartbeat_every)
        raise AssertionError(f"no {mtype} within {timeout_ms} ms")

    def command(self, cmd, nonce=1, traj_id=0):
        self.send(self.m.MAVLink_scout_command_message(1, 1, cmd, nonce, traj_id))
        return self.wait_for("SCOUT_COMMAND_ACK", 100)

    def upload(self, items, traj_id=1, ff_scale=0.0, fault=None, timeout_ms=20000):
        """Host side of the upload: COUNT, answer each REQUEST with its ITEM, until the ACK.
        items: list of (t_ms, q[6] in 1e-4 rad, ff[6]). fault(msg) -> list of msgs to send
        instead (drop: [], duplicate: [m, m], reorder: [other, m]). Retries COUNT on silence."""
        count = self.m.MAVLink_scout_traj_count_message(1, 1, traj_id, len(items), ff_scale)
        self.send(count)
        last = self.now
        for _ in range(timeout_ms):
            for msg in self.take():
                if msg.get_type() == "SCOUT_TRAJ_REQUEST" and msg.traj_id == traj_id:
                    t, q, ff = items[msg.seq]
                    item = self.m.MAVLink_scout_traj_item_message(1, 1, traj_id, msg.seq, t,
                                                                  list(q), list(ff))
                    for out in (fault(item) if fault else [item]):
                        self.send(out)
                    last = self.now
                elif msg.get_type() == "SCOUT_TRAJ_ACK" and msg.traj_id == traj_id:
                    return msg
            if self.now - last > 1500:
                self.send(count)  # nothing heard: our COUNT (or its request) was lost
                last = self.now
            self.step(1)
        raise AssertionError("upload did not finish")


def line_items(n=20, duration_ms=3000, start=START_POSE, delta=(0.0, 0.1, -0.2, 0.0, 0.1, -0.2)):
    """n waypoints from start to start + delta over duration_ms (units of the wire)."""
    out = []
    for k in range(n):
        s = k / (n - 1)
        q = [round((start[c] + s * delta[c]) * 1e4) for c in range(NCH)]
        out.append((round(s * duration_ms), q, [0] * NCH))
    return out


# ---------------------------------------------------------------------------------------------
# the app tests' vocabulary (test_fw_app, test_fw_upload, test_fw_run)

START, STOP, HOLD, RESUME, ATTACH, DETACH, PARAM_RESET, RESET_STATS, REBOOT = range(1, 10)
ST_BOOT, ST_DETACHED, ST_IDLE, ST_RUNNING, ST_HOLD, ST_DONE = range(6)


def ticks_of(c, q):
    """Pulse ticks for angle q with the default calibration of channel c."""
    pmin, pmax = [(600, 2400), (570, 2430), (570, 2430)][c % 3]
    amin, amax = [(-1.5707963, 1.5707963), (-3.1415927, 0.0), (0.0, 3.1415927)][c % 3]
    t = 2 * pmin + (q - amin) * (2 * (pmax - pmin)) / (amax - amin)
    return int(min(max(t, 2 * pmin), 2 * pmax) + 0.5)


def upload_ok(fw, items, traj_id=1, **kw):
    """Upload items, which must be accepted whole; returns the final SCOUT_TRAJ_ACK."""
    ack = fw.upload(items, traj_id=traj_id, **kw)
    assert ack.result == 0, ack
    assert ack.seq == len(items)
    return ack


# ---------------------------------------------------------------------------------------------
# simavr: the real ELF through tests/firmware/sim_harness.c

CAL = [  # (pulse_min_us, pulse_max_us, angle_at_min, angle_at_max, pot_gain, pot_offset)
    (600, 2400, -1.5707963, 1.5707963, 1.2732395, 2.5),
    (570, 2430, -3.1415927, 0.0, 1.2732395, 4.5),
    (570, 2430, 0.0, 3.1415927, 1.2732395, 0.5),
]


def pot_mv(c, q):
    _, _, _, _, gain, off = CAL[c % 3]
    return round((off + gain * q) * 1000)


def measured_angle(c, mv):
    """What the firmware computes from mv: simavr's ADC (mV * 1023 / 5000, truncated), x4 sum."""
    _, _, _, _, gain, off = CAL[c % 3]
    counts = 4 * (mv * 1023 // 5000)
    return (counts * 5.0 / (1023 * 4) - off) / gain


def ticks(c, q):
    pmin, pmax, amin, amax, _, _ = CAL[c % 3]
    t = 2 * pmin + (q - amin) * 2 * (pmax - pmin) / (amax - amin)
    return int(min(max(t, 2 * pmin), 2 * pmax) + 0.5)


def run_sim(harness, sim_ms, angles, schedule=(), elf=BUILD / "firmware" / "scout.elf"):
    mv = [pot_mv(c, angles[c]) for c in range(NCH)]
    stdin = "".join(f"{t} {data.hex()}\n" for t, data in sorted(schedule, key=lambda x: x[0]))
    proc = subprocess.run([str(harness), str(elf), str(sim_ms),
                           *map(str, mv)], input=stdin, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    uart, pulses, marks = bytearray(), {c: [] for c in range(NCH)}, {0: [], 1: [], 2: []}
    for line in proc.stdout.splitlines():
        f = line.split()
        if f[0] == "U":
            uart += bytes.fromhex(f[2])
        elif f[0] == "P":
            pulses[int(f[1])].append((int(f[2]), int(f[3])))
        elif f[0] == "M":
            marks[int(f[1])].append((int(f[2]), int(f[3])))
    return mv, bytes(uart), pulses, marks


def parse(mav, data):
    rx = mav.MAVLink(None)
    rx.robust_parsing = True
    out = []
    for b in data:
        m = rx.parse_char(bytes([b]))
        if m is not None:
            out.append(m)
    return out


def dialect_module():
    """The generated Python dialect module (build/gen/mavlink/python/scout_mavlink.py)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "scout_mavlink", GEN / "mavlink" / "python" / "scout_mavlink.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
