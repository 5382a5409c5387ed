"""The arm plant (shared scout_model model + servo models): the compiled per-stage path against
the numpy reference, statics against physics, the two-arm grasp, hard stops, flexible joints,
and the closed loop with the test firmware."""

import struct

import numpy as np
import pytest
from scout_model import load_robot

from scout_hil.grasp import GraspedObject
from scout_hil.plant import ArmPlant, Plant
from scout_hil.pot import PotBank, PotParams, adc_counts
from scout_hil.servo import ServoBank, ServoParams
from scout_hil.sim import HilSim

Q_START = [(-0.6747, -2.4951, 2.3529), (0.6747, -2.4951, 2.3529)]   # scout.md, line_traj start
G = 9.81


@pytest.fixture(scope="module")
def robot():
    return load_robot("scout3")


@pytest.fixture(scope="module")
def robot_flex():
    return load_robot("scout3_flex")


def make_plant(robot, payload=(0.0, 0.0), numbers="study", model_eval="compiled", q0=Q_START,
               coupling=None, flexible=False, drive=None, **kw):
    arms = [ArmPlant(a.name, robot.with_payload(m), q, a.base)
            for a, m, q in zip(robot.arms, payload, q0)]
    servos = ServoBank([ServoParams.from_joint(j, numbers, drive=drive)
                        for _ in arms for j in robot.joints])
    pots = PotBank([PotParams.from_joint(j) for _ in arms for j in robot.joints], seed=1)
    return Plant(arms, servos, pots, model_eval=model_eval, coupling=coupling, flexible=flexible, **kw)


def pulses_for(plant, q):
    return np.array([p.angle_to_pulse(qi) for p, qi in zip(plant.servos.params, q)])


def hold(plant, q=None, seconds=1.5, dt=1e-3):
    plant.command(pulses_for(plant, plant.q if q is None else q), np.ones(plant.N, bool))
    for _ in range(int(round(seconds / dt))):
        plant.step(dt)


@pytest.mark.parametrize("numbers,payload", [("study", 0.0), ("study", 0.09), ("datasheet", 0.0)])
def test_gravity_sag_equals_load_over_stiffness(robot, numbers, payload):
    plant = make_plant(robot, (payload, payload), numbers)
    hold(plant, seconds=2.0)
    q = plant.q
    e = plant.servos.target - q
    s = plant.servos
    for a, arm in enumerate(plant.arms):
        g = arm.robot.g(q[3 * a:3 * a + 3])
        for j in range(3):
            i = 3 * a + j
            if abs(g[j]) < 1e-9:
                assert abs(e[i]) <= s.band[i] + 1e-4          # nothing loads joint 1
                continue
            assert abs(g[j]) < s.stall[i]
            # u = k (|e| - band) sign(e) = g(q): the sag; Coulomb friction leaves < 0.01 N m / k
            want = np.sign(g[j]) * (abs(g[j]) / s.k[i] + s.band[i])
            assert e[i] == pytest.approx(want, abs=1e-3), (a, j)
    assert np.allclose(e[:3], e[3:], atol=1e-6)          # mirror images: same sag


def test_payload_deepens_sag(robot):
    sags = []
    for m in (0.0, 0.05, 0.1):
        plant = make_plant(robot, (m, m))
        hold(plant)
        sags.append(abs(plant.servos.target[2] - plant.q[2]))
    assert sags[0] < sags[1] < sags[2]


def slew(plant, steps=300, dt=1e-3, substeps=1):
    target = plant.q + np.array([0.4, 0.5, -0.6, -0.4, 0.3, 0.5])
    plant.command(pulses_for(plant, target), np.ones(6, bool))
    out = []
    for _ in range(steps):
        plant.step(dt, substeps)
        out.append(plant.x)
    return np.array(out)


@pytest.mark.parametrize("case,drive", [("rigid", None), ("grasp", None), ("flexible", None),
                                        ("flexible+grasp", None), ("rigid", "brake"),
                                        ("rigid", "pd"), ("flexible", "brake")])
def test_compiled_equals_numpy_reference(robot, robot_flex, case, drive):
    """plant_rhs.c + scout_codegen's compiled qdd give the numpy model's RK4 trajectory (the
    slew crosses the clip, the linear range and the deadband: every branch of each drive)."""
    flexible = "flexible" in case
    r = robot_flex if flexible else robot
    runs = []
    for mode in ("compiled", "stage"):
        cp = GraspedObject(0.3) if "grasp" in case else None
        plant = make_plant(r, (0.05, 0.05) if cp is None else (0.0, 0.0), model_eval=mode,
                           coupling=cp, flexible=flexible, drive=drive)
        runs.append(slew(plant, 200))
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-9


def test_rk4_step_converged(robot):
    """1 ms RK4 steps against 0.25 ms on a fast slew (servos on their motor line)."""
    err = np.max(np.abs(slew(make_plant(robot, (0.05, 0.05)))[:, :6]
                        - slew(make_plant(robot, (0.05, 0.05)), substeps=4)[:, :6]))
    assert err < 1e-3                 # rad (the motor line and the hard-sign friction have kinks)


def test_grasp_shares_the_weight(robot):
    """Two arms holding 0.3 kg at one point: the springs carry m g between them (symmetric:
    half each), the drift is the static stretch, and the grasp sinks about as far as an end
    effector with m/2 lumped on it. Not exactly: each arm alone would also sag radially in its
    own vertical plane; the closed chain forbids the end effectors to part, so a squeeze
    appears along y and turns the joint-1 servos (which the lumped case never loads)."""
    m = 0.3
    obj = GraspedObject(m)
    plant = make_plant(robot, coupling=obj)
    hold(plant, seconds=2.0)
    F = obj.forces(plant)
    assert F.sum(axis=0) == pytest.approx([0.0, 0.0, -m * G], abs=1e-2)
    assert F[0, 2] == pytest.approx(F[1, 2], abs=1e-2)
    assert np.allclose(obj.drift(plant), m * G / 2 / obj.K, rtol=0.05, atol=2e-6)
    lumped = make_plant(robot, (m / 2, m / 2))
    hold(lumped, seconds=2.0)
    z, z_lumped = plant.ee_positions()[:, 2], lumped.ee_positions()[:, 2]
    assert np.max(np.abs(z - z_lumped)) < 1.5e-3
    sq = GraspedObject.internal(F)
    assert abs(sq[1]) > 0.1 and abs(sq[0]) < abs(sq[1])      # N: the chain's own squeeze
    k1 = plant.servos.k[0]
    tau1 = (F[0] @ plant.arms[0].robot.jacobian(plant.q[:3])[:3])[0]    # joint-1 load, N m
    assert abs(plant.servos.target[0] - plant.q[0]) == pytest.approx(
        abs(tau1) / k1 + plant.servos.band[0], abs=1.5e-3)


def test_grasp_transmits_squeeze(robot):
    """Arms commanded apart while holding: the internal force grows, the object stays between."""
    obj = GraspedObject(0.1)
    plant = make_plant(robot, coupling=obj)
    hold(plant, seconds=0.5)
    q = plant.q
    q[0] -= 0.02                      # left arm's base yaw turns its end effector to -y
    q[3] += 0.02
    hold(plant, q, seconds=1.0)
    F = obj.forces(plant)
    sq = GraspedObject.internal(F)
    assert abs(sq[1]) > 1.0           # N, along the line between the bases (y)
    assert np.all(np.isfinite(plant.x)) and np.max(obj.drift(plant)) < 2e-3


def test_limp_arm_rests_on_hard_stop(robot):
    plant = make_plant(robot)
    hold(plant, seconds=0.2)
    plant.command(pulses_for(plant, plant.q), np.zeros(6, bool))   # pulses stop: limp
    for _ in range(3000):
        plant.step(1e-3)
    q = plant.q
    assert np.all(q >= plant.stop_lo - 0.02) and np.all(q <= plant.stop_hi + 0.02)
    assert np.max(np.abs(plant.qd)) < 1e-2                         # came to rest
    on_stop = (q < plant.stop_lo) | (q > plant.stop_hi)
    assert on_stop.any()


def test_held_until_every_servo_of_the_arm_pulses(robot):
    plant = make_plant(robot)
    q0 = plant.q
    for _ in range(200):
        plant.step(1e-3)
    assert np.array_equal(plant.q, q0)          # never pulsed: resting in the start pose
    att = np.array([True, True, False, True, True, True])
    plant.command(pulses_for(plant, q0), att)
    for _ in range(100):
        plant.step(1e-3)
    assert np.array_equal(plant.q[:3], q0[:3])  # left arm: one servo still silent -> held
    assert not np.array_equal(plant.q[3:], q0[3:])
    plant.command(pulses_for(plant, q0), np.ones(6, bool))
    for _ in range(300):
        plant.step(1e-3)
    held = plant.q
    plant.command(pulses_for(plant, q0), np.zeros(6, bool))   # pulses stop: limp
    for _ in range(300):
        plant.step(1e-3)
    g = plant.arms[0].robot.g(held[:3])
    drop = plant.q - held
    assert abs(drop[2]) > 0.05 and np.sign(drop[2]) == -np.sign(g[2])   # falls with gravity


def test_flexible_statics(robot_flex):
    """Flexible joints: the spring carries the link's gravity (th - q = g / k) and the servo
    carries it at its output shaft (target - th = g / k_servo + band)."""
    plant = make_plant(robot_flex, (0.05, 0.05), flexible=True)
    plant.command(pulses_for(plant, plant.theta), np.ones(6, bool))
    for _ in range(4000):
        plant.step(1e-3)
    q, th = plant.q, plant.theta
    s = plant.servos
    for a, arm in enumerate(plant.arms):
        g = arm.robot.g(q[3 * a:3 * a + 3])
        for j in (1, 2):
            i = 3 * a + j
            assert th[i] - q[i] == pytest.approx(g[j] / plant.k_flex[i], abs=2e-4)
            want = np.sign(g[j]) * (abs(g[j]) / s.k[i] + s.band[i])
            assert s.target[i] - th[i] == pytest.approx(want, abs=2e-3)


def test_closed_loop_with_test_firmware(robot, bridge_exe, test_fw):
    """The test firmware pulses its boot widths; the arms settle there (minus sag) and the
    firmware's ADC readings are the plant's pot voltages."""
    boot_us = np.array([1000, 1200, 1400, 1600, 1800, 2000])
    logs = []
    for _ in range(2):
        log = bytearray()
        with HilSim(test_fw, robot, q0=Q_START, seed=4, bridge=bridge_exe, log=log) as sim:
            sim.run(1.5)
            s = sim.plant.servos
            assert np.allclose(s.pulse_us, boot_us, atol=0.5)
            e = s.target - sim.plant.q
            assert np.all(np.abs(e) < 0.06)            # settled at the commanded angles, sagging
            out = bytearray()
            sim.step(b"\x1bA")
            while len(out) < 13:
                out += sim.step().uart_out
            counts = np.array(struct.unpack("<6H", bytes(out[out.index(b"A") + 1:][:12])))
            ideal = adc_counts(np.rint(1000 * (sim.pots.offset + sim.pots.gain * sim.plant.q)))
            assert np.all(np.abs(counts - ideal) <= 3)   # noise 2 mV, 4.9 mV per count
            rec = sim.record.arrays()
        logs.append((bytes(log), rec["q"].tobytes()))
    assert logs[0] == logs[1]                          # byte-identical replies and trajectories


def test_pipelined_lockstep_same_equilibrium(robot, bridge_exe, test_fw):
    """Pipelining (plant and bridge computing at once) delays each pulse by one tick only."""
    finals = []
    for pipeline in (False, True):
        with HilSim(test_fw, robot, q0=Q_START, seed=4, bridge=bridge_exe, pipeline=pipeline,
                    record=False) as sim:
            sim.run(1.2)
            finals.append(sim.plant.q)
            assert sim.k == 1200
    assert np.max(np.abs(finals[0] - finals[1])) < 2e-3


def test_one_arm_simulated(robot, bridge_exe, test_fw):
    """arms=("left",): three servos drive the plant, the right arm's pots hold its pose."""
    with HilSim(test_fw, robot, arms=("left",), q0=Q_START, bridge=bridge_exe, record=False) as sim:
        sim.run(0.5)
        assert sim.plant.N == 3
        mv = sim.adc_mv()
        right = np.rint(1000 * (sim.pots.offset[3:] + sim.pots.gain[3:] * np.array(Q_START[1])))
        assert np.all(np.abs(mv[3:] - right) <= 10)


@pytest.mark.parametrize("m", [0.0, 0.01])
def test_light_and_massless_objects_stay_stable(robot, m):
    """A light object is a fast mode of its own: sub-steps keep RK4 stable (as HilSim picks
    them); a massless one balances the grasp forces (F_0 = -F_1) and still binds the arms."""
    obj = GraspedObject(m)
    sub = obj.substeps(1e-3)
    assert sub == (1 if m == 0 else 5)
    for mode in ("compiled", "stage"):
        plant = make_plant(robot, coupling=obj, model_eval=mode)
        plant.command(pulses_for(plant, plant.q), np.ones(6, bool))
        for _ in range(300):
            plant.step(1e-3, sub)
        q = plant.q
        q[0] -= 0.02
        q[3] += 0.02
        plant.command(pulses_for(plant, q), np.ones(6, bool))
        for _ in range(300):
            plant.step(1e-3, sub)
        F = obj.forces(plant)
        assert np.all(np.isfinite(plant.x)) and np.max(obj.drift(plant)) < 1e-3
        assert F.sum(axis=0) == pytest.approx(-m * G * np.array([0, 0, 1.0]), abs=0.02)
