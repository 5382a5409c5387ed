"""calibrate's damping identification (--damping) without the firmware: the fit against the
analytic steady slew of a DC motor on its supply, and the method against the servo model on a
gravity-loaded joint sampled like the telemetry. The whole command on the simulator is in
tests/host/test_sim.py (bench)."""
import math

import numpy as np
import pytest
from scout_model import load_robot
from scout_model.integrate import rk4_step

from scout_host.calibrate.fit import E_CLIP_RAD, fit_slew
from scout_host.calibrate.poses import slew_plan, slew_tests


@pytest.fixture(scope="module")
def scout3():
    return load_robot("scout3")


def test_fit_recovers_the_motor_line_from_steady_slews():
    """Stretches of the steady slew c w = s (stall - coulomb) - g at gravity torques of one sign,
    both directions, positions quantized like the pots (3.8 mrad): the fit returns c and S."""
    rng = np.random.default_rng(3)
    c, S = 0.34, 0.95
    g = rng.uniform(0.05, 0.3, 40)
    s = np.where(np.arange(40) % 2, 1.0, -1.0)
    dt = np.full(40, 0.08)
    dq = (s * S - g) / c * dt + rng.uniform(-3.8e-3, 3.8e-3, 40)
    f = fit_slew(dq, dt, g * dt)
    assert f["damping"] == pytest.approx(c, rel=0.02)
    assert f["stall_eff"] == pytest.approx(S, rel=0.02)
    assert f["no_load_speed_eff"] == pytest.approx(S / c, rel=0.02)
    assert f["slew_samples"] == [20, 20]
    up = s > 0
    assert fit_slew(dq[up], dt[up], (g * dt)[up]) is None    # one direction: c, S not separable


@pytest.mark.parametrize("drive", ["coast", "brake", "pd"])
def test_slews_of_the_servo_model_give_its_damping_at_full_drive(scout3, drive):
    """A pendulum joint (gravity m g r cos q) driven by joint 3's servo model through a pulse
    that jumps 1.2 rad, there and back, sampled at 50 Hz where the pulse is far ahead: the fit
    gives stall / w_nl + the joint's viscous friction, for every drive (all share the motor line
    at full duty), and S = stall - Coulomb."""
    from scout_hil.servo import ServoBank, ServoParams
    joint = scout3.joints[2]
    p = ServoParams.from_joint(joint, drive=drive)
    bank = ServoBank([p])
    bv, bd = joint.friction.viscous, joint.friction.coulomb
    J, mgr = 0.006, 0.3                                      # kg m^2, N m

    def f(t, x):
        w = x[1]
        fr = bv * w + bd * math.tanh(w / 1e-3)
        return np.array([w, (bank.torque(x[:1], x[1:])[0] - mgr * math.cos(x[0]) - fr) / J])

    dqs, dts, gdts = [], [], []
    x = np.array([0.3, 0.0])
    dt = 5e-4
    for target in (1.5, 0.3):
        bank.command([p.angle_to_pulse(target)], [True])
        t, q = [], []
        for k in range(int(1.0 / dt)):
            x = rk4_step(f, k * dt, x, dt)
            if (k + 1) % 40 == 0:                            # 50 Hz
                t.append((k + 1) * dt)
                q.append(x[0])
        # from 0.1 s on, as on the robot, where the pulse takes that long to slew to its target
        # (the motor's J / c = 18 ms spin-up is over); stretches of 4 intervals
        t, q = np.array(t[4:]), np.array(q[4:])
        far = np.abs(target - q) > E_CLIP_RAD
        t, q = t[far], q[far]
        for k in range(0, len(q) - 4, 4):
            i = slice(k, k + 5)
            dqs.append(q[k + 4] - q[k])
            dts.append(t[k + 4] - t[k])
            gdts.append(np.trapezoid(mgr * np.cos(q[i]), t[i]))
    fit = fit_slew(dqs, dts, gdts)
    want_c = p.stall_torque / p.no_load_speed + bv
    assert fit["damping"] == pytest.approx(want_c, rel=0.03)
    assert fit["stall_eff"] == pytest.approx(p.stall_torque - bd, rel=0.03)


def test_slew_paths_stay_clear_and_pass_the_plan_checks(scout3):
    tests = slew_tests(scout3)
    assert sorted(j for j, _, _ in tests) == [1, 2]          # joints 2 and 3; joint 1 has no g
    for j, a, b in tests:
        moved = np.nonzero(np.abs(b - a) > 0)[1]
        assert set(moved) == {j} and np.all(np.abs(b - a)[:, j] > 0.99)
        for leg in (slew_plan(scout3, a, b, "x"), slew_plan(scout3, b, a, "y")):
            assert np.allclose(leg.q[0], leg.q[1]) and np.allclose(leg.q[2], leg.q[3])
