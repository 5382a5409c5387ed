"""The plant stepped inside the bridge (PROTOCOL.md "PLANT and RUN") against the plant stepped
in the Python process tick by tick: the same bits. And the C step (plant_tick.c) against
scout_model.integrate.rk4_step over plant_rhs.c, the pots' noise taken ahead against row by
row, and the RUN's refusals."""

import ctypes

import numpy as np
import pytest
from scout_model import load_robot
from scout_model.integrate import rk4_step
from scout_model.payload import Payload

from scout_hil.bridge import Bridge, BridgeError
from scout_hil.line_traj import robot_of, start_pose
from scout_hil.plant import ArmPlant, Plant
from scout_hil.pot import PotBank, PotParams
from scout_hil.servo import ServoBank, ServoParams
from scout_hil.sim import HilSim

CASES = {
    "both arms, one held object": dict(payload=Payload.held_object(0.3)),
    "left arm, a point mass": dict(arms=("left",), payload=Payload.point_masses(0.09)),
    "flexible joints": dict(flexible=True, payload=Payload.point_masses(0.05)),
}


def _sim(elf, case, **kw):
    robot = robot_of("scout3_flex" if case.get("flexible") else "scout3")
    return HilSim(elf, robot, q0=start_pose(robot_of()), seed=3, **case, **kw)


def _run(elf, case, ticks, in_bridge):
    """`ticks` ticks of the firmware holding its start pose, a watchdog reset half-way."""
    with _sim(elf, case) as sim:
        sim.schedule_reset((ticks // 2) * sim.cycles + 1234, "watchdog")
        if in_bridge:
            sim.run(ticks * sim.dt)
        else:
            for _ in range(ticks):
                sim.step()
        sv = sim.plant.servos
        state = (sv.target.copy(), sv.driving.copy(), sv.pulse_us.copy(), sv.ever_driven.copy())
        return sim.record.arrays(), sim.plant.x.copy(), state, sim.resets, sim.k


@pytest.mark.parametrize("name", list(CASES))
def test_a_run_in_the_bridge_gives_the_bits_of_the_ticks_one_by_one(scout_elf, name):
    a = _run(scout_elf, CASES[name], 1500, in_bridge=False)
    b = _run(scout_elf, CASES[name], 1500, in_bridge=True)
    ra, rb = a[0], b[0]
    assert ra.keys() == rb.keys()
    for k in ra:
        assert ra[k].dtype == rb[k].dtype, k
        assert np.array_equal(ra[k], rb[k]), f"{name}: record {k!r} differs"
    assert np.array_equal(a[1], b[1])
    for x, y in zip(a[2], b[2]):
        assert np.array_equal(x, y, equal_nan=True)
    assert a[3] == b[3] and len(a[3]) == 1 and a[4] == b[4] == 1500
    assert np.ptp(ra["q"], axis=0).max() > 0.0          # the plant moved (it was not held)


def test_the_host_link_over_runs_sends_and_gets_the_same_bytes(scout_elf):
    """line_traj through scout-host's link on the stream port: with the plant in the bridge
    (RUNs between firmware frames) the host sends the same bytes at the same ticks and gets
    the firmware's bytes unchanged (the last frame still in flight at the end aside)."""
    from scout_bench import experiment as ex
    r1 = ex.run_line(scout_elf, case="one", payload=0.09, settle=0.3)
    r2 = ex.run_line(scout_elf, case="one", payload=0.09, settle=0.3,
                     on_reply=lambda s, r: None)          # a hook: every tick in Python
    assert r1.uart_in == r2.uart_in
    assert r2.uart_out.startswith(r1.uart_out) and len(r2.uart_out) - len(r1.uart_out) < 300
    assert r1.done and r1.peak_err_true == r2.peak_err_true and r1.final_err == r2.final_err
    for k in ("q", "qd", "pulse_us", "adc_mv"):
        assert np.array_equal(r1.rec[k], r2.rec[k]), k


@pytest.fixture(scope="module")
def robot():
    return load_robot("scout3")


def _plant(robot, q0, flexible=False):
    arms = [ArmPlant(a.name, robot.with_payload(0.05), q, a.base)
            for a, q in zip(robot.arms, q0)]
    servos = ServoBank([ServoParams.from_joint(j) for _ in arms for j in robot.joints])
    return Plant(arms, servos, None, flexible=flexible)


@pytest.mark.parametrize("held", [False, True])
def test_the_c_step_is_rk4_step_over_plant_rhs_bit_for_bit(robot, held):
    q0 = start_pose(robot_of())
    p = _plant(robot, q0)
    pulses = np.array([s.angle_to_pulse(q + 0.2) for s, q in zip(p.servos.params, p.q)])
    attached = np.ones(p.N, bool)
    if held:
        attached[3:] = False                 # the right arm never driven: held still
    p.command(pulses, attached)
    p._x[p.N:] = np.linspace(-0.5, 0.5, p.N)             # speeds, zeroed where held
    c = p._c
    lib = c.lib
    x0, t0 = p.x.copy(), p.t

    def f(t, x):                                  # plant_rhs.c alone, stage by stage
        c.v("x")[:len(x)] = x
        assert lib.plant_rhs(ctypes.c_void_p(ctypes.addressof(c.P))) == 0
        return c.v("xdot")[:len(x)].copy()
    x = x0.copy()
    free = np.repeat(p.servos.ever_driven.reshape(2, 3).all(axis=1), 3).astype(float)
    x[p.N:2 * p.N] *= free
    c.P.any_held = int(held)
    c.v("free")[:p.N] = free
    c.v("target")[:p.N] = p.servos.target
    c.v("driving")[:p.N] = p.servos.driving
    for _ in range(3):
        x = rk4_step(f, t0, x, 1e-3 / 3)
    p._set_x(x0.copy())
    p.step(1e-3, 3)
    assert np.array_equal(p.x, x), np.max(np.abs(p.x - x))
    assert (p.x[p.N + 3:] == 0.0).all() == held


def test_noise_taken_ahead_is_the_stream_row_by_row(robot):
    params = [PotParams.from_joint(j) for _ in range(2) for j in robot.joints]
    a, b = PotBank(params, seed=5), PotBank(params, seed=5)
    rows = [a._noise().copy() for _ in range(3000)]
    got = []
    for n, used in ((700, 650), (1000, 1000), (400, 3), (2000, 1347)):
        block = b.peek_noise(n).copy()
        got.extend(block[:used])
        b.skip_noise(used)
    assert np.array_equal(np.array(rows), np.array(got))


def test_a_run_before_the_plant_is_loaded_is_refused(test_fw):
    with Bridge(test_fw) as b:
        with pytest.raises(BridgeError, match="RUN before PLANT"):
            b.run(5, 16000, 0xFFFFFFFF, b"", 0, 1e-3, 1, np.zeros(40), np.zeros((5, 6)))
