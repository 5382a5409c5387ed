"""Flexible-joint Scout (scout3_flex): the SDC pair of control.md section 2 (study eqs 34-37),
block by block against a construction from the reference RNE mass matrix, the Christoffel
matrix, k and J."""
import numpy as np

import refmodel as ref
from scout_model.riccati import exact_sdre_gain
from scout_model.sdc import sdc


def test_flexible_description(scout3_flex, scout3):
    fl = scout3_flex.spec.flexible
    assert fl is not None and scout3.spec.flexible is None
    np.testing.assert_array_equal(fl.rotor_inertia, [0.05] * 3)     # scout.md: J = 0.05 kg m^2
    np.testing.assert_array_equal(fl.stiffness, [100.0] * 3)        # k = 100 N m/rad
    # the links are Scout's: same rigid-body model
    q = np.array([-0.7, -2.3, 2.0])
    np.testing.assert_allclose(scout3_flex.M(q), ref.mass_matrix(scout3.spec, q), rtol=0, atol=1e-15)


def test_flexible_sdc_structure(scout3_flex):
    robot = scout3_flex
    n = robot.n
    fl = robot.spec.flexible
    k = np.diag(fl.stiffness)
    J = np.array(fl.rotor_inertia)
    kJ = np.diag(np.array(fl.stiffness) / J)
    bv = np.diag([j.friction.viscous for j in robot.spec.joints])
    Z = np.zeros((n, n))
    rng = np.random.default_rng(40)
    for _ in range(5):
        q = ref.random_q(robot.spec, rng)
        th = q + rng.uniform(-0.1, 0.1, n)
        qd, thd = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
        x = np.concatenate([q, th, qd, thd])
        A, B, _ = sdc(robot, x)
        assert A.shape == (4 * n, 4 * n) and B.shape == (4 * n, n)
        Minv = np.linalg.inv(ref.mass_matrix(robot.spec, q))
        C = ref.christoffel(robot.spec, q, qd)
        Wf1 = np.block([[-Minv @ k, Minv @ k], [kJ, -kJ]])
        Wf2 = np.block([[-Minv @ (C + bv), Z], [Z, Z]])
        A_ref = np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)], [Wf1, Wf2]])
        B_ref = np.vstack([np.zeros((3 * n, n)), np.diag(1.0 / J)])
        # exact blocks
        np.testing.assert_array_equal(A[:2 * n, :2 * n], 0.0)
        np.testing.assert_array_equal(A[:2 * n, 2 * n:], np.eye(2 * n))
        np.testing.assert_array_equal(A[3 * n:, 2 * n:], 0.0)           # motor rows: no damping
        np.testing.assert_array_equal(A[2 * n:3 * n, 3 * n:], 0.0)      # link accel. vs motor vel.
        np.testing.assert_array_equal(B, B_ref)
        # model blocks
        assert ref.rel_err(A[2 * n:, :2 * n], Wf1) < 1e-10, "W_f1 (springs)"
        assert ref.rel_err(A[2 * n:3 * n, 2 * n:3 * n], Wf2[:n, :n]) < 1e-7, "W_f2 (Cbar + bv)"
        assert ref.rel_err(A, A_ref) < 1e-7
        # A x reproduces the flexible dynamics (no gravity, no input):
        # M qdd + c + bv qd + k (q - th) = 0,  J thdd + k (th - q) = 0
        xdot = A @ x
        c = ref.coriolis(robot.spec, q, qd)
        qdd = np.linalg.solve(ref.mass_matrix(robot.spec, q), -c - bv @ qd - k @ (q - th))
        np.testing.assert_allclose(xdot[:2 * n], np.concatenate([qd, thd]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(xdot[2 * n:3 * n], qdd, rtol=1e-9, atol=1e-9 * np.abs(qdd).max())
        np.testing.assert_allclose(xdot[3 * n:], -(k @ (th - q)) / J, rtol=1e-12, atol=1e-12)


def test_flexible_sdre_solvable(scout3_flex):
    """With the description's weights the flexible SDC pair gives a stabilising gain."""
    robot = scout3_flex
    Q, R = np.diag(robot.spec.control.Q_diag), np.diag(robot.spec.control.R_diag)
    q = np.array([-0.7, -2.3, 2.0])
    x = np.concatenate([q, q, [0.3, -0.2, 0.1], [0.0, 0.0, 0.0]])
    A, B, _ = sdc(robot, x)
    G = exact_sdre_gain(A, B, Q, R)
    assert G.shape == (3, 12)
    assert np.linalg.eigvals(A - B @ G).real.max() < 0
    K = ref.care_hamiltonian(A, B, Q, R)
    assert ref.rel_err(G, np.linalg.solve(R, B.T @ K)) < 1e-6
