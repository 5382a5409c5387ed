"""The numeric robot model (fk, jacobian, M, Cbar, g) against independent references:
a numpy forward kinematics and recursive Newton-Euler written from the description's data
(refmodel.py), finite differences, the potential energy, and energy conservation."""
from dataclasses import replace

import numpy as np
import pytest

import refmodel as ref
from scout_model.integrate import rk4_step


def frictionless(robot):
    """The same model with every friction coefficient zero (friction is not part of the
    symbolic model, so the compiled functions are shared)."""
    from scout_model.model import Robot
    from scout_model.robot import Friction
    joints = tuple(replace(j, friction=Friction(0.0, 0.0, 0.0, j.friction.stribeck_velocity))
                   for j in robot.spec.joints)
    r = Robot(replace(robot.spec, joints=joints), robot.payload)
    assert np.all(r.friction(np.array([0.7, -1.3, 2.0, 0.1, -0.2, 0.3, 0.4])[:r.n]) == 0)
    return r


RIGID = ["scout3", "planar3", "scout3_flex"]     # cheap to load; arm7 only where noted
PAYLOADS = [0.0, 0.4]


def states(robot, k, seed, vmax=2.0):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield ref.random_q(robot.spec, rng), rng.uniform(-vmax, vmax, robot.n)


# --- 1. M symmetric positive definite ------------------------------------------------------

@pytest.mark.parametrize("name", RIGID + ["arm7"])
@pytest.mark.parametrize("payload", PAYLOADS)
def test_mass_matrix_symmetric_positive_definite(robots, name, payload):
    robot = robots(name).with_payload(payload)
    for q, _ in states(robot, 20, seed=1):
        M = robot.M(q)
        assert M.shape == (robot.n, robot.n)
        assert np.max(np.abs(M - M.T)) <= 1e-13 * np.max(np.abs(M))
        eig = np.linalg.eigvalsh((M + M.T) / 2)
        assert eig.min() > 1e-9 * eig.max(), f"{name} q={q}: eigenvalues {eig}"


@pytest.mark.parametrize("name", ["scout3", "planar3"])
def test_payload_adds_point_mass_inertia(robots, name):
    """M(m_p) - M(0) = m_p Jv^T Jv, Jv by finite differences of the reference fk."""
    robot = robots(name)
    h = 1e-6
    for q, _ in states(robot, 5, seed=2):
        Jv = np.column_stack([(ref.fk(robot.spec, q + h * e)[:3, 3] - ref.fk(robot.spec, q - h * e)[:3, 3])
                              / (2 * h) for e in np.eye(robot.n)])
        dM = robot.with_payload(0.7).M(q) - robot.M(q)
        np.testing.assert_allclose(dM, 0.7 * Jv.T @ Jv, atol=1e-8 * np.max(np.abs(dM)))


# --- 2. Mdot - 2 Cbar skew-symmetric -------------------------------------------------------

@pytest.mark.parametrize("name", RIGID)
@pytest.mark.parametrize("payload", PAYLOADS)
def test_mdot_minus_2c_skew_symmetric(robots, name, payload):
    robot = robots(name).with_payload(payload)
    h = 1e-6
    for q, qd in states(robot, 20, seed=3):
        Mdot = (robot.M(q + h * qd) - robot.M(q - h * qd)) / (2 * h)
        C = robot.C(q, qd)
        N = Mdot - 2 * C
        scale = max(np.max(np.abs(Mdot)), np.max(np.abs(C)))
        assert np.max(np.abs(N + N.T)) <= 1e-7 * scale, f"{name} q={q} qd={qd}: N + N^T = {N + N.T}"
        # c = Cbar qd, and Cbar is linear in qd
        np.testing.assert_allclose(robot.c(q, qd), C @ qd, rtol=0, atol=1e-14 * scale * np.abs(qd).max())
        np.testing.assert_allclose(robot.C(q, -2.5 * qd), -2.5 * C, rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize("name", RIGID + ["arm7"])
def test_cbar_is_the_christoffel_matrix(robots, name):
    """Cbar equals the Christoffel matrix built from finite differences of the RNE mass matrix
    (skew-symmetry alone leaves Cbar's qd-dependence partly free)."""
    robot = robots(name).with_payload(0.3)
    for q, qd in states(robot, 2 if name == "arm7" else 5, seed=4):
        Cref = ref.christoffel(robot.spec, q, qd, 0.3)
        C = robot.C(q, qd)
        assert np.max(np.abs(C - Cref)) <= 1e-7 * np.max(np.abs(Cref)), f"{name}: {C} vs {Cref}"


# --- 3. g is the gradient of the potential energy ------------------------------------------

@pytest.mark.parametrize("name", RIGID + ["arm7"])
@pytest.mark.parametrize("payload", PAYLOADS)
def test_gravity_is_gradient_of_potential(robots, name, payload):
    robot = robots(name).with_payload(payload)
    h = 1e-6
    for q, _ in states(robot, 3 if name == "arm7" else 10, seed=5):
        grad = np.array([(ref.potential(robot.spec, q + h * e, payload)
                          - ref.potential(robot.spec, q - h * e, payload)) / (2 * h)
                         for e in np.eye(robot.n)])
        g = robot.g(q)
        assert np.max(np.abs(g - grad)) <= 1e-7 * max(np.max(np.abs(grad)), 1e-3), \
            f"{name} q={q}: g={g} dV/dq={grad}"


def test_gravity_scout3_known_pose(scout3):
    """Arm stretched horizontally (q2 = 0, q3 = 0): the shoulder holds every link's moment,
    m2 g a2/2 + m3 g (a2 + a3/2) (+ m_p g (a2 + a3)), by hand."""
    r = scout3.with_payload(0.2)
    m2, m3, a2, a3, g0 = 0.1, 0.231, 0.1, 0.21, 9.81
    g = r.g([0.3, 0.0, 0.0])
    # link frame: z_1 = -y_0 rotated by q1, the weight pulls the arm down (toward -Z) -> tau2
    tau2 = g0 * (m2 * a2 / 2 + m3 * (a2 + a3 / 2) + 0.2 * (a2 + a3))
    tau3 = g0 * (m3 * a3 / 2 + 0.2 * a3)
    np.testing.assert_allclose(np.abs(g), [0.0, tau2, tau3], atol=1e-12)
    # sign: positive q2 lowers the arm (Z = d1 - a2 sin q2 - ...), so V decreases: g2 < 0
    assert g[1] < 0 and g[2] < 0


# --- 4. recursive Newton-Euler -------------------------------------------------------------

def close(a, b, tol=1e-9):
    """|a - b| <= tol * max(scale of b, a floor for tiny references)."""
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.abs(a - b)) <= tol * max(np.max(np.abs(b)), 1e-6)


@pytest.mark.parametrize("name", ["scout3", "planar3", "arm7"])
@pytest.mark.parametrize("payload", PAYLOADS)
def test_newton_euler_matches_model(robots, name, payload):
    robot = robots(name).with_payload(payload)
    spec = robot.spec
    rng = np.random.default_rng(6)
    for q, qd in states(robot, 3 if name == "arm7" else 10, seed=7):
        M_ref = ref.mass_matrix(spec, q, payload)
        c_ref = ref.coriolis(spec, q, qd, payload)
        g_ref = ref.gravity_torque(spec, q, payload)
        M, c, g = robot.M(q), robot.c(q, qd), robot.g(q)
        assert close(M, M_ref), f"{name} M: {M} vs RNE {M_ref}"
        assert close(c, c_ref), f"{name} c: {c} vs RNE {c_ref}"
        assert close(g, g_ref), f"{name} g: {g} vs RNE {g_ref}"
        # the whole equation of motion at once
        qdd = rng.uniform(-3, 3, robot.n)
        tau = ref.rne(spec, q, qd, qdd, payload)
        assert close(M @ qdd + c + g, tau)
        # forward dynamics inverts the reference (friction added on top)
        u = tau + robot.friction(qd)
        np.testing.assert_allclose(robot.forward_dynamics(q, qd, u), qdd, rtol=1e-8, atol=1e-8)


def test_newton_euler_prismatic_joint_arm7(arm7):
    """Sanity of the reference itself on the prismatic joint: with only d3 moving along z_2,
    the joint force at rest is the weight of links 3..7 + payload projected on z_2."""
    spec = arm7.spec
    q = np.array([0.3, 0.7, 0.25, 0.4, -0.9, 0.5, 1.1])
    Ts = ref.frames(spec, q)
    z2 = Ts[2][:3, 2]
    w = sum(l.mass for l in spec.links[2:]) + 5.0
    g_ref = ref.gravity_torque(spec, q, 5.0)
    np.testing.assert_allclose(g_ref[2], -w * z2 @ np.asarray(spec.gravity), rtol=1e-12)
    np.testing.assert_allclose(arm7.with_payload(5.0).g(q)[2], g_ref[2], rtol=1e-9)
    # M_33 of a prismatic joint is the total mass it pushes
    np.testing.assert_allclose(arm7.with_payload(5.0).M(q)[2, 2], w, rtol=1e-9)


# --- 5. energy conservation ----------------------------------------------------------------

@pytest.mark.parametrize("name,payload", [("scout3", 0.0), ("scout3", 0.3), ("planar3", 0.0)])
def test_energy_conserved_frictionless(robots, name, payload):
    robot = frictionless(robots(name).with_payload(payload))
    spec, n = robot.spec, robot.n
    rng = np.random.default_rng(8)
    q0 = ref.random_q(spec, rng)
    qd0 = rng.uniform(-1.0, 1.0, n)
    x = np.concatenate([q0, qd0])
    zero = np.zeros(n)

    def f(t, x):
        return np.concatenate([x[n:], robot.forward_dynamics(x[:n], x[n:], zero)])

    def energy(x):
        q, qd = x[:n], x[n:]
        kin = 0.5 * qd @ ref.mass_matrix(spec, q, payload) @ qd
        return kin, kin + ref.potential(spec, q, payload)

    dt, T = (1e-3 if name == "planar3" else 5e-4), 2.0      # RK4 drift ~ dt^4
    E0 = energy(x)[1]
    worst, kmax, moved = 0.0, 0.0, 0.0
    for k in range(int(round(T / dt))):
        x = rk4_step(f, k * dt, x, dt)
        if k % 20 == 19:
            kin, E = energy(x)
            worst, kmax = max(worst, abs(E - E0)), max(kmax, kin)
            moved = max(moved, np.max(np.abs(x[:n] - q0)))
    assert moved > 0.3, "the arm should swing under gravity"          # a real test of dynamics
    # relative to the largest kinetic energy of the run (V's zero is arbitrary)
    assert worst / kmax <= 1e-6, f"{name}: energy drift {worst:.3e} J, max kinetic {kmax:.3e} J"


def test_energy_drift_detects_wrong_coriolis(scout3):
    """Control for the test above: the same integration with c dropped must drift."""
    robot = frictionless(scout3)
    spec, n = robot.spec, robot.n
    rng = np.random.default_rng(8)
    x = np.concatenate([ref.random_q(spec, rng), rng.uniform(-1.0, 1.0, n)])

    def f(t, x):
        q, qd = x[:n], x[n:]
        return np.concatenate([qd, np.linalg.solve(robot.M(q), -robot.g(q))])

    def energy(x):
        q, qd = x[:n], x[n:]
        return 0.5 * qd @ robot.M(q) @ qd + ref.potential(spec, q)

    E0 = energy(x)
    drift = 0.0
    for k in range(400):
        x = rk4_step(f, k * 5e-4, x, 5e-4)
        drift = max(drift, abs(energy(x) - E0))
    assert drift > 1e-4 * abs(0.5 * x[n:] @ robot.M(x[:n]) @ x[n:]) + 1e-9


# --- 6. kinematics -------------------------------------------------------------------------

@pytest.mark.parametrize("name", RIGID + ["arm7"])
def test_fk_matches_reference_dh(robots, name):
    robot = robots(name)
    for q, _ in states(robot, 10, seed=9):
        np.testing.assert_allclose(robot.fk(q), ref.fk(robot.spec, q), rtol=0, atol=1e-12)


def test_fk_scout3_study_formula(scout3):
    """scout.md: X = c1 (a3 c23 + a2 c2), Y = s1 (...), Z = d1 - a3 s23 - a2 s2."""
    d1, a2, a3 = 0.06, 0.1, 0.21
    for q, _ in states(scout3, 10, seed=10):
        q1, q2, q3 = q
        r = a3 * np.cos(q2 + q3) + a2 * np.cos(q2)
        p = [np.cos(q1) * r, np.sin(q1) * r, d1 - a3 * np.sin(q2 + q3) - a2 * np.sin(q2)]
        np.testing.assert_allclose(scout3.fk(q)[:3, 3], p, rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", RIGID + ["arm7"])
def test_jacobian_matches_finite_differences(robots, name):
    robot = robots(name)
    h = 1e-6
    for q, _ in states(robot, 10, seed=11):
        T = robot.fk(q)
        J_fd = np.zeros((6, robot.n))
        for j, e in enumerate(np.eye(robot.n)):
            Tp, Tm = robot.fk(q + h * e), robot.fk(q - h * e)
            J_fd[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            J_fd[3:, j] = ref.vee((Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T[:3, :3].T)
        J = robot.jacobian(q)
        assert J.shape == (6, robot.n)
        np.testing.assert_allclose(J, J_fd, rtol=0, atol=1e-8)


# --- friction, actuator bounds, external wrench ---------------------------------------------

def test_friction_and_bounds_scout_table_vi(scout3):
    """scout.md: b = bv qd + sgn(qd) [bd + (bs - bd) exp(-|qd|/eps)], bv = 0.02, bd = 0.01,
    bs = 0.005, eps = 0.02; u_max/min = +-stall - (stall / w_nl) qd."""
    for qd in ([0.0, 0.0, 0.0], [0.01, -0.01, 0.5], [-2.0, 1.0, 1e-4]):
        qd = np.array(qd)
        b = 0.02 * qd + np.sign(qd) * (0.01 + (0.005 - 0.01) * np.exp(-np.abs(qd) / 0.02))
        np.testing.assert_allclose(scout3.friction(qd), b, rtol=1e-15, atol=1e-18)
        stall, wnl = np.array([0.55, 0.96, 0.96]), np.array([5.85, 3.0, 3.0])
        lo, hi = scout3.torque_bounds(qd)
        np.testing.assert_allclose(hi, stall - stall / wnl * qd, rtol=1e-15)
        np.testing.assert_allclose(lo, -stall - stall / wnl * qd, rtol=1e-15)


@pytest.mark.parametrize("name", ["scout3", "planar3"])
def test_forward_dynamics_with_end_effector_wrench(robots, name):
    """M qdd + c + g + b = u + J^T f_e, with J by finite differences of the reference fk
    (linear rows: force, angular rows: moment, both in the base frame)."""
    robot = robots(name).with_payload(0.1)
    spec, n = robot.spec, robot.n
    h = 1e-6
    rng = np.random.default_rng(12)
    for q, qd in states(robot, 5, seed=13):
        T = ref.fk(spec, q)
        J = np.zeros((6, n))
        for j, e in enumerate(np.eye(n)):
            Tp, Tm = ref.fk(spec, q + h * e), ref.fk(spec, q - h * e)
            J[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            J[3:, j] = ref.vee((Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T[:3, :3].T)
        u, f_e = rng.uniform(-1, 1, n), rng.uniform(-2, 2, 6)
        rhs = u + J.T @ f_e - ref.coriolis(spec, q, qd, 0.1) - ref.gravity_torque(spec, q, 0.1) \
            - robot.friction(qd)
        qdd_ref = np.linalg.solve(ref.mass_matrix(spec, q, 0.1), rhs)
        np.testing.assert_allclose(robot.forward_dynamics(q, qd, u, f_e), qdd_ref,
                                   rtol=1e-6, atol=1e-6 * np.abs(qdd_ref).max())
