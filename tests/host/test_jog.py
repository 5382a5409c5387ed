"""scout-host jog on the host: key decoding, a Cartesian step through the planner's IK, and the
workspace refusals, against independent references (refmodel's hand-multiplied D-H forward
kinematics of the joint angles, the servo speeds and limits of the description written out
here)."""
import numpy as np
import pytest
import refmodel

from scout_hil.line_traj import start_pose
from scout_host.errors import UserError
from scout_host.jog.keys import ScriptedKeys, decode
from scout_host.jog.loop import check_options
from scout_host.jog.stepper import Stepper, JogRefused

PERIOD = 0.05


def world_ee(robot, a, q):
    return refmodel.fk(robot.spec, q)[:3, 3] + np.asarray(robot.arms[a].base)


def test_keys_decode_letters_arrows_and_split_escape_sequences():
    assert decode(b"dawsrf")[0] == ["x+", "x-", "y+", "y-", "z+", "z-"]
    assert decode(b"\x1b[C\x1b[D\x1b[A\x1b[B\x1b[5~\x1b[6~")[0] == ["x+", "x-", "y+", "y-", "z+", "z-"]
    keys, rest = decode(b"d\x1b[")                  # an arrow cut in two reads
    assert keys == ["x+"] and rest == b"\x1b["
    assert decode(rest + b"C")[0] == ["x+"]
    assert decode(b"zq\x03")[0] == ["quit", "quit"]  # unknown z ignored
    with pytest.raises(ValueError, match="scripted key 'up'"):
        ScriptedKeys([(0.0, "up")])


def test_bad_step_or_speed_is_named():
    with pytest.raises(UserError, match="--step 50"):
        check_options(50, 40)
    with pytest.raises(UserError, match="--speed 0"):
        check_options(2, 0)


@pytest.mark.parametrize("active", [(True, True), (True, False), (False, True)])
def test_a_step_reaches_the_intended_cartesian_target(scout3, active):
    q0 = start_pose(scout3)
    s = Stepper(scout3, q0, active, PERIOD)
    p0 = [world_ee(scout3, a, q0[a]) for a in range(2)]
    total = np.zeros(3)
    for d in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [-1, 0, 0]):
        delta = 0.002 * np.array(d, dtype=float)
        total += s.advance(delta)
        np.testing.assert_allclose(s.advance(np.zeros(3)), 0.0)
    assert np.allclose(total, [0.002 - 0.002, 0.002, 0.0], atol=1e-12)
    q = s.channels().reshape(2, 3)
    for a in range(2):
        want = p0[a] + (total if active[a] else 0.0)
        np.testing.assert_allclose(world_ee(scout3, a, q[a]), want, atol=1e-9)
        if not active[a]:
            np.testing.assert_array_equal(q[a], q0[a])   # the other arm holds exactly


def test_a_step_too_fast_for_a_servo_is_shortened_not_refused(scout3):
    q0 = start_pose(scout3)
    s = Stepper(scout3, q0, (True, True), PERIOD)
    want = np.array([0.0, 0.0, 0.02])              # 20 mm in 50 ms: 0.4 m/s
    taken = s.advance(want)
    assert 0 < np.linalg.norm(taken) < np.linalg.norm(want)
    np.testing.assert_allclose(taken / np.linalg.norm(taken), [0, 0, 1], atol=1e-12)
    # the description's servo speeds, half of them (the stepper's headroom)
    cap = []
    for j in scout3.joints:
        cap.append(min(j.actuator.no_load_speed, j.servo.datasheet_no_load_speed))
    dq = np.abs(s.channels().reshape(2, 3) - q0) / PERIOD
    assert np.all(dq <= 0.5 * np.array(cap)[None, :] + 1e-9)
    assert np.max(dq / (0.5 * np.array(cap))[None, :]) > 0.9   # shortened just enough


def _run_to_edge(s, d, step=0.005):
    last = s.p.copy()
    for _ in range(200):
        try:
            s.advance(step * np.asarray(d, dtype=float))
        except JogRefused as e:
            return str(e), last
        last = s.p.copy()
    raise AssertionError("no limit reached")


def test_a_key_held_past_the_workspace_edge_is_refused_naming_the_limit(scout3):
    q0 = start_pose(scout3)
    # up: the arm stretches past its reach a2 + a3 = 0.31 m from the shoulder
    s = Stepper(scout3, q0, (True, True), PERIOD)
    msg, last = _run_to_edge(s, [0, 0, 1])
    assert "out of reach" in msg and "0.310 m" in msg and "left arm" in msg
    shoulder = np.asarray(scout3.arms[0].base) + [0, 0, scout3.spec.dh[0].d]
    assert np.linalg.norm(s.p[0] - shoulder) <= 0.31
    np.testing.assert_array_equal(s.p, last)          # a refused step changes nothing
    # back toward the base: joint 2 reaches its lower limit -pi (the description's)
    s = Stepper(scout3, q0, (True, True), PERIOD)
    msg, _ = _run_to_edge(s, [-1, 0, 0])
    assert "joint L2 (shoulder_pitch)" in msg and "L2_Q_MIN = -3.1416 rad" in msg
    assert s.q[0, 1] >= scout3.joints[1].limits[0]
    # the firmware's own (calibrated) limit wins when it is tighter
    prm = {"L1_Q_MIN": -1.5708, "L1_Q_MAX": float(q0[0, 0]) + 0.01}
    s = Stepper(scout3, q0, (True, False), PERIOD, prm)
    msg, _ = _run_to_edge(s, [0, 1, 0], step=0.002)   # y+ turns the left arm's yaw up
    assert "joint L1" in msg and "firmware soft limit L1_Q_MAX" in msg
    assert s.q[0, 0] <= float(q0[0, 0]) + 0.01
    # straight out in front: the arm stretches into a singularity
    s = Stepper(scout3, q0, (True, True), PERIOD)
    msg, _ = _run_to_edge(s, [1, 0, 0])
    assert "singularity" in msg and "condition number" in msg
