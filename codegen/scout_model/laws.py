"""Control laws with one interface: gain(x) and control(x, x_des[, f_e]).

u = -G(x) (x - x_des) + u_add(x)   (eq. 53, in tracking form): the SDC matrices are evaluated at
the measured state x, the quadratic term acts on the tracking error, and u_add (gravity,
Coulomb compensation at the desired velocity, minus J^T f_e) is added.
Families: exact SDRE (a Riccati solve per call, the reference), PSA of order N around an
expansion point, and the closed form for Q = diag(q I, 0), R = r I, equal viscous friction
with Cbar neglected (control.md section 3):  G(q) = [sqrt(q/r) I, sqrtm(bv^2 I + 2 sqrt(q/r) M) - bv I].
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import sqrtm

from .psa import PSA
from .riccati import exact_sdre_gain
from .sdc import sdc, u_add


def weights(robot, Q=None, R=None):
    Q = np.diag(robot.spec.control.Q_diag) if Q is None else np.asarray(Q, float)
    R = np.diag(robot.spec.control.R_diag) if R is None else np.asarray(R, float)
    return Q, R


class Law:
    name = "law"

    def __init__(self, robot, Q=None, R=None):
        self.robot = robot
        self.Q, self.R = weights(robot, Q, R)
        self.n = robot.n
        self.nx = self.Q.shape[0]

    def gain(self, x) -> np.ndarray:
        raise NotImplementedError

    def control(self, x, x_des, f_e=None) -> np.ndarray:
        x = np.asarray(x, float)
        x_des = np.asarray(x_des, float)
        n = self.n
        qd_des = x_des[self.nx - n:] if self.robot.flexible is None else x_des[2 * n:3 * n]
        return -self.gain(x) @ (x - x_des) + u_add(self.robot, x, f_e, qd_coulomb=qd_des)


class ExactSDRE(Law):
    name = "exact"

    def gain(self, x):
        A, B, _ = sdc(self.robot, x)
        return exact_sdre_gain(A, B, self.Q, self.R)


class PSALaw(Law):
    def __init__(self, robot, Q=None, R=None, order: int = 1, expansion=None):
        super().__init__(robot, Q, R)
        if not 0 <= int(order) <= 8:
            raise ValueError(f"PSA order must be 0..8, got {order}")
        self.order = int(order)
        self.x0 = np.asarray(expansion, float)
        if self.x0.shape != (self.nx,):
            raise ValueError(f"expansion point must have {self.nx} entries, got {self.x0.shape}")
        self.A0, self.B0, _ = sdc(robot, self.x0)
        self.psa = PSA(self.A0, self.B0, self.Q, self.R)
        self.name = f"psa{self.order}"

    def deltas(self, x):
        A, B, _ = sdc(self.robot, x)
        return A - self.A0, B - self.B0

    def gain(self, x):
        dA, dB = self.deltas(x)
        return self.psa.gain(dA, dB, self.order)


class MultiPSALaw(Law):
    """One PSA law per region: the nearest of K expansion points, measured in the joint angles
    the SDC matrices depend on (for Scout q2, q3: M and Cbar do not depend on q1)."""

    def __init__(self, robot, Q=None, R=None, order: int = 1, points=()):
        super().__init__(robot, Q, R)
        self.laws = [PSALaw(robot, Q, R, order, p) for p in points]
        if not self.laws:
            raise ValueError("MultiPSALaw needs at least one expansion point")
        s = robot.symbolic
        used = (s.M.free_symbols | s.Cbar.free_symbols) & set(s.q)
        self.select = [i for i, qi in enumerate(s.q) if qi in used]
        self.P = np.array([law.x0[self.select] for law in self.laws])
        self.order = order
        self.name = f"psa{order}x{len(self.laws)}"

    def region(self, x) -> int:
        d = self.P - np.asarray(x, float)[self.select]
        return int(np.argmin((d * d).sum(axis=1)))

    def gain(self, x):
        return self.laws[self.region(x)].gain(x)


class GridPSALaw(Law):
    """PSA of order 1 at every node of a grid over the joint angles the SDC matrices depend on,
    with the SDC matrices expanded in powers of the state around the node (Wernli & Cook's
    series in x): dA = sum_m z_m dA/dz_m, z = (joint angles - node, velocities). At order 1
    the gain is then G0_node + sum_m z_m D_node,m with constant tables: no trig, no inverse,
    no Riccati or Lyapunov solve on line. D_m = R^-1 [B0^T K1_m + dB_m^T K0], K1_m from the
    Lyapunov equation of the node's closed loop (psa.py).
    The node is the nearest one; coordinates outside the grid clamp to its edge.
    """

    def __init__(self, robot, Q=None, R=None, spacing: float = 0.2):
        super().__init__(robot, Q, R)
        if robot.flexible is not None:
            raise ValueError("the grid PSA law is written for rigid joints")
        s = robot.symbolic
        used = (s.M.free_symbols | s.Cbar.free_symbols) & set(s.q)
        self.select = [i for i, qi in enumerate(s.q) if qi in used]
        self.h = float(spacing)
        lo = np.array([robot.joints[i].limits[0] for i in self.select])
        hi = np.array([robot.joints[i].limits[1] for i in self.select])
        self.lo = lo
        self.shape = tuple(int(np.ceil((b - a) / self.h - 1e-9)) + 1 for a, b in zip(lo, hi))
        # z: offsets of the selecting angles from the node, then every velocity
        self.zidx = self.select + list(range(self.n, 2 * self.n))
        self.name = f"psa1g{int(round(self.h * 100))}"
        self.fixed_point = False     # emission choice only: the numeric law is the same
        self._nodes = {}

    def node_index(self, x) -> tuple[int, ...]:
        x = np.asarray(x, float)
        k = np.floor((x[self.select] - self.lo) / self.h + 0.5).astype(int)   # as the C unit rounds
        return tuple(int(min(max(v, 0), m - 1)) for v, m in zip(k, self.shape))

    def node_state(self, idx) -> np.ndarray:
        x0 = np.zeros(self.nx)
        x0[self.select] = self.lo + self.h * np.asarray(idx)
        return x0

    def node(self, idx):
        """(G0, D) at a node: D[m] is the gain's coefficient of z_m."""
        if idx not in self._nodes:
            x0 = self.node_state(idx)
            A0, B0, _ = sdc(self.robot, x0)
            p = PSA(A0, B0, self.Q, self.R)
            G0 = p.gain(np.zeros_like(A0), np.zeros_like(B0), 0)
            D = []
            for m in self.zidx:
                eps = 1e-6       # central difference of the smooth SDC matrices: error ~1e-10
                xp, xm = x0.copy(), x0.copy()
                xp[m] += eps
                xm[m] -= eps
                Ap, Bp, _ = sdc(self.robot, xp)
                Am, Bm, _ = sdc(self.robot, xm)
                dA, dB = (Ap - Am) / (2 * eps), (Bp - Bm) / (2 * eps)
                D.append(p.gain(dA, dB, 1) - G0)
            self._nodes[idx] = (G0, np.array(D))
        return self._nodes[idx]

    def all_nodes(self):
        return [(idx, *self.node(idx)) for idx in np.ndindex(*self.shape)]

    def gain(self, x):
        x = np.asarray(x, float)
        idx = self.node_index(x)
        G0, D = self.node(idx)
        z = x[self.zidx] - self.node_state(idx)[self.zidx]
        return G0 + np.tensordot(z, D, axes=1)


def multi_expansion_points(robot, K: int, traj="line_traj", arm: int = 0) -> list[np.ndarray]:
    """K expansion points at rest (qd = 0) at the centres of K equal time slices of `traj`."""
    from .trajectory import load_trajectory
    dur = load_trajectory(traj).duration
    pts = []
    for k in range(K):
        x = expansion_state(robot, f"t={(k + 0.5) * dur / K}", traj, arm)
        x[robot.n:] = 0.0
        pts.append(x)
    return pts


class ClosedFormLaw(Law):
    name = "closed"

    def __init__(self, robot, Q=None, R=None):
        super().__init__(robot, Q, R)
        n = self.n
        qd, rd = np.diag(self.Q), np.diag(self.R)
        ok = (robot.flexible is None and np.allclose(self.Q, np.diag(qd)) and np.allclose(self.R, np.diag(rd))
              and np.allclose(qd[:n], qd[0]) and np.allclose(qd[n:], 0) and np.allclose(rd, rd[0])
              and np.allclose(robot.bv, robot.bv[0]))
        if not ok:
            raise ValueError("the closed-form law needs rigid joints, Q = diag(q I, 0), R = r I and "
                             "equal viscous friction on every joint")
        self.a = float(np.sqrt(qd[0] / rd[0]))
        self.bv = float(robot.bv[0])

    def gain(self, x):
        n = self.n
        q = np.asarray(x, float)[:n]
        S = sqrtm(self.bv ** 2 * np.eye(n) + 2 * self.a * self.robot.M(q)).real
        return np.hstack([self.a * np.eye(n), S - self.bv * np.eye(n)])


def expansion_state(robot, where: str = "middle", traj="line_traj", arm: int = 0) -> np.ndarray:
    """A state on a trajectory to expand around: 'start', 'middle', 'end' or a time 't=1.2'."""
    from .ik import joint_samples
    from .trajectory import load_trajectory
    tr = load_trajectory(traj)
    t = {"start": 0.0, "middle": tr.duration / 2, "end": tr.duration}.get(where)
    if t is None:
        if not where.startswith("t="):
            raise ValueError(f"expansion {where!r}: use start, middle, end or t=SECONDS")
        t = float(where[2:])
    q, qd, _ = joint_samples(robot, tr, [t], base=robot.arms[arm].base)
    return np.concatenate([q[0], qd[0]])


def psa_law(robot, Q=None, R=None, order: int = 1, expansion="middle", traj="line_traj") -> PSALaw:
    """PSA law of `order`; expansion is a state vector or a place on `traj` (see expansion_state)."""
    x0 = expansion_state(robot, expansion, traj) if isinstance(expansion, str) else expansion
    return PSALaw(robot, Q, R, order, x0)


def make_law(robot, name: str, Q=None, R=None, expansion="middle", traj="line_traj") -> Law:
    """'exact', 'closed', 'psaN' (order N at `expansion`), 'psaNxK' (order N, K points) or
    'psa1gH' (order 1 on a grid of spacing H/100 rad, state-expanded SDC; 'psa1gHq' emits it
    in fixed point)."""
    if name == "exact":
        return ExactSDRE(robot, Q, R)
    if name == "closed":
        return ClosedFormLaw(robot, Q, R)
    if name.startswith("psa") and name[3:].isdigit():
        return psa_law(robot, Q, R, int(name[3:]), expansion, traj)
    if name.startswith("psa1g"):
        # psa1gH: float tables; psa1gHq: the same law, emitted in Q15 fixed point (emit_fixed.py)
        h, fixed = (name[5:-1], True) if name.endswith("q") else (name[5:], False)
        if h.isdigit() and int(h) > 0:
            law = GridPSALaw(robot, Q, R, spacing=int(h) / 100)
            law.fixed_point = fixed
            law.name = name
            return law
    if name.startswith("psa") and "x" in name:
        order, K = name[3:].split("x", 1)
        if order.isdigit() and K.isdigit() and int(K) >= 1:
            return MultiPSALaw(robot, Q, R, int(order), multi_expansion_points(robot, int(K), traj))
    raise ValueError(f"unknown law {name!r} (exact, closed, psa0..psa8, psaNxK)")
