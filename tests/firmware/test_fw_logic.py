"""Known-answer tests of the firmware's pure logic modules, compiled for the host (ctypes)."""
import ctypes
import math
import random

import pytest

from fwtest import NCH, JointEst, PotCal, ServoCal, Traj, TrajSample


def c_div(a, b):
    """C integer division (truncates toward zero)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b > 0) else -q


def arduino_map(x, in_min, in_max, out_min, out_max):
    return c_div((x - in_min) * (out_max - out_min), in_max - in_min) + out_min


# ---- servo ramp: VarSpeedServo semantics ----

def test_ramp_matches_speed_formula(core):
    rng = random.Random(1)
    for _ in range(5000):
        cur, target, speed = rng.randrange(1000, 5000), rng.randrange(1000, 5000), rng.randrange(256)
        got = core.servo_ramp_step(cur, target, speed)
        if speed == 0 or abs(target - cur) <= speed:
            assert got == target
        else:
            assert got == cur + speed * (1 if target > cur else -1)


@pytest.mark.parametrize("speed", [1, 7, 50, 125, 255])
def test_ramp_slew_and_arrival(core, speed):
    """Slew = speed ticks (0.5 us each) per 20 ms frame; arrives exactly, never overshoots."""
    cur, target = 3000, 4200  # 1500 us -> 2100 us
    frames = 0
    while cur != target:
        nxt = core.servo_ramp_step(cur, target, speed)
        assert 0 < nxt - cur <= speed
        cur, frames = nxt, frames + 1
    assert frames == math.ceil(1200 / speed)
    # 25 * speed us/s: e.g. speed 50 moves 600 us in 0.48 s
    assert frames * 0.020 == pytest.approx(1200 * 0.5 / (25 * speed), abs=0.020)


def test_ramp_speed_zero_jumps(core):
    assert core.servo_ramp_step(1200, 4800, 0) == 4800
    assert core.servo_ramp_step(4800, 1200, 0) == 1200


def make_cal(core, pmin, pmax, amin, amax):
    cal = ServoCal()
    assert core.servo_cal_init(ctypes.byref(cal), pmin, pmax, amin, amax) == 1
    return cal


def test_angle_to_pulse_known_answers(core):
    j1 = make_cal(core, 600, 2400, -math.pi / 2, math.pi / 2)
    assert core.servo_angle_to_ticks(j1, 0.0) == 3000           # 1500 us
    assert core.servo_angle_to_ticks(j1, -math.pi / 2) == 1200  # 600 us
    assert core.servo_angle_to_ticks(j1, math.pi / 2) == 4800   # 2400 us
    assert core.servo_angle_to_ticks(j1, 2.0) == 4800           # clamped to the pulse limit
    assert core.servo_angle_to_ticks(j1, -2.0) == 1200
    assert core.servo_angle_to_ticks(j1, float("nan")) == 1200
    # 3600 ticks per pi rad: 1 tick = 0.873 mrad; rounding to the nearest tick
    assert core.servo_angle_to_ticks(j1, 0.4 * math.pi / 3600) == 3000
    assert core.servo_angle_to_ticks(j1, 0.6 * math.pi / 3600) == 3001
    j3 = make_cal(core, 570, 2430, 0.0, math.pi)
    assert core.servo_angle_to_ticks(j3, 2.3529) == round(1140 + 2.3529 * 3720 / math.pi)
    assert core.servo_ticks_to_angle(j3, 3000) == pytest.approx(math.pi / 2, abs=1e-6)
    rev = make_cal(core, 600, 2400, math.pi / 2, -math.pi / 2)  # reversed servo
    assert core.servo_angle_to_ticks(rev, math.pi / 4) == 2100


def test_bad_calibration_rejected(core):
    cal = ServoCal()
    assert core.servo_cal_init(ctypes.byref(cal), 2400, 600, -1.0, 1.0) == 0
    assert core.servo_cal_init(ctypes.byref(cal), 600, 2400, 1.0, 1.0) == 0


# ---- the study's speed map with integer (milli-N m) scaling ----

def test_map_matches_arduino(core):
    rng = random.Random(2)
    for _ in range(3000):
        args = (rng.randrange(-5000, 5000), rng.randrange(-100, 100), rng.randrange(101, 5000),
                rng.randrange(-300, 300), rng.randrange(-300, 300))
        assert core.scout_map(*args) == arduino_map(*args)


@pytest.mark.parametrize("u_mnm, limit, speed", [
    (0, 550, 1), (1, 550, 1), (2, 550, 1), (3, 550, 2), (275, 550, 128), (549, 550, 254),
    (550, 550, 255), (551, 550, 255), (30000, 550, 255), (-300, 550, 139), (-960, 960, 255),
    (480, 960, 128), (100, 960, 27)])
def test_speed_from_torque(core, u_mnm, limit, speed):
    assert core.speed_from_torque(u_mnm, limit) == speed
    assert speed == max(1, min(255, arduino_map(abs(u_mnm), 0, limit, 1, 255)))


def test_speed_map_never_zero(core):
    assert all(core.speed_from_torque(u, 550) >= 1 for u in range(-600, 601))


@pytest.mark.parametrize("u, mnm", [(0.0, 0), (0.0005, 1), (-0.0005, -1), (0.00049, 0),
                                    (0.1234, 123), (-0.1236, -124), (40.0, 32767),
                                    (-40.0, -32767), (float("nan"), 0), (float("inf"), 32767)])
def test_torque_to_mnm(core, u, mnm):
    assert core.torque_to_mnm(u) == mnm


# ---- estimator ----

def test_pot_calibration(core):
    cal = PotCal()
    assert core.pot_cal_init(ctypes.byref(cal), 1.2732395, 2.5) == 1
    # 2.5 V -> 0 rad; 4 samples of 511.5 counts would be 2.5 V exactly
    assert core.pot_angle(cal, 2046) == pytest.approx(0.0, abs=1e-6)
    assert core.pot_angle(cal, 4 * 1023) == pytest.approx(2.5 / 1.2732395, rel=1e-6)
    assert core.pot_angle(cal, 0) == pytest.approx(-2.5 / 1.2732395, rel=1e-6)
    assert core.pot_cal_init(ctypes.byref(cal), 0.001, 2.5) == 0


def test_velocity_filtered_difference(core):
    dt, tau = 0.05, 0.02
    alpha = core.est_alpha(dt, tau)
    assert alpha == pytest.approx(dt / (tau + dt))
    assert core.est_alpha(dt, 0.0) == 1.0
    e = JointEst()
    core.est_update(ctypes.byref(e), 1.0, 1 / dt, alpha)
    assert (e.q, e.qd, e.primed) == (pytest.approx(1.0), 0.0, 1)
    qd, q = 0.0, 1.0
    for k in range(1, 40):  # ramp at 0.5 rad/s: the estimate follows the first-order recursion
        qn = 1.0 + 0.5 * k * dt
        core.est_update(ctypes.byref(e), qn, 1 / dt, alpha)
        qd += alpha * ((qn - q) / dt - qd)
        q = qn
        assert e.qd == pytest.approx(qd, rel=1e-5)
    assert e.qd == pytest.approx(0.5, rel=1e-4)


# ---- trajectory interpolation and hand-off ----

def make_traj(points, ff_scale=0.0):
    t = Traj()
    t.id, t.count, t.ff_scale = 7, len(points), ff_scale
    for i, (tm, q, ff) in enumerate(points):
        t.wp[i].t_ms = tm
        for c in range(NCH):
            t.wp[i].q[c] = q[c]
            t.wp[i].ff[c] = ff[c]
    return t


TRAJ = make_traj([(100, [0, 1000, -2000, 0, 0, 0], [0, 10, 0, 0, 0, -10]),
                  (300, [2000, 1000, 0, 0, 0, 0], [0, 30, 0, 0, 0, 10]),
                  (400, [2000, 0, 0, 0, 0, 100], [0, 0, 0, 0, 0, 0])], ff_scale=0.01)


def sample(core, t_ms, seg=0):
    s, c = TrajSample(), ctypes.c_uint8(seg)
    core.traj_sample(ctypes.byref(TRAJ), t_ms, ctypes.byref(c), ctypes.byref(s))
    return s, c.value


def test_interpolation_known_answers(core):
    s, seg = sample(core, 200)  # halfway through segment 0
    assert seg == 0
    assert s.q[0] == pytest.approx(0.1)
    assert s.q[2] == pytest.approx(-0.1)
    assert s.qd[0] == pytest.approx(0.2 / 0.2)   # 0.2 rad in 0.2 s
    assert s.qd[1] == 0.0
    assert s.ff[1] == pytest.approx(0.2)          # 20 counts * 0.01 N m
    assert s.ff[5] == pytest.approx(0.0)
    s, seg = sample(core, 350)
    assert seg == 1 and s.q[5] == pytest.approx(0.005) and s.qd[1] == pytest.approx(-1.0)


def test_interpolation_ends_and_cursor(core):
    s, seg = sample(core, 0)       # before the first waypoint: waypoint 0 at rest
    assert seg == 0 and s.q[2] == pytest.approx(-0.2) and s.qd[0] == 0.0
    s, seg = sample(core, 10000)   # after the last: last waypoint at rest
    assert seg == 2 and s.q[0] == pytest.approx(0.2) and s.qd[5] == 0.0
    s, seg = sample(core, 150, seg=2)  # a stale cursor ahead of t is reset
    assert seg == 0 and s.q[0] == pytest.approx(0.05)


@pytest.mark.parametrize("mode, t, expect", [
    (0, 50, 0.0), (0, 100, 0.2), (0, 299, 0.2), (0, 300, 0.2), (0, 500, 0.2),
    (1, 50, 0.0), (1, 100, 0.0), (1, 299, 0.0), (1, 300, 0.2),
    (2, 200, 0.1), (2, -50, 0.0)])
def test_handoff_modes(core, mode, t, expect):
    q = (ctypes.c_float * NCH)()
    core.traj_handoff(ctypes.byref(TRAJ), t, mode, q)
    assert q[0] == pytest.approx(expect)


def test_crc16_is_mavlink_x25(core, mav):
    from pymavlink.generator.mavcrc import x25crc
    data = bytes(range(200))
    assert core.crc16_buf(0xFFFF, data, len(data)) == x25crc(data).crc
