"""The arm plant (shared scout_codegen model + servo models) and the closed loop with the test firmware."""

import struct

import numpy as np
import pytest
from scout_codegen import load_robot

from scout_hil.plant import ArmPlant, Plant
from scout_hil.pot import PotBank, PotParams, adc_counts
from scout_hil.servo import ServoBank, ServoParams
from scout_hil.sim import HilSim

Q_START = [(-0.6747, -2.4951, 2.3529), (0.6747, -2.4951, 2.3529)]   # scout.md, line_traj start


@pytest.fixture(scope="module")
def robot():
    return load_robot("scout3")


def make_plant(robot, payload=(0.0, 0.0), numbers="study", model_eval="step", q0=Q_START,
               coupling=None):
    arms = [ArmPlant(a.name, robot.with_payload(m), q, a.base)
            for a, m, q in zip(robot.arms, payload, q0)]
    servos = ServoBank([ServoParams.from_joint(j, numbers) for _ in arms for j in robot.joints])
    pots = PotBank([PotParams.from_joint(j) for _ in arms for j in robot.joints], seed=1)
    return Plant(arms, servos, pots, model_eval=model_eval, coupling=coupling)


class HangingWeight:
    """A coupling with one state (a counter of nothing: xo_dot = 1) that pulls each end
    effector down with m g: statically the same as a point payload m."""
    n_state = 1

    def __init__(self, m):
        self.m = m

    def initial_state(self, plant):
        return [0.0]

    def __call__(self, plant, t, q, qd, xo, J):
        fe = np.zeros((plant.A, 6))
        fe[:, 2] = -9.81 * self.m
        return [1.0], fe


def hold_pose_pulses(plant, q):
    return np.array([p.angle_to_pulse(qi) for p, qi in zip(plant.servos.params, q)])


@pytest.mark.parametrize("numbers,payload", [("study", 0.0), ("study", 0.09), ("datasheet", 0.0)])
def test_gravity_sag_equals_load_over_stiffness(robot, numbers, payload):
    plant = make_plant(robot, (payload, payload), numbers)
    q0 = plant.q
    plant.command(hold_pose_pulses(plant, q0), np.ones(6, bool))
    for _ in range(2000):
        plant.step(1e-3)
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
    # left and right arms are mirror images: same sag
    assert np.allclose(e[:3], e[3:], atol=1e-6)


def test_payload_deepens_sag(robot):
    sags = []
    for m in (0.0, 0.05, 0.1):
        plant = make_plant(robot, (m, m))
        plant.command(hold_pose_pulses(plant, plant.q), np.ones(6, bool))
        for _ in range(1500):
            plant.step(1e-3)
        sags.append(abs(plant.servos.target[2] - plant.q[2]))
    assert sags[0] < sags[1] < sags[2]


@pytest.mark.parametrize("model_eval", ["step", "stage"])
def test_coupling_wrench_equals_point_payload(robot, model_eval):
    """J^T f_e of a coupling and the model's own payload give the same static sag."""
    finals = []
    for payload, coupling in (((0.09, 0.09), None), ((0.0, 0.0), HangingWeight(0.09))):
        plant = make_plant(robot, payload, model_eval=model_eval, coupling=coupling)
        plant.command(hold_pose_pulses(plant, plant.q), np.ones(6, bool))
        for _ in range(1500):
            plant.step(1e-3)
        finals.append(plant.q)
    assert np.max(np.abs(finals[0] - finals[1])) < 1e-3
    assert plant.xo[0] == pytest.approx(1.5)              # the coupling's state is integrated


def test_step_and_stage_model_evaluation_agree(robot):
    """Holding M, Cbar, g over a 1 ms step costs about as much accuracy as RK4's own step:
    both against a 0.25 ms reference, on a fast slew (servos on their motor line)."""
    def run(mode, substeps):
        plant = make_plant(robot, (0.05, 0.05), model_eval=mode)
        target = plant.q + np.array([0.4, 0.5, -0.6, -0.4, 0.3, 0.5])
        plant.command(hold_pose_pulses(plant, target), np.ones(6, bool))
        traj = []
        for _ in range(300):
            plant.step(1e-3, substeps)
            traj.append(plant.q)
        return np.array(traj)

    ref = run("stage", 4)
    err_step = np.max(np.abs(run("step", 1) - ref))
    err_stage = np.max(np.abs(run("stage", 1) - ref))
    assert err_step < 1e-3                       # rad, during a slew of ~0.5 rad
    assert err_step < 2.5 * err_stage


def test_held_until_first_pulse_then_limp(robot):
    plant = make_plant(robot)
    q0 = plant.q
    for _ in range(200):
        plant.step(1e-3)
    assert np.array_equal(plant.q, q0)          # never pulsed: resting in the start pose
    plant.command(hold_pose_pulses(plant, q0), np.ones(6, bool))
    for _ in range(300):
        plant.step(1e-3)
    held = plant.q
    plant.command(hold_pose_pulses(plant, q0), np.zeros(6, bool))   # pulses stop: limp
    for _ in range(300):
        plant.step(1e-3)
    g = plant.arms[0].robot.g(held[:3])
    drop = plant.q - held
    assert abs(drop[2]) > 0.05 and np.sign(drop[2]) == -np.sign(g[2])   # falls with gravity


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
            r = sim.step(b"\x1bA")
            out += r.uart_out
            while len(out) < 13:
                out += sim.step().uart_out
            counts = np.array(struct.unpack("<6H", bytes(out[out.index(b"A") + 1:][:12])))
            ideal = adc_counts(np.rint(1000 * (sim.plant.pots.offset + sim.plant.pots.gain * sim.plant.q)))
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
