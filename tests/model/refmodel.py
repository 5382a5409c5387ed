"""Independent numpy reference models for the code-generator tests.

Nothing here calls scout_codegen's kinematics, dynamics or laws: everything is computed
from the description's data (spec.dh, spec.links, spec.joints, spec.gravity, payload mass)
with textbook algorithms, so a test that compares the two compares two derivations.

Conventions (scout.md): standard D-H, T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), with
theta_i = q_i + offset (revolute) or offset (prismatic), d_i = d + q_i (prismatic). Link i is
rigidly attached to frame i; its COM and inertia (about the COM) are given in frame i. The
payload is a point mass at frame n's origin.
"""
from __future__ import annotations

import numpy as np


# --- kinematics ---------------------------------------------------------------------------

def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    Rz = np.array([[ct, -st, 0, 0], [st, ct, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    Tz = np.eye(4)
    Tz[2, 3] = d
    Tx = np.eye(4)
    Tx[0, 3] = a
    Rx = np.array([[1.0, 0, 0, 0], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1]])
    return Rz @ Tz @ Tx @ Rx


def frames(spec, q) -> list[np.ndarray]:
    """[T_0^0 = I, T_0^1, ..., T_0^n]."""
    Ts = [np.eye(4)]
    for row, joint, qi in zip(spec.dh, spec.joints, q):
        if joint.type == "revolute":
            theta, d = qi + row.theta_offset, row.d
        elif joint.type == "prismatic":
            theta, d = row.theta_offset, row.d + qi
        else:
            raise ValueError(joint.type)
        Ts.append(Ts[-1] @ dh_matrix(theta, d, row.a, row.alpha))
    return Ts


def fk(spec, q) -> np.ndarray:
    return frames(spec, q)[-1]


def vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


def potential(spec, q, payload: float = 0.0) -> float:
    """V(q) = -sum m_i g . p_ci - m_p g . p_e (g = the gravity vector, e.g. (0, 0, -9.81))."""
    g = np.asarray(spec.gravity, float)
    Ts = frames(spec, q)
    V = 0.0
    for i, link in enumerate(spec.links):
        T = Ts[i + 1]
        pc = T[:3, 3] + T[:3, :3] @ np.asarray(link.com, float)
        V -= link.mass * g @ pc
    V -= payload * g @ Ts[-1][:3, 3]
    return float(V)


# --- recursive Newton-Euler (base-frame vectors) ------------------------------------------

def rne(spec, q, qd, qdd, payload: float = 0.0, gravity: bool = True) -> np.ndarray:
    """Joint torques/forces tau = M qdd + c + g (no friction), by recursive Newton-Euler.

    Forward pass: angular velocity/acceleration of each link and linear acceleration of each
    frame origin (revolute: rotation about z_(i-1); prismatic: translation along z_(i-1), with
    the Coriolis term 2 w x z qd). Backward pass: force f_i and moment n_i (about o_(i-1))
    that link i-1 exerts on link i; tau_i = z_(i-1) . n_i (revolute) or z_(i-1) . f_i.
    """
    n = spec.n
    q, qd, qdd = (np.asarray(v, float) for v in (q, qd, qdd))
    Ts = frames(spec, q)
    gv = np.asarray(spec.gravity, float) if gravity else np.zeros(3)
    w = np.zeros(3)
    wd = np.zeros(3)
    a = np.zeros(3)                      # acceleration of frame 0's origin (fixed base)
    F, N, pc, z, o_prev, o = [], [], [], [], [], []
    for i in range(n):
        zi = Ts[i][:3, 2]
        op, oi, R = Ts[i][:3, 3], Ts[i + 1][:3, 3], Ts[i + 1][:3, :3]
        r = oi - op
        if spec.joints[i].type == "revolute":
            wd = wd + zi * qdd[i] + np.cross(w, zi * qd[i])
            w = w + zi * qd[i]
            a = a + np.cross(wd, r) + np.cross(w, np.cross(w, r))
        else:
            a = (a + np.cross(wd, r) + np.cross(w, np.cross(w, r))
                 + 2 * np.cross(w, zi * qd[i]) + zi * qdd[i])
        link = spec.links[i]
        rc = R @ np.asarray(link.com, float)
        ac = a + np.cross(wd, rc) + np.cross(w, np.cross(w, rc))
        Iw = R @ np.asarray(link.inertia_matrix(), float) @ R.T
        F.append(link.mass * (ac - gv))
        N.append(Iw @ wd + np.cross(w, Iw @ w))
        pc.append(oi + rc)
        z.append(zi)
        o_prev.append(op)
        o.append(oi)
    # the payload: a point mass at frame n's origin, carried by link n
    f_next = payload * (a - gv)
    n_next = np.zeros(3)                 # its moment about o_n
    tau = np.zeros(n)
    for i in reversed(range(n)):
        f_i = F[i] + f_next
        n_i = (N[i] + np.cross(pc[i] - o_prev[i], F[i]) + n_next
               + np.cross(o[i] - o_prev[i], f_next))
        tau[i] = z[i] @ (n_i if spec.joints[i].type == "revolute" else f_i)
        f_next, n_next = f_i, n_i
    return tau


def mass_matrix(spec, q, payload: float = 0.0) -> np.ndarray:
    n = spec.n
    zero = np.zeros(n)
    return np.column_stack([rne(spec, q, zero, e, payload, gravity=False) for e in np.eye(n)])


def coriolis(spec, q, qd, payload: float = 0.0) -> np.ndarray:
    return rne(spec, q, qd, np.zeros(spec.n), payload, gravity=False)


def gravity_torque(spec, q, payload: float = 0.0) -> np.ndarray:
    z = np.zeros(spec.n)
    return rne(spec, q, z, z, payload, gravity=True)


def christoffel(spec, q, qd, payload: float = 0.0, h: float = 1e-5) -> np.ndarray:
    """Cbar_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i, dM by central
    differences of the RNE mass matrix (a second, independent route to Cbar)."""
    n = spec.n
    q = np.asarray(q, float)
    dM = np.array([(mass_matrix(spec, q + h * e, payload) - mass_matrix(spec, q - h * e, payload))
                   / (2 * h) for e in np.eye(n)])          # dM[i] = dM/dq_i
    C = np.zeros((n, n))
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(0.5 * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qd[i] for i in range(n))
    return C


# --- Riccati, independently of scipy's solver ---------------------------------------------

def care_hamiltonian(A, B, Q, R) -> np.ndarray:
    """Stabilising solution of A^T K + K A - K B R^-1 B^T K + Q = 0 from the stable invariant
    subspace of the Hamiltonian matrix (eigenvectors, numpy only)."""
    A, B, Q, R = (np.asarray(m, float) for m in (A, B, Q, R))
    n = A.shape[0]
    S = B @ np.linalg.solve(R, B.T)
    H = np.block([[A, -S], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = np.argsort(w.real)[:n]
    if not np.all(w.real[stable] < 0):
        raise ValueError("Hamiltonian has eigenvalues on the imaginary axis")
    U1, U2 = V[:n, stable], V[n:, stable]
    K = np.real(np.linalg.solve(U1.T, U2.T).T)         # U2 U1^-1
    return (K + K.T) / 2


def are_residual(A, B, Q, R, K) -> float:
    """Relative residual of the ARE: |res| / (|A^T K| + |K S K| + |Q|) (Frobenius)."""
    S = B @ np.linalg.solve(R, B.T)
    res = A.T @ K + K @ A - K @ S @ K + Q
    scale = 2 * np.linalg.norm(A.T @ K) + np.linalg.norm(K @ S @ K) + np.linalg.norm(Q)
    return float(np.linalg.norm(res) / scale)


# --- sampling ------------------------------------------------------------------------------

def random_q(spec, rng, margin: float = 0.05) -> np.ndarray:
    """A configuration inside the joint limits (revolute ranges capped at one turn)."""
    q = []
    for j in spec.joints:
        lo, hi = j.limits
        if j.type == "revolute":
            lo, hi = max(lo, -np.pi), min(hi, np.pi)
        span = hi - lo
        q.append(rng.uniform(lo + margin * span, hi - margin * span))
    return np.array(q)


def rel_err(a, b) -> float:
    """max |a - b| / max |b| (b is the reference)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))
