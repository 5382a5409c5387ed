"""SDC forms, the exact SDRE, the closed-form law and the PSA recursion against independent
constructions: A, B built here from the reference RNE mass matrix and Christoffel matrix,
the ARE residual computed here, a Hamiltonian-eigenvector Riccati solver (refmodel), and
Taylor coefficients of K(e) = care(A0 + e dA, B0 + e dB) by finite differences in e."""
import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import refmodel as ref
from scout_model.laws import make_law, psa_law
from scout_model.psa import PSA
from scout_model.riccati import exact_sdre_gain, riccati
from scout_model.sdc import sdc


def weights(robot):
    return np.diag(robot.spec.control.Q_diag), np.diag(robot.spec.control.R_diag)


def bv(robot):
    return np.array([j.friction.viscous for j in robot.spec.joints])


def coulomb(robot, qd):
    """scout.md: sgn(qd) [bd + (bs - bd) exp(-|qd| / eps)] per joint, from the spec."""
    f = [j.friction for j in robot.spec.joints]
    bd = np.array([x.coulomb for x in f])
    bs = np.array([x.static for x in f])
    eps = np.array([x.stribeck_velocity for x in f])
    return np.sign(qd) * (bd + (bs - bd) * np.exp(-np.abs(qd) / eps))


def own_rigid_sdc(robot, x, with_cbar=True):
    """control.md eqs 22-23 built from the reference model (RNE M, Christoffel Cbar)."""
    n, spec = robot.n, robot.spec
    q, qd = x[:n], x[n:]
    Minv = np.linalg.inv(ref.mass_matrix(spec, q, robot.payload))
    C = ref.christoffel(spec, q, qd, robot.payload) if with_cbar else np.zeros((n, n))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, n:] = -Minv @ (C + np.diag(bv(robot)))
    B = np.vstack([np.zeros((n, n)), Minv])
    return A, B


def scout_states(k, seed, spread_q=0.4, spread_v=1.0):
    """States around line_traj's workspace (left arm)."""
    rng = np.random.default_rng(seed)
    q = np.array([-0.8, -2.4, 1.9]) + rng.uniform(-spread_q, spread_q, (k, 3))
    return np.hstack([q, rng.uniform(-spread_v, spread_v, (k, 3))])


# --- SDC (rigid) ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["scout3", "planar3"])
def test_rigid_sdc_matches_own_construction(robots, name):
    robot = robots(name).with_payload(0.2)
    rng = np.random.default_rng(20)
    for _ in range(5):
        x = np.concatenate([ref.random_q(robot.spec, rng), rng.uniform(-1.5, 1.5, robot.n)])
        A, B, ua = sdc(robot, x)
        A_ref, B_ref = own_rigid_sdc(robot, x)
        assert A.shape == (2 * robot.n, 2 * robot.n) and B.shape == (2 * robot.n, robot.n)
        assert ref.rel_err(A, A_ref) < 1e-7, (A, A_ref)
        assert ref.rel_err(B, B_ref) < 1e-10
        # A x reproduces the factored dynamics: qdd = -M^-1 (c + bv qd) with c from RNE
        q, qd = x[:robot.n], x[robot.n:]
        M = ref.mass_matrix(robot.spec, q, 0.2)
        qdd = -np.linalg.solve(M, ref.coriolis(robot.spec, q, qd, 0.2) + bv(robot) * qd)
        np.testing.assert_allclose((A @ x)[robot.n:], qdd, rtol=1e-9, atol=1e-9 * np.abs(qdd).max())
        # u_add = g + Coulomb friction (at the velocity given), eqs 24-25
        np.testing.assert_allclose(ua, ref.gravity_torque(robot.spec, q, 0.2) + coulomb(robot, qd),
                                   rtol=1e-10, atol=1e-12)


# --- Riccati -------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["scout3", "planar3", "scout3_flex"])
def test_riccati_solution_satisfies_are(robots, name):
    robot = robots(name)
    Q, R = weights(robot)
    nx = Q.shape[0]
    rng = np.random.default_rng(21)
    for _ in range(5):
        q = ref.random_q(robot.spec, rng)
        if nx == 4 * robot.n:           # flexible: [q_link; q_motor; velocities]
            q = np.concatenate([q, q + rng.uniform(-0.05, 0.05, robot.n)])
        x = np.concatenate([q, rng.uniform(-1, 1, nx - len(q))])
        A, B, _ = sdc(robot, x)
        K = riccati(A, B, Q, R)
        assert ref.are_residual(A, B, Q, R, K) < 1e-10
        assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())
        assert np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()     # positive semidefinite
        G = exact_sdre_gain(A, B, Q, R)
        np.testing.assert_allclose(G, np.linalg.solve(R, B.T @ K), rtol=1e-12,
                                   atol=1e-12 * np.abs(G).max())
        # stabilising, and the same as the Hamiltonian-eigenvector solution
        assert np.linalg.eigvals(A - B @ G).real.max() < 0
        K_h = ref.care_hamiltonian(A, B, Q, R)
        assert ref.rel_err(K, K_h) < 1e-7, f"scipy vs Hamiltonian: {ref.rel_err(K, K_h):.2e}"


def test_exact_law_is_sdre_of_own_sdc(scout3):
    """make_law('exact'): u = -G(x) (x - x_des) + g(q) + b_Coulomb(qd_des), with G the SDRE
    gain of the SDC pair built here (RNE M, Christoffel Cbar), solved here."""
    law = make_law(scout3, "exact")
    Q, R = weights(scout3)
    X = scout_states(6, seed=22)
    rng = np.random.default_rng(23)
    for x in X:
        x_des = x + np.concatenate([rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.5, 0.5, 3)])
        A, B = own_rigid_sdc(scout3, x)
        K = solve_continuous_are(A, B, Q, R)
        G = np.linalg.solve(R, B.T @ K)
        assert ref.rel_err(law.gain(x), G) < 1e-6
        u_ref = -G @ (x - x_des) + ref.gravity_torque(scout3.spec, x[:3]) + coulomb(scout3, x_des[3:])
        assert ref.rel_err(law.control(x, x_des), u_ref) < 1e-6


def test_closed_form_equals_exact_sdre_without_cbar(scout3):
    """The closed form G(q) = [sqrt(q/r) I, sqrtm(bv^2 I + 2 sqrt(q/r) M) - bv I] is the exact
    SDRE gain of A = [0, I; 0, -M^-1 diag(bv)], B = [0; M^-1] (Cbar removed), built here."""
    law = make_law(scout3, "closed")
    Q, R = weights(scout3)
    for x in scout_states(10, seed=24, spread_q=0.8, spread_v=2.0):
        A, B = own_rigid_sdc(scout3, x, with_cbar=False)
        G_ref = np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))
        G = law.gain(x)
        assert ref.rel_err(G, G_ref) < 1e-8, f"closed form vs SDRE(no Cbar): {ref.rel_err(G, G_ref):.2e}"
        # independent of the velocity (no Cbar), position block sqrt(q/r) I
        np.testing.assert_array_equal(law.gain(np.concatenate([x[:3], -x[3:]])), G)
        np.testing.assert_allclose(G[:, :3], 100.0 * np.eye(3), atol=1e-9)


def test_closed_form_refuses_where_it_does_not_hold(planar3):
    """planar3 has unequal viscous friction per joint: the closed form must not be offered."""
    with pytest.raises(ValueError):
        make_law(planar3, "closed")


# --- PSA -----------------------------------------------------------------------------------

def random_rigid_deltas(A0, B0, n, rng, size=0.1):
    """dA, dB with the rigid SDC structure: only the velocity block of A and the M^-1 block of
    B (symmetric) vary; sized by the blocks' smallest singular values, so that e dA, e dB stay
    a perturbation for |e| <~ 1 (where the Taylor series of K(e) converges)."""
    sv = lambda X: np.linalg.svd(X, compute_uv=False)[-1]
    dA = np.zeros_like(A0)
    dA[n:, n:] = size * sv(A0[n:, n:]) * rng.standard_normal((n, n))
    S = rng.standard_normal((n, n))
    dB = np.zeros_like(B0)
    dB[n:] = size * sv(B0[n:]) * (S + S.T) / 2
    return dA, dB


@pytest.mark.parametrize("name", ["scout3", "planar3"])
def test_psa_terms_are_taylor_coefficients(robots, name):
    """K_k = (1/k!) d^k/de^k care(A0 + e dA, B0 + e dB) at e = 0 (finite differences in e)."""
    robot = robots(name)
    n = robot.n
    Q, R = weights(robot)
    rng = np.random.default_rng(25)
    x0 = np.concatenate([ref.random_q(robot.spec, rng), rng.uniform(-0.5, 0.5, n)])
    A0, B0, _ = sdc(robot, x0)
    dA, dB = random_rigid_deltas(A0, B0, n, rng)
    K = PSA(A0, B0, Q, R).terms(dA, dB, 3)
    assert len(K) == 4

    def care_e(e):
        return solve_continuous_are(A0 + e * dA, B0 + e * dB, Q, R)

    h = 0.02
    f = {k: care_e(k * h) for k in (-2, -1, 0, 1, 2)}
    d1 = (-f[2] + 8 * f[1] - 8 * f[-1] + f[-2]) / (12 * h)                         # O(h^4)
    d2 = (-f[2] + 16 * f[1] - 30 * f[0] + 16 * f[-1] - f[-2]) / (12 * h * h) / 2    # O(h^4)
    h3 = 0.01
    g = {k: care_e(k * h3) for k in (-2, -1, 1, 2)}
    d3 = (g[2] - 2 * g[1] + 2 * g[-1] - g[-2]) / (2 * h3 ** 3) / 6                  # O(h^2)
    assert ref.rel_err(K[0], f[0]) < 1e-10
    assert ref.rel_err(K[1], d1) < 1e-7, f"K1: {ref.rel_err(K[1], d1):.2e}"
    assert ref.rel_err(K[2], d2) < 1e-6, f"K2: {ref.rel_err(K[2], d2):.2e}"
    assert ref.rel_err(K[3], d3) < 2e-3, f"K3: {ref.rel_err(K[3], d3):.2e}"


def test_psa_gain_truncation_is_consistent(scout3):
    """G^(N)(e) - G_exact(e) = O(e^(N+1)) for the scaled deltas e dA, e dB: halving e divides
    the error by about 2^(N+1) (gain error of the exact B(x) paired with a truncated K, or a
    wrong recursion term, breaks this)."""
    n = 3
    Q, R = weights(scout3)
    rng = np.random.default_rng(26)
    A0, B0, _ = sdc(scout3, scout_states(1, seed=27)[0])
    dA, dB = random_rigid_deltas(A0, B0, n, rng, size=0.2)
    psa = PSA(A0, B0, Q, R)

    def err(order, e):
        Gx = np.linalg.solve(R, (B0 + e * dB).T @ solve_continuous_are(A0 + e * dA, B0 + e * dB, Q, R))
        return np.abs(psa.gain(e * dA, e * dB, order) - Gx).max() / np.abs(Gx).max()

    for order in range(0, 4):
        e1, e2 = err(order, 0.2), err(order, 0.1)
        ratio = e1 / e2
        assert 0.7 * 2 ** (order + 1) < ratio < 1.4 * 2 ** (order + 1), \
            f"order {order}: error {e1:.2e} -> {e2:.2e}, ratio {ratio:.2f}"


def test_psa_gain_at_expansion_point_is_exact(scout3):
    Q, R = weights(scout3)
    x0 = scout_states(1, seed=28)[0]
    A0, B0, _ = sdc(scout3, x0)
    G_ref = np.linalg.solve(R, B0.T @ ref.care_hamiltonian(A0, B0, Q, R))
    for order in range(0, 5):
        law = psa_law(scout3, order=order, expansion=x0)
        assert ref.rel_err(law.gain(x0), G_ref) < 1e-7, f"order {order}"
    # the default expansion ('middle' of line_traj) too
    law = make_law(scout3, "psa2")
    A0, B0, _ = sdc(scout3, law.x0)
    G_ref = np.linalg.solve(R, B0.T @ ref.care_hamiltonian(A0, B0, Q, R))
    assert ref.rel_err(law.gain(law.x0), G_ref) < 1e-7


def test_psa_control_error_decreases_with_order_near_expansion(scout3):
    x0 = scout_states(1, seed=29)[0]
    laws = [psa_law(scout3, order=k, expansion=x0) for k in range(3)]
    Q, R = weights(scout3)
    rng = np.random.default_rng(30)
    for _ in range(8):
        x = x0 + np.concatenate([rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.1, 0.1, 3)])
        x_des = x0
        A, B = own_rigid_sdc(scout3, x)
        G = np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))
        u_ex = -G @ (x - x_des) + ref.gravity_torque(scout3.spec, x[:3]) + coulomb(scout3, x_des[3:])
        errs = [np.linalg.norm(l.control(x, x_des) - u_ex) / np.linalg.norm(u_ex) for l in laws]
        assert errs[0] > errs[1] > errs[2], f"control errors by order {errs}"
        assert errs[2] < 0.2 * errs[0], f"control errors by order {errs}"


# --- uniform and "optimal" SDC forms ---------------------------------------------------------

def test_uniform_sdc_equals_independent(scout3):
    """Two arms as one system (eqs 26-31, x = [q_1; q_2; qd_1; qd_2]): A, B are the
    independent blocks interleaved, and its SDRE gain is the independent gains (the Riccati
    equation decouples), so the two structures give the same control."""
    from scout_model.sdc import sdc_uniform, stack_uniform_state
    X = scout_states(2, seed=31)
    x1, x2 = X[0], X[1] * np.array([-1, 1, 1, 1, 1, 1])        # right arm mirrored in q1
    A, B, ua = sdc_uniform([scout3, scout3], [x1, x2])
    assert A.shape == (12, 12) and B.shape == (12, 6)
    xs = stack_uniform_state([scout3, scout3], [x1, x2])
    np.testing.assert_array_equal(xs, np.concatenate([x1[:3], x2[:3], x1[3:], x2[3:]]))
    perm = [0, 1, 2, 6, 7, 8, 3, 4, 5, 9, 10, 11]                # uniform index -> (arm, local)
    A1, B1 = own_rigid_sdc(scout3, x1)
    A2, B2 = own_rigid_sdc(scout3, x2)
    from scipy.linalg import block_diag
    A_ind = block_diag(A1, A2)[np.ix_(perm, perm)]
    B_ind = block_diag(B1, B2)[perm]
    assert ref.rel_err(A, A_ind) < 1e-7 and ref.rel_err(B, B_ind) < 1e-10
    Q1, R1 = weights(scout3)
    Qu = block_diag(Q1, Q1)[np.ix_(perm, perm)]
    Ru = block_diag(R1, R1)
    Gu = exact_sdre_gain(A, B, Qu, Ru)
    G1 = np.linalg.solve(R1, B1.T @ solve_continuous_are(A1, B1, Q1, R1))
    G2 = np.linalg.solve(R1, B2.T @ solve_continuous_are(A2, B2, Q1, R1))
    G_ind = block_diag(G1, G2)[:, perm]
    assert ref.rel_err(Gu, G_ind) < 1e-6
    np.testing.assert_allclose(ua, np.concatenate([sdc(scout3, x1)[2], sdc(scout3, x2)[2]]))


def test_optimal_sdc_variant_reproduces_dynamics(scout3):
    """eqs 44-46: u_add moves into A's position block, Omega = diag(u_add_j / q_j), so that
    A_opt x = A x - [0; M^-1 u_add] and no input offset is left; singular at q_j = 0."""
    for x in scout_states(4, seed=32):
        A, B, ua = sdc(scout3, x)
        A_o, B_o, ua_o = sdc(scout3, x, optimal=True)
        np.testing.assert_array_equal(ua_o, 0.0)
        np.testing.assert_array_equal(B_o, B)
        q, qd = x[:3], x[3:]
        M = ref.mass_matrix(scout3.spec, q)
        u_add = ref.gravity_torque(scout3.spec, q) + coulomb(scout3, qd)
        qdd = -np.linalg.solve(M, ref.coriolis(scout3.spec, q, qd) + bv(scout3) * qd + u_add)
        np.testing.assert_allclose((A_o @ x)[3:], qdd, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())
    with pytest.raises(ValueError):
        sdc(scout3, np.array([0.0, -2.0, 1.5, 0.1, 0.1, 0.1]), optimal=True)
