"""The m-arm closed loop (multiarm.py): its single-arm case, the two structures, flexible joints."""
import math

import numpy as np
import pytest

from scout_model.cooperative import RigidObject
from scout_model.laws import make_law
from scout_model.multiarm import (UniformSDRE, arm_trajectory, optimal_column, plan_arm,
                                    simulate_arms)
from scout_model.sdc import sdc, sdc_uniform, u_add
from scout_model.simulate import simulate_arm
from scout_model.trajectory import load_trajectory


def test_single_arm_regression_of_the_measured_dlcc_margin():
    """The number the single-arm loop gave before it became multiarm's m = 1 case."""
    res = simulate_arm("scout3", "line_traj", "psa1", payload=0.279)
    m, t, j = res.min_margin
    assert m == pytest.approx(0.0036981454331357355, rel=1e-9)
    assert (round(t, 3), j) == (1.386, 2)


def test_single_arm_with_qbar_identity_reproduces_the_independent_controller(scout, line):
    """One arm through OLD (Qbar = I, an object of zero mass) is the plain independent loop,
    bit for bit; with the payload as the object's wrench it is the payload-in-model loop to
    within what desired-versus-actual acceleration makes of it."""
    plain = simulate_arm(scout, line, "psa1", payload=0.0, duration=1.0)
    law = make_law(scout, "psa1", expansion="middle", traj=line.path)
    old = simulate_arms([scout], line, law=[law], obj=RigidObject.lumped(0.0),
                        bases=[scout.arms[0].base], Qbars=[np.ones(3)], duration=1.0)
    for k in ("q", "qd", "u"):
        assert np.array_equal(getattr(plain, k), getattr(old.arms[0], k))
    heavy = scout.with_payload(0.279)
    ref = simulate_arm(heavy, line, make_law(heavy, "psa1", expansion="middle", traj=line.path),
                       payload=0.279, duration=1.5)
    wr = simulate_arms([scout], line, law="psa1", obj=RigidObject.lumped(0.279),
                       bases=[scout.arms[0].base], duration=1.5)
    np.testing.assert_allclose(wr.arms[0].u, ref.u, atol=5e-3)     # friction at qd ~ 0 chatters
    assert abs(wr.min_margin[0] - ref.min_margin[0]) < 2e-3
    assert wr.arms[0].peak_error < 1e-4 and ref.peak_error < 1e-4


def test_uniform_and_independent_give_the_same_trajectory(scout, line):
    kw = dict(obj=RigidObject.lumped(0.558), bases=[a.base for a in scout.arms], duration=0.15)
    ind = simulate_arms([scout, scout], line, law="exact", structure="independent", **kw)
    uni = simulate_arms([scout, scout], line, law="exact", structure="uniform", **kw)
    for a, b in zip(ind.arms, uni.arms):
        np.testing.assert_allclose(a.q, b.q, atol=1e-10)
        np.testing.assert_allclose(a.u, b.u, atol=1e-8)
    assert ind.loads.squeeze.max() > 0.3 * 0.558 * 9.81      # OLD squeezes (control.md sec. 1)


def test_uniform_system_is_sdc_uniform_and_the_flexible_one_is_its_permutation(scout, scout_flex):
    rng = np.random.default_rng(0)
    xs = [np.r_[rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)] for _ in range(2)]
    U = UniformSDRE([scout, scout])
    A, B = U.system(xs)
    A0, B0, _ = sdc_uniform([scout, scout], xs)
    np.testing.assert_array_equal(A, A0)
    np.testing.assert_array_equal(B, B0)
    Uf = UniformSDRE([scout_flex, scout_flex])
    xf = [rng.uniform(-1, 1, 12) for _ in range(2)]
    Af, Bf = Uf.system(xf)
    X = np.concatenate(xf)[Uf.idx]
    u = rng.uniform(-1, 1, 6)
    parts = [sdc(scout_flex, x) for x in xf]
    ref = np.concatenate([p[0] @ x + p[1] @ u[3 * i:3 * i + 3] for i, (p, x) in enumerate(zip(parts, xf))])
    np.testing.assert_allclose(Af @ X + Bf @ u, ref[Uf.idx], atol=1e-9)


def test_flexible_dynamics_is_the_flexible_sdc_form(scout_flex):
    """xdot = A(x) x + B u - [0; 0; M^-1 u_add; 0]: the model and the SDC agree."""
    r = scout_flex
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = np.r_[rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)]
        u = rng.uniform(-1, 1, 3)
        f = np.r_[rng.uniform(-1, 1, 3), 0, 0, 0]
        A, B, ua = sdc(r, x, f_e=f, qd_coulomb=x[6:9])
        rhs = A @ x + B @ u
        rhs[6:9] -= np.linalg.solve(r.M(x[:3]), ua)
        np.testing.assert_allclose(r.flexible_dynamics(x, u, f), rhs, atol=1e-9)
        assert r.nx == 12
        np.testing.assert_array_equal(r.actuator_velocity(x), x[9:])


def test_flexible_uniform_matches_independent(scout_flex, line):
    kw = dict(obj=RigidObject.lumped(0.5), bases=[a.base for a in scout_flex.arms], duration=0.05)
    ind = simulate_arms([scout_flex] * 2, line, law="exact", **kw)
    uni = simulate_arms([scout_flex] * 2, line, law="exact", structure="uniform", **kw)
    for a, b in zip(ind.arms, uni.arms):
        np.testing.assert_allclose(a.u, b.u, atol=1e-7)
    assert ind.arms[0].peak_error < 1e-3


def test_planar_arms_start_at_the_stated_joints(planar):
    """Each arm's IK (seeded by its stated q(0), angle psi = 0 left, pi right) reproduces q(0)
    on both study paths, and the circle's rotation integrates to 90 degrees."""
    stated = {"planar_circle": [(-0.6069, 1.6333, -1.0265), (-2.5074, -2.6811, 8.3301)],
              "planar_line": [(-1.0907, 2.0705, -0.9798), (-2.0509, -2.0705, 7.2630)]}
    for name, qs in stated.items():
        tr = load_trajectory(name)
        np.testing.assert_allclose(tr.position(tr.duration)[2] - tr.position(0.0)[2], math.pi / 2, rtol=1e-12)
        res = simulate_arms([planar, planar], tr, law="exact", bases=[a.base for a in planar.arms],
                            q0s=qs, angle_offsets=[0.0, math.pi], ik_task="planar", duration=0.01)
        for a, q in zip(res.arms, qs):
            np.testing.assert_allclose(a.q_des[0], q, atol=2e-4)
    line = load_trajectory("planar_line")
    np.testing.assert_allclose(line.position([0.0, 5.0])[:, 1], [-0.5, 0.5], atol=1e-12)
    off = arm_trajectory(line, math.pi)
    assert off.position(0.0)[2] == pytest.approx(math.pi)


def test_optimal_sdc_starts_from_zero_input(planar):
    tr = load_trajectory("planar_circle")
    kw = dict(obj=RigidObject.planar_box(1.0, 0.5, 0.1), bases=[a.base for a in planar.arms],
              q0s=[a.initial_q for a in planar.arms], angle_offsets=[0.0, math.pi], ik_task="planar",
              duration=0.01)
    gen = simulate_arms([planar] * 2, tr, law="exact", **kw)
    opt = simulate_arms([planar] * 2, tr, law="exact-optimal", **kw)
    assert np.linalg.norm(opt.arms[0].u[0]) == 0.0 and np.linalg.norm(gen.arms[0].u[0]) > 10
    # on the whole circle the left arm's q3 crosses zero (all of u_add into q2's column); the
    # right arm's joints never come near zero (the diagonal form of eqs 44-46)
    ts = tr.times(200)
    left = plan_arm(planar, tr, ts, planar.arms[0].base, planar.arms[0].initial_q, "planar")
    right = plan_arm(planar, tr, ts, planar.arms[1].base, planar.arms[1].initial_q, "planar", math.pi)
    assert optimal_column(left.q) == 1 and optimal_column(right.q) is None
