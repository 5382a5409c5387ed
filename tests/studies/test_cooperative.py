"""Optimal load distribution (cooperative.py) against the study's eqs 7-9 and the arm equation."""
import numpy as np
import pytest

from scout_model.cooperative import (RigidObject, distribute, embed_wrench, equal_split,
                                       object_wrench, optimal_load_distribution, task_rows)
from scout_model.ik import scout_ik


def scout_states(robot, rng, k):
    """k random two-arm Scout states near line_traj, with accelerations."""
    out = []
    for _ in range(k):
        p = np.array([0.08, 0.0, 0.22]) + rng.uniform(-0.03, 0.03, 3)
        qs = [scout_ik(robot, p - np.asarray(a.base)) for a in robot.arms]
        qds = [rng.uniform(-0.5, 0.5, 3) for _ in qs]
        qdds = [rng.uniform(-2, 2, 3) for _ in qs]
        out.append((qs, qds, qdds))
    return out


def literal_eqs_7_9(Js, hs, f_e, Qbars):
    """The study's eqs 7-9 with P_i = J_i^-T, written out independently of cooperative.py."""
    Ps = [np.linalg.inv(J.T) for J in Js]
    Qi = [np.linalg.inv(np.diag(q)) for q in Qbars]
    gamma = np.linalg.solve(sum(P @ Q @ P.T for P, Q in zip(Ps, Qi)),
                            sum(P @ h for P, h in zip(Ps, hs)) - f_e)
    us = [Q @ P.T @ gamma for P, Q in zip(Ps, Qi)]
    fs = [P @ (h - u) for P, h, u in zip(Ps, hs, us)]
    return us, fs


@pytest.mark.parametrize("qbar", [(1.0, 1.0), (0.49, 1.0), (2.0, 0.3)])
def test_old_equals_eqs_7_9_and_shares_sum_to_the_wrench(scout, qbar):
    rng = np.random.default_rng(1)
    obj = RigidObject.lumped(0.6)
    for qs, qds, qdds in scout_states(scout, rng, 5):
        f_e = object_wrench(obj, "position", scout.spec.gravity, rng.uniform(-1, 1, 3))
        Qbars = [np.full(3, s) for s in qbar]
        us, fs, internal = optimal_load_distribution([scout, scout], qs, qds, qdds, f_e, Qbars)
        np.testing.assert_allclose(sum(fs), f_e, atol=1e-12)
        Js = [scout.jacobian(q)[:3] for q in qs]
        hs = [scout.inverse_dynamics(q, qd, qdd) for q, qd, qdd in zip(qs, qds, qdds)]
        us_ref, fs_ref = literal_eqs_7_9(Js, hs, f_e, Qbars)
        for a, b in zip(us + fs, us_ref + fs_ref):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
        for u, J, f, h in zip(us, Js, fs, hs):          # each arm's equation (2) holds
            np.testing.assert_allclose(u + J.T @ f, h, atol=1e-12)
        assert internal >= 0


def test_old_is_the_constrained_minimum(scout):
    """No feasible perturbation of the shares lowers sum u^T Qbar u."""
    rng = np.random.default_rng(2)
    qs, qds, qdds = scout_states(scout, rng, 1)[0]
    f_e = np.array([0.3, -0.2, -6.0])
    Qbars = [np.full(3, 0.7), np.ones(3)]
    us, fs, _ = optimal_load_distribution([scout, scout], qs, qds, qdds, f_e, Qbars)
    Js = [scout.jacobian(q)[:3] for q in qs]
    hs = [scout.inverse_dynamics(q, qd, qdd) for q, qd, qdd in zip(qs, qds, qdds)]

    def cost(f1):
        f2 = f_e - f1
        return sum((h - J.T @ f) @ np.diag(Q) @ (h - J.T @ f) for h, J, f, Q in zip(hs, Js, (f1, f2), Qbars))

    c0 = cost(fs[0])
    for _ in range(50):
        assert cost(fs[0] + rng.normal(scale=0.05, size=3)) > c0


def test_redundant_arms_keep_the_arm_equation():
    """n > d (the 7-DoF case): the exact minimiser satisfies u_i + J_i^T f_i = h_i, which the
    pseudo-inverse form of eqs 7-9 does not; the shares still sum to f_e."""
    rng = np.random.default_rng(3)
    Js = [rng.normal(size=(6, 7)) for _ in range(4)]
    hs = [rng.normal(size=7) for _ in range(4)]
    f_e = rng.normal(size=6)
    Qbars = [np.ones(7)] * 4
    sh = distribute(Js, hs, f_e, Qbars)
    np.testing.assert_allclose(sum(sh.f_e), f_e, atol=1e-12)
    for u, J, f, h in zip(sh.u, Js, sh.f_e, hs):
        np.testing.assert_allclose(u + J.T @ f, h, atol=1e-10)
    np.testing.assert_allclose(sum(sh.internal), 0, atol=1e-12)
    # the pseudo-inverse reading of eqs 7-9 violates (2) by the null-space part of h
    Ps = [np.linalg.pinv(J.T) for J in Js]
    gamma = np.linalg.solve(sum(P @ P.T for P in Ps), sum(P @ h for P, h in zip(Ps, hs)) - f_e)
    u0 = Ps[0].T @ gamma
    f0 = Ps[0] @ (hs[0] - u0)
    assert np.linalg.norm(u0 + Js[0].T @ f0 - hs[0]) > 1e-3


def test_one_arm_takes_the_whole_wrench_whatever_qbar(scout):
    rng = np.random.default_rng(4)
    qs, qds, qdds = scout_states(scout, rng, 1)[0]
    f_e = np.array([0.0, 0.0, -2.7])
    for s in (0.1, 1.0, 7.0):
        us, fs, internal = optimal_load_distribution([scout], qs[:1], qds[:1], qdds[:1], f_e, [np.full(3, s)])
        np.testing.assert_allclose(fs[0], f_e, atol=1e-12)
        assert internal < 1e-12


def test_equal_split_and_object_wrench(scout, planar):
    g = scout.spec.gravity
    f = object_wrench(RigidObject.lumped(0.5), "position", g, np.zeros(3))
    np.testing.assert_allclose(f, [0, 0, -0.5 * 9.81])          # at rest it pulls the grippers down
    box = RigidObject.planar_box(2.0, 0.5, 0.1)
    fp = object_wrench(box, "planar", planar.spec.gravity, [1.0, 2.0, 0.0], [0, 0, 3.0], [0, 0, 4.0])
    np.testing.assert_allclose(fp, [-2.0, -2.0 * (2.0 + 9.81), -2.0 * 0.26 / 12 * 4.0])
    assert task_rows("planar") == [0, 1, 5]
    np.testing.assert_allclose(embed_wrench([1, 2, 3], "planar"), [1, 2, 0, 0, 0, 3])
    rng = np.random.default_rng(5)
    qs, qds, qdds = scout_states(scout, rng, 1)[0]
    us, fs, sq = equal_split([scout, scout], qs, qds, qdds, f)
    np.testing.assert_allclose(fs[0], f / 2)
    assert sq == 0.0
