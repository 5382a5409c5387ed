"""Servo and potentiometer models against physics and their definitions (no simulator needed)."""

import math

import numpy as np
import pytest
from scout_model import load_robot
from scout_model.integrate import rk4_step

from scout_hil.pot import PotBank, PotParams, adc_counts
from scout_hil.servo import PD_LOOP_DAMPING, ServoBank, ServoParams


@pytest.fixture(scope="module")
def robot():
    return load_robot("scout3")


def one_joint(robot, j, numbers="study", **kw):
    p = ServoParams.from_joint(robot.joints[j], numbers, **kw)
    return p, ServoBank([p])


def simulate(bank, J, load, q0, seconds, dt=1e-3, b=0.0):
    """An inertia J with a constant external torque `load` (and viscous b), driven by the servo."""
    def f(t, x):
        tau = bank.torque(x[:1], x[1:])
        return np.array([x[1], (tau[0] + load - b * x[1]) / J])
    x = np.array([q0, 0.0])
    qd_max = 0.0
    for k in range(int(round(seconds / dt))):
        x = rk4_step(f, k * dt, x, dt)
        qd_max = max(qd_max, abs(x[1]))
    return x, qd_max


@pytest.mark.parametrize("numbers", ["study", "datasheet"])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_steady_state_sag_is_load_over_stiffness(robot, j, numbers):
    p, bank = one_joint(robot, j, numbers)
    load = -0.25 * p.stall_torque                     # inside the linear range of the loop
    target = p.pulse_to_angle(1500.0)
    bank.command([1500.0], [True])
    x, _ = simulate(bank, J=0.003, load=load, q0=target, seconds=1.5, b=0.2)
    band = 0.5 * p.deadband_us * abs(p.rad_per_us)
    sag = -load / p.stiffness + band
    assert x[0] == pytest.approx(target - sag, abs=1e-5)
    # stiffness is the stall torque at stall_error_us of pulse error
    assert p.stiffness * p.stall_error_us * abs(p.rad_per_us) == pytest.approx(p.stall_torque)


@pytest.mark.parametrize("numbers", ["study", "datasheet"])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_no_load_speed_reached_not_exceeded(robot, j, numbers):
    p, bank = one_joint(robot, j, numbers)
    lo, hi = sorted([p.angle_at_min, p.angle_at_max])
    bank.command([p.angle_to_pulse(hi - 0.05)], [True])
    # J / (stall / no_load_speed) is the slew's time constant: a few ms, resolved by 1 ms RK4
    _, qd_max = simulate(bank, J=1e-3, load=0.0, q0=lo + 0.05, seconds=1.2)
    assert qd_max == pytest.approx(p.no_load_speed, rel=2e-3)
    assert qd_max <= p.no_load_speed * (1 + 1e-9)


def test_stall_clip_follows_motor_line(robot):
    p, bank = one_joint(robot, 1)
    bank.command([2000.0], [True])
    q_far = np.array([p.pulse_to_angle(1500.0)])       # 500 us of error: far past stall
    w = p.no_load_speed
    assert bank.torque(q_far, np.array([0.0]))[0] == pytest.approx(p.stall_torque)
    assert bank.torque(q_far, np.array([0.5 * w]))[0] == pytest.approx(0.5 * p.stall_torque)
    assert bank.torque(q_far, np.array([w]))[0] == pytest.approx(0.0, abs=1e-12)
    # moving against the command the line allows braking beyond the stall torque
    bank.command([1000.0], [True])
    assert bank.torque(q_far, np.array([0.5 * w]))[0] == pytest.approx(-1.5 * p.stall_torque)
    assert bank.saturated(q_far, np.array([0.0]))[0]
    # exactly stall_error_us beyond the deadband: exactly the stall torque, not saturated beyond
    e_us = p.stall_error_us + 0.5 * p.deadband_us
    bank.command([1500.0 + e_us], [True])
    q = np.array([p.pulse_to_angle(1500.0)])
    assert bank.demand(q, np.array([0.0]))[0] == pytest.approx(p.stall_torque)


@pytest.mark.parametrize("drive", ["coast", "brake"])
def test_deadband(robot, drive):
    p, bank = one_joint(robot, 0, drive=drive)
    q = np.array([p.pulse_to_angle(1500.0)])
    half = 0.5 * p.deadband_us
    bank.command([1500.0 + 0.99 * half], [True])
    assert bank.torque(q, np.array([0.0]))[0] == 0.0
    # drive off inside the band: an open bridge (coast) gives nothing, a shorted motor (brake)
    # its back-EMF braking
    want = 0.0 if drive == "coast" else -0.3 * p.stall_torque / p.no_load_speed
    assert bank.torque(q, np.array([0.3]))[0] == pytest.approx(want, abs=1e-15)
    bank.command([1500.0 + half + 2.0], [True])
    k_us = p.stall_torque / p.stall_error_us
    assert bank.torque(q, np.array([0.0]))[0] == pytest.approx(2.0 * k_us)


def test_detached_is_limp_and_bad_pulses_ignored(robot):
    p, bank = one_joint(robot, 2)
    q = np.array([1.0])
    bank.command([1500.0], [False])
    assert bank.torque(q, np.array([0.0]))[0] == 0.0         # never pulsed
    bank.command([1500.0], [True])
    t1 = bank.target.copy()
    bank.command([150.0], [True])                            # a runt pulse cut by a reset
    assert np.array_equal(bank.target, t1)
    bank.command([1500.0], [False])                          # pulses stopped: limp
    assert bank.torque(q, np.array([0.0]))[0] == 0.0
    assert not bank.driving[0] and bank.ever_driven[0]


def test_number_sets_and_scales(robot):
    j2 = robot.joints[1]
    assert ServoParams.from_joint(j2, "study").stall_torque == j2.actuator.stall_torque
    d = ServoParams.from_joint(j2, "datasheet")
    assert (d.stall_torque, d.no_load_speed) == (j2.servo.datasheet_stall_torque,
                                                 j2.servo.datasheet_no_load_speed)
    base = ServoParams.from_joint(j2)
    assert base.drive == j2.servo.drive == "coast"
    stiff = ServoParams.from_joint(j2, stiffness_scale=1.2, damping_scale=0.8)
    assert stiff.stiffness == pytest.approx(1.2 * base.stiffness)
    # the motor's damping scaled at the same stall torque: its no-load speed / 0.8
    assert stiff.motor_damping == pytest.approx(0.8 * base.motor_damping)
    assert stiff.stall_torque == base.stall_torque
    pd = ServoParams.from_joint(j2, drive="pd", damping_scale=0.8)
    assert pd.loop_damping == pytest.approx(0.8 * PD_LOOP_DAMPING)
    assert pd.no_load_speed == base.no_load_speed
    with pytest.raises(ValueError):
        ServoParams.from_joint(j2, "vendor")
    with pytest.raises(ValueError):
        ServoParams.from_joint(j2, drive="antiphase")
    # the servo's map agrees with the description's own
    assert base.pulse_to_angle(1234.0) == pytest.approx(j2.servo.pulse_to_angle(1234.0))


def test_pot_model(robot):
    params = [PotParams.from_joint(j) for j in robot.joints]
    a, b = PotBank(params, seed=5), PotBank(params, seed=5)
    q = np.array([0.3, -1.2, 2.0])
    sa = np.array([a.millivolts(q) for _ in range(200)])
    sb = np.array([b.millivolts(q) for _ in range(200)])
    assert np.array_equal(sa, sb)
    assert not np.array_equal(sa, np.array([PotBank(params, seed=6).millivolts(q) for _ in range(200)]))
    v = np.array([a.volts(q) for _ in range(20000)])
    ideal = np.array([p.offset + p.gain * qi for p, qi in zip(params, q)])
    noise = np.array([p.noise_v for p in params])
    assert np.all(np.abs(v.mean(axis=0) - ideal) < 4 * noise / math.sqrt(len(v)))
    assert v.std(axis=0) == pytest.approx(noise, rel=0.03)
    err = PotBank([PotParams(gain=1.0, offset=2.0, gain_error=0.05, offset_error_v=-0.1)])
    assert err.volts(np.array([1.0]))[0] == pytest.approx(2.0 - 0.1 + 1.05)
    clip = PotBank([PotParams(gain=1.0, offset=2.5)])
    assert clip.millivolts(np.array([4.0]))[0] == 5000
    assert clip.millivolts(np.array([-4.0]))[0] == 0
    assert list(adc_counts([0, 2500, 4999, 5000])) == [0, 511, 1022, 1023]
