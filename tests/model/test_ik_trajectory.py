"""Inverse kinematics and trajectories against the study's stated numbers (scout.md,
studies.md) and the reference forward kinematics."""
import numpy as np
import pytest

import refmodel as ref
from scout_model.ik import joint_samples, scout_ik
from scout_model.trajectory import load_trajectory

Q_L0 = np.array([-0.6747, -2.4951, 2.3529])     # scout.md, left arm (base y = +0.08)
Q_R0 = np.array([0.6747, -2.4951, 2.3529])      # right arm (base y = -0.08)
START = np.array([0.1, 0.0, 0.15])              # line_traj start, world frame
END = np.array([0.05, 0.0, 0.3])


def arm(robot, name):
    (a,) = [a for a in robot.spec.arms if a.name == name]
    return a


def test_scout3_arm_bases(scout3):
    np.testing.assert_allclose(arm(scout3, "left").base, [0.0, 0.08, 0.0])
    np.testing.assert_allclose(arm(scout3, "right").base, [0.0, -0.08, 0.0])


@pytest.mark.parametrize("side,q_expected", [("left", Q_L0), ("right", Q_R0)])
def test_scout_ik_reproduces_study_initial_joints(scout3, side, q_expected):
    base = np.asarray(arm(scout3, side).base)
    q = scout_ik(scout3, START - base)
    assert np.max(np.abs(q - q_expected)) <= 1e-4, f"{side}: IK {q} vs study {q_expected}"
    # and the IK solution really reaches the start (reference fk)
    np.testing.assert_allclose(ref.fk(scout3.spec, q)[:3, 3] + base, START, atol=1e-12)


@pytest.mark.parametrize("side,q_expected", [("left", Q_L0), ("right", Q_R0)])
def test_joint_samples_of_line_traj(scout3, side, q_expected):
    tr = load_trajectory("line_traj")
    base = np.asarray(arm(scout3, side).base)
    times = np.linspace(0.0, tr.duration, 31)
    q, qd, qdd = joint_samples(scout3, tr, times, base=base)
    assert np.max(np.abs(q[0] - q_expected)) <= 1e-4
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-12)          # starts at rest
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-12)         # ends at rest
    # every sample on the line (reference fk), velocities map to the profile through J
    for k, t in enumerate(times):
        p = ref.fk(scout3.spec, q[k])[:3, 3] + base
        np.testing.assert_allclose(p, tr.position([t])[0], atol=1e-10)
    # one branch throughout: no jumps between neighbouring samples
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.1
    # qd solves J qd = v with J by finite differences of the reference fk (square 3x3)
    V = tr.velocity(times)
    h = 1e-6
    for k in range(len(times)):
        J = np.column_stack([(ref.fk(scout3.spec, q[k] + h * e)[:3, 3]
                              - ref.fk(scout3.spec, q[k] - h * e)[:3, 3]) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(J @ qd[k], V[k], atol=1e-9)


def test_line_traj_profile_integrates_to_study_displacement():
    """scout.md: Xdot = -t^4/162 + t^3/27 - t^2/18, Zdot = t^4/54 - t^3/9 + t^2/6 over 3 s
    integrate to -0.05 m and +0.15 m (own quadrature of the printed profile), and the
    trajectory file reproduces that profile and its end points."""
    t = np.linspace(0.0, 3.0, 3001)
    xdot = -t ** 4 / 162 + t ** 3 / 27 - t ** 2 / 18
    zdot = t ** 4 / 54 - t ** 3 / 9 + t ** 2 / 6
    simpson = lambda y: (t[1] - t[0]) / 3 * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum())
    assert abs(simpson(xdot) - (-0.05)) < 1e-12
    assert abs(simpson(zdot) - 0.15) < 1e-12
    tr = load_trajectory("line_traj")
    assert tr.duration == 3.0
    v = tr.velocity(t)
    np.testing.assert_allclose(v[:, 0], xdot, atol=1e-15)
    np.testing.assert_allclose(v[:, 1], 0.0, atol=0)
    np.testing.assert_allclose(v[:, 2], zdot, atol=1e-15)
    np.testing.assert_allclose(tr.position([0.0])[0], START, atol=1e-15)
    np.testing.assert_allclose(tr.position([3.0])[0], END, atol=1e-15)
    # a straight line: every point on the segment START -> END
    P = tr.position(t)
    d = (END - START) / np.linalg.norm(END - START)
    off = (P - START) - np.outer((P - START) @ d, d)
    assert np.max(np.abs(off)) < 1e-15


def test_planar3_initial_joints_reach_circle_start(planar3):
    """studies.md A: q_l(0), q_r(0) put both end effectors at (0.5, 0), the circle's start,
    with the object angle psi_l = 0, psi_r = pi (q1 + q2 + q3)."""
    for a, psi in [(arm(planar3, "left"), 0.0), (arm(planar3, "right"), np.pi)]:
        q = np.asarray(a.initial_q)
        T = ref.fk(planar3.spec, q)
        p = T[:3, 3] + np.asarray(a.base)
        assert np.max(np.abs(p[:2] - [0.5, 0.0])) <= 1e-3, f"{a.name}: end effector at {p}"
        assert abs(p[2]) < 1e-12
        ang = np.arctan2(T[1, 0], T[0, 0])
        assert abs((ang - psi + np.pi) % (2 * np.pi) - np.pi) <= 1e-3
    np.testing.assert_allclose(arm(planar3, "left").initial_q, [-0.6069, 1.6333, -1.0265])
    np.testing.assert_allclose(arm(planar3, "right").initial_q, [-2.5074, -2.6811, 8.3301])


def test_joint_samples_accelerations(scout3):
    """qdd of joint_samples satisfies J qdd + Jdot qd = the path's acceleration, J and
    Jdot qd by finite differences of the reference fk."""
    tr = load_trajectory("line_traj")
    base = np.asarray(arm(scout3, "left").base)
    times = np.linspace(0.1, 2.9, 8)
    q, qd, qdd = joint_samples(scout3, tr, times, base=base)
    Acc = tr.acceleration(times)
    s = scout3.spec

    def Jpos(qk, h=1e-6):
        return np.column_stack([(ref.fk(s, qk + h * e)[:3, 3] - ref.fk(s, qk - h * e)[:3, 3]) / (2 * h)
                                for e in np.eye(3)])

    for k in range(len(times)):
        hh = 1e-4
        Jdot_qd = (Jpos(q[k] + hh * qd[k]) - Jpos(q[k] - hh * qd[k])) @ qd[k] / (2 * hh)
        np.testing.assert_allclose(Jpos(q[k]) @ qdd[k] + Jdot_qd, Acc[k], atol=1e-6)
