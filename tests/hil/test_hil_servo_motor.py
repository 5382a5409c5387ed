"""The servo model against the analytic permanent-magnet DC motor behind its gear and amplifier.

The reference is written out here from first principles, not from servo.py: at the output shaft
a motor on a supply V_s has Kt / R = stall / V_s and Ke = V_s / w_nl (stall torque and no-load
speed of the line in use), torque (Kt / R)(V - Ke w) while the bridge conducts. The amplifier
applies V = V_s sign(e) min(1, k (|e| - band) / stall). Drive "brake" conducts all the time at
the average voltage; drive "coast" conducts only during the PWM on-time (a share |V| / V_s of the
time) at the full supply. So at full duty (the clip) both are the motor on the supply and a load
inertia J spins up with the mechanical time constant J / (Kt Ke / R); inside the clip "brake" is
a linear spring-damper whose step response is the damped oscillator's closed form, while "coast"
has a duty-dependent damping and only its steady states have closed forms.

The electrical time constant L / R does not apply: the model has no armature inductance (the
spec gives none), the current follows the voltage at once; that is checked too (no lag between a
pulse change and the torque).
"""

import math

import numpy as np
import pytest
from scout_model import load_robot
from scout_model.integrate import rk4_step

from scout_hil.servo import ServoBank, ServoParams

V_S = 4.8           # V: any supply; the shaft-level constants below scale with it


@pytest.fixture(scope="module")
def robot():
    return load_robot("scout3")


class Motor:
    """The analytic reference for joint `j` of the description with the study's line."""

    def __init__(self, joint, numbers="study"):
        if numbers == "study":
            self.stall, self.w_nl = joint.actuator.stall_torque, joint.actuator.no_load_speed
        else:
            self.stall = joint.servo.datasheet_stall_torque
            self.w_nl = joint.servo.datasheet_no_load_speed
        self.kt_r = self.stall / V_S                 # N m / V
        self.ke = V_S / self.w_nl                    # V s / rad
        s = joint.servo
        self.rad_per_us = abs((s.angle_at_max - s.angle_at_min) / (s.pulse_max_us - s.pulse_min_us))
        self.band = 0.5 * s.deadband_us * self.rad_per_us
        self.k = self.stall / (s.stall_error_us * self.rad_per_us)     # N m / rad

    def voltage(self, e):
        mag = abs(e) - self.band
        return 0.0 if mag <= 0 else math.copysign(V_S * min(1.0, self.k * mag / self.stall), e)

    def torque(self, e, w, drive):
        v = self.voltage(e)
        if drive == "brake":
            return self.kt_r * (v - self.ke * w)
        if v == 0.0:
            return 0.0
        return abs(v) / V_S * self.kt_r * (math.copysign(V_S, v) - self.ke * w)


def servo(robot, j, drive, numbers="study"):
    p = ServoParams.from_joint(robot.joints[j], numbers, drive=drive)
    return p, ServoBank([p]), Motor(robot.joints[j], numbers)


def integrate(bank, J, q0, seconds, dt, load=0.0, follow=None, sample=()):
    """An inertia J driven by the servo against a constant torque `load` (opposing positive
    motion); follow=e0 keeps the target e0 ahead of the shaft (a fixed amplifier voltage).
    Returns the final state and the states at the `sample` times."""
    def f(t, x):
        if follow is not None:
            bank.target[:] = x[0] + follow
        tau = bank.torque(x[:1], x[1:])[0]
        return np.array([x[1], (tau - load) / J])
    x = np.array([q0, 0.0])
    steps = int(round(seconds / dt))
    at = {int(round(t / dt)): t for t in sample}
    out = {}
    for k in range(steps):
        x = rk4_step(f, k * dt, x, dt)
        if k + 1 in at:
            out[at[k + 1]] = x.copy()
    return x, out


DRIVES = ["coast", "brake"]


@pytest.mark.parametrize("drive", DRIVES + ["pd"])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_stall_torque(robot, j, drive):
    """Far beyond stall_error_us at standstill: the stall torque, both directions."""
    p, bank, m = servo(robot, j, drive)
    q = np.array([p.pulse_to_angle(1500.0)])
    for sign in (1, -1):
        bank.command([1500.0 + sign * 300.0], [True])
        assert bank.torque(q, np.array([0.0]))[0] == pytest.approx(sign * m.stall, rel=1e-12)


@pytest.mark.parametrize("drive", DRIVES)
@pytest.mark.parametrize("numbers", ["study", "datasheet"])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_torque_matches_motor_everywhere(robot, j, numbers, drive):
    """On a grid of errors (inside the band, inside the clip, beyond it) and speeds (both signs,
    past the no-load speed): the servo's torque is the motor's (Kt / R)(V - Ke w)."""
    p, bank, m = servo(robot, j, drive, numbers)
    q = np.array([0.5 * (p.angle_at_min + p.angle_at_max)])
    for e_us in (-400, -60, -30, -10, -0.4 * p.deadband_us, 0.0, 0.3 * p.deadband_us, 4, 20, 39, 41, 90):
        bank.command([p.angle_to_pulse(q[0]) + e_us], [True])
        e = float(bank.target[0] - q[0])
        for w in np.linspace(-1.5 * m.w_nl, 1.5 * m.w_nl, 13):
            got = bank.torque(q, np.array([w]))[0]
            assert got == pytest.approx(m.torque(e, w, drive), abs=1e-12), (e_us, w)


@pytest.mark.parametrize("drive", DRIVES + ["pd"])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_torque_speed_slope(robot, j, drive):
    """d tau / d w at a fixed error: outside the clip the motor line's -stall / w_nl for every
    drive; inside it -stall / w_nl (brake), -|u| stall / w_nl (coast, u = V / V_s), -c (pd)."""
    p, bank, m = servo(robot, j, drive)
    slope_line = m.stall / m.w_nl
    q = np.array([p.pulse_to_angle(1500.0)])
    dw = 0.1
    for e_us, inside in ((15.0, True), (-25.0, True), (120.0, False), (-200.0, False)):
        bank.command([1500.0 + e_us], [True])
        e = float(bank.target[0] - q[0])
        w = np.array([0.2]) if drive != "pd" else np.array([0.0])
        t0, t1 = bank.torque(q, w)[0], bank.torque(q, w + dw)[0]
        slope = -(t1 - t0) / dw
        if not inside:
            want = slope_line
        elif drive == "brake":
            want = slope_line
        elif drive == "coast":
            want = abs(m.voltage(e)) / V_S * slope_line
        else:
            want = p.loop_damping
        assert slope == pytest.approx(want, rel=1e-9), (e_us, inside)


@pytest.mark.parametrize("drive", DRIVES)
@pytest.mark.parametrize("j", [0, 1, 2])
def test_mechanical_time_constant_on_the_supply(robot, j, drive):
    """Full duty from rest: w(t) = w_nl (1 - exp(-t / tau_m)) with tau_m = J / (Kt Ke / R),
    the same for both drives (the bridge conducts all the time at full duty)."""
    p, bank, m = servo(robot, j, drive)
    tau_m = 0.030                                          # s
    J = tau_m * m.kt_r * m.ke
    lo, hi = sorted([p.angle_at_min, p.angle_at_max])
    bank.command([p.angle_to_pulse(hi)], [True])
    ts = (0.005, 0.015, 0.030, 0.060, 0.120)
    # travel in 0.12 s < w_nl * 0.12 = 0.7 rad: the error stays far beyond the clip
    _, out = integrate(bank, J, lo + 0.05, 0.12, 1e-4, sample=ts)
    for t in ts:
        want = m.w_nl * (1.0 - math.exp(-t / tau_m))
        assert out[t][1] == pytest.approx(want, rel=1e-6), t


@pytest.mark.parametrize("j", [0, 1, 2])
def test_brake_step_inside_the_clip_is_the_damped_oscillator(robot, j):
    """A small step (error beyond the band, below the clip) with an overdamped inertia: brake
    is the linear J x'' + (Kt Ke / R) x' + k x = 0 in x = e - band, whose two real time
    constants give the closed form; e stays above the band edge, so the band never acts."""
    p, bank, m = servo(robot, j, "brake")
    c = m.kt_r * m.ke
    J = 0.5 * c * c / (4.0 * m.k)                          # zeta = 1 / sqrt(0.5) ~ 1.41
    r1 = (-c + math.sqrt(c * c - 4 * J * m.k)) / (2 * J)
    r2 = (-c - math.sqrt(c * c - 4 * J * m.k)) / (2 * J)
    target = p.pulse_to_angle(1500.0)
    bank.command([1500.0], [True])
    x0 = 0.8 * m.stall / m.k                               # error beyond the band, u = 0.8
    q0 = target - (m.band + x0)
    # the closed form with x(0) = x0, x'(0) = 0
    A = x0 * r2 / (r2 - r1)
    B = -x0 * r1 / (r2 - r1)
    dt = 2e-5
    ts = tuple(dt * round(f / -r1 / dt) for f in (0.25, 1.0, 3.0))     # on the step grid
    _, out = integrate(bank, J, q0, ts[-1], dt, sample=ts)
    for t in ts:
        x = A * math.exp(r1 * t) + B * math.exp(r2 * t)
        e = target - out[t][0]
        assert abs(e) - m.band == pytest.approx(x, rel=1e-5, abs=1e-9), t


@pytest.mark.parametrize("drive", DRIVES)
@pytest.mark.parametrize("u", [0.3, 0.7, 1.0])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_steady_speed_at_a_given_voltage(robot, j, u, drive):
    """The target held a fixed error ahead of the shaft is a fixed motor voltage u V_s; against a
    load torque L the shaft settles where (Kt / R)(u V_s - Ke w) = L (brake, the average voltage)
    or u (Kt / R)(V_s - Ke w) = L (coast: torque only during the on-time; no load: w_nl at any
    duty)."""
    p, bank, m = servo(robot, j, drive)
    load = 0.2 * m.stall
    e0 = m.band + u * m.stall / m.k
    bank.command([1500.0], [True])
    if drive == "brake":
        want = (u * V_S - load / m.kt_r) / m.ke
    else:
        want = (V_S - load / (u * m.kt_r)) / m.ke
    J = 0.01 * m.kt_r * m.ke            # tau_m = 10 ms at full duty, 10 ms / u coasting
    x, _ = integrate(bank, J, 0.0, 0.25 / u, 1e-3, load=load, follow=e0)
    assert x[1] == pytest.approx(want, rel=1e-6)
    assert m.voltage(e0) == pytest.approx(u * V_S)


@pytest.mark.parametrize("drive", DRIVES)
def test_current_follows_the_pulse_at_once(robot, drive):
    """No electrical time constant: the torque the instant after a pulse change is the motor's
    at the new voltage."""
    p, bank, m = servo(robot, 2, drive)
    q, w = np.array([p.pulse_to_angle(1500.0)]), np.array([0.4])
    bank.command([1500.0], [True])
    bank.torque(q, w)
    bank.command([1520.0], [True])
    e = float(bank.target[0] - q[0])
    assert bank.torque(q, w)[0] == pytest.approx(m.torque(e, 0.4, drive), abs=1e-12)


def test_ramp_lag_is_damping_over_stiffness(robot):
    """Following a slow ramp (inside the clip) the brake servo lags by band + c v / k, c the
    motor's damping plus the load's viscous friction: the relation calibrate's ramp test uses."""
    p, bank, m = servo(robot, 2, "brake")
    b = 0.02
    v = 0.5
    J = 0.003
    bank.command([1500.0], [True])

    def f(t, x):
        bank.target[:] = v * t
        tau = bank.torque(x[:1], x[1:])[0]
        return np.array([x[1], (tau - b * x[1]) / J])
    x, dt = np.zeros(2), 1e-3
    for k in range(1000):
        x = rk4_step(f, k * dt, x, dt)
    assert v * 1.0 - x[0] == pytest.approx(m.band + (m.stall / m.w_nl + b) * v / m.k, rel=1e-6)
