"""A control law lowered to one straight-line program (program.py) from the shared symbolic model:
the state functions M, Cbar, g, the gain of a PSA law (one or several expansion points) or of the
closed form, and the control output u = -G(x) (x - xdes) + g(q) + b_Coulomb(qd_des). The C and
Python units (emit_c_unit.py, emit_py.py) are two printings of this same program.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import sympy as sp

from .emit_coulomb import coulomb_c, coulomb_calls, coulomb_py
from scout_model.laws import ClosedFormLaw, GridPSALaw, MultiPSALaw, PSALaw, make_law
from .program import Program, op_counts


def _num(A) -> sp.Matrix:
    """A numeric matrix as sympy, exact zeros kept as 0 so products drop them."""
    A = np.asarray(A, float)
    return sp.Matrix(A.shape[0], A.shape[1],
                     [sp.Integer(0) if v == 0.0 else sp.Float(float(v), 17) for v in A.ravel()])


@dataclass
class LawProgram:
    program: Program
    gain: sp.Matrix          # NJ x NX entries (temporaries or constants)
    g: list                  # NJ gravity torques (temporaries)
    u: list                  # NJ control outputs in terms of G[j][i], gq[j], x, xdes
    regions: list            # multi-point laws: [(Program, G)] per expansion point, else []
    select: list             # state indices that choose the region (nearest point)
    points: list             # the region centres in those coordinates
    table: object            # grid laws: the GridPSALaw whose tables the gain reads, else None
    gravity: Program         # g(q) alone (scout_law_uadd), its outputs below
    gravity_out: list
    helpers_c: str           # helper functions the expressions call (Coulomb tables)
    helpers_py: str
    nj: int
    nx: int
    name: str
    meta: dict


def _state_functions(prog: Program, robot, xs):
    """M(q), Cbar(q, qd), g(q) of the arm (its description's payload) as CSE'd temporaries."""
    n = robot.n
    s = robot.symbolic
    sub = {s.mp: sp.Float(robot.payload, 17)}
    sub.update({s.q[i]: xs[i] for i in range(n)})
    sub.update({s.qd[i]: xs[n + i] for i in range(n)})
    Mu = [s.M[i, j].xreplace(sub) for i in range(n) for j in range(i, n)]
    Cb = [s.Cbar[i, j].xreplace(sub) for i in range(n) for j in range(n)]
    gg = [s.g[i].xreplace(sub) for i in range(n)]
    out = prog.cse_block([sp.N(e, 17) for e in Mu + Cb + gg])
    M = sp.zeros(n, n)
    k = 0
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M[j, i] = out[k]
            k += 1
    C = sp.Matrix(n, n, out[k:k + n * n])
    g = out[k + n * n:]
    return M, C, g


def _inverse_sym(prog: Program, M: sp.Matrix) -> sp.Matrix:
    """Inverse of a small symmetric matrix by its adjugate: one division."""
    if M.rows > 3:
        raise ValueError("C emission supports arms of up to 3 joints (closed-form inverse)")
    adj = prog.mat(M.adjugate(), symmetric=True)
    det = prog.let(sp.expand(sum(M[0, j] * adj[j, 0] for j in range(M.rows))))
    inv_det = prog.let(1 / det)
    return prog.mat(adj * inv_det, symmetric=True)


def _psa_gain(prog: Program, law: PSALaw, Minv, C):
    n, nx = law.n, law.nx
    r = law.robot
    # dA lives only in the lower-right block, dB only in the lower block (rigid SDC, eq. 22-23).
    W = prog.mat(-Minv * (C + sp.diag(*[sp.Float(b) for b in r.bv])))
    dA = sp.zeros(nx, nx)
    dA[n:, n:] = prog.mat(W - _num(law.A0[n:, n:]))
    dB = sp.zeros(nx, n)
    dB[n:, :] = prog.mat(Minv - _num(law.B0[n:, :]), symmetric=True)
    p = law.psa
    Rinv, B0, S0 = _num(p.Rinv), _num(p.B0), _num(p.S0)
    BR = _num(p.B0 @ p.Rinv)
    # The inverse Lyapunov operator on symmetric matrices: K = sum_{a<=b} Q[a,b] X_ab.
    basis = {}
    for a in range(nx):
        for b in range(a, nx):
            E = np.zeros((nx, nx))
            E[a, b] = E[b, a] = 1.0
            basis[a, b] = _num(p.lyap(E))
    S1 = S2 = None
    if law.order >= 1:
        dBR = prog.mat(dB * Rinv)
        S1h = prog.mat(BR * dB.T)
        S1 = S1h + S1h.T
        S2 = prog.mat(dBR * dB.T, symmetric=True) if law.order >= 2 else None
    K = [_num(p.K0)]
    for k in range(1, law.order + 1):
        QkA = prog.mat(dA.T * K[k - 1])
        Qk = QkA + QkA.T
        for i in range(1, k):
            Qk -= K[i] * S0 * K[k - i]
        for i in range(0, k):
            Qk -= K[i] * S1 * K[k - 1 - i]
        for i in range(0, k - 1):
            Qk -= K[i] * S2 * K[k - 2 - i]
        Qk = prog.mat(Qk, symmetric=True)
        Kk = sp.zeros(nx, nx)
        for (a, b), X in basis.items():
            Kk += Qk[a, b] * X
        K.append(prog.mat(Kk, symmetric=True))
    KN = prog.mat(sum(K[1:], K[0]), symmetric=True) if law.order else K[0]
    G = Rinv * (B0.T * KN)
    if law.order >= 1:
        KN1 = sum(K[1:-1], K[0])
        G += Rinv * (dB.T * KN1)
    return prog.mat(G)


def _closed_gain(prog: Program, law: ClosedFormLaw, M):
    """G = [a I, sqrtm(X) - bv I], X = bv^2 I + 2 a M, sqrtm by Cayley-Hamilton.

    For SPD X with eigenvalues l_i and mu_i = sqrt(l_i): Y = sqrtm(X) satisfies
    Y = (X + I2 I)^-1 (I1 X + I3 I), I1 = sum mu, I2 = sum mu_i mu_j, I3 = prod mu.
    The largest eigenvalue comes from Newton on the characteristic polynomial started at the
    trace (monotone from above, 8 steps), the other two from the deflated quadratic.
    """
    n = law.n
    if n != 3:
        raise ValueError("the emitted closed form is written for 3-joint arms")
    a, bv = sp.Float(law.a), sp.Float(law.bv)
    X = prog.mat(sp.eye(3) * bv ** 2 + 2 * a * M, symmetric=True)
    c2 = prog.let(X[0, 0] + X[1, 1] + X[2, 2])
    c1 = prog.let(X[0, 0] * X[1, 1] + X[1, 1] * X[2, 2] + X[0, 0] * X[2, 2]
                  - X[0, 1] ** 2 - X[1, 2] ** 2 - X[0, 2] ** 2)
    c0 = prog.let(X.det(method="berkowitz"))
    lam = c2
    for _ in range(8):
        pv = prog.let(((lam - c2) * lam + c1) * lam - c0)
        dp = prog.let((3 * lam - 2 * c2) * lam + c1)
        lam = prog.let(lam - pv / dp)
    s = prog.let(c2 - lam)
    pr = prog.let(c0 / lam)
    disc = prog.let(s * s - 4 * pr)
    root = prog.let(sp.sqrt(sp.Piecewise((disc, disc > 0), (0, True))))
    l2, l3 = prog.let((s + root) / 2), prog.let((s - root) / 2)
    mu = [prog.let(sp.sqrt(v)) for v in (lam, l2, l3)]
    I1 = prog.let(mu[0] + mu[1] + mu[2])
    I2 = prog.let(mu[0] * mu[1] + mu[1] * mu[2] + mu[0] * mu[2])
    I3 = prog.let(mu[0] * mu[1] * mu[2])
    inv = _inverse_sym(prog, prog.mat(X + I2 * sp.eye(3), symmetric=True))
    Y = prog.mat(inv * (I1 * X + I3 * sp.eye(3)), symmetric=True)
    G = sp.zeros(n, 2 * n)
    G[:, :n] = a * sp.eye(n)
    G[:, n:] = Y - bv * sp.eye(n)
    return prog.mat(G)


def build_program(robot, law_name: str, **law_kw) -> LawProgram:
    law = make_law(robot, law_name, **law_kw)
    if robot.flexible is not None:
        raise ValueError("C emission covers rigid-joint laws (the firmware's robot)")
    n, nx = law.n, law.nx
    prog = Program()
    xs = [sp.Symbol(f"x[{i}]", real=True) for i in range(nx)]
    xd = [sp.Symbol(f"xdes[{i}]", real=True) for i in range(nx)]
    M, C, g = _state_functions(prog, robot, xs)
    gprog = Program(prefix="g")
    g_only = _state_functions(gprog, robot, xs)[2]
    gprog.prune(g_only)
    meta = {"law": law_name, "robot": robot.name, "payload_kg": robot.payload}
    regions, select, points = [], [], []
    if isinstance(law, MultiPSALaw):
        # State functions are shared; each region adds only its own PSA contraction.
        Minv = _inverse_sym(prog, M)
        for k, sub in enumerate(law.laws):
            rp = Program(prefix=f"r{k}_")
            Gk = _psa_gain(rp, sub, Minv, C)
            rp.prune(list(Gk))
            regions.append((rp, Gk))
        select, points = list(law.select), [[float(v) for v in p] for p in law.P]
        G = sp.Matrix(n, nx, lambda j, i: sp.Symbol(f"G[{j}][{i}]", real=True))
        meta.update(order=law.order, points=len(points))
    elif isinstance(law, PSALaw):
        Minv = _inverse_sym(prog, M)
        G = _psa_gain(prog, law, Minv, C)
        meta.update(order=law.order, expansion=[float(v) for v in law.x0])
    elif isinstance(law, GridPSALaw):
        G = sp.Matrix(n, nx, lambda j, i: sp.Symbol(f"G[{j}][{i}]", real=True))
        meta.update(order=1, grid=list(law.shape), spacing_rad=law.h, fixed_point=law.fixed_point)
    elif isinstance(law, ClosedFormLaw):
        G = _closed_gain(prog, law, M)
    else:
        raise ValueError(f"law {law_name!r} cannot be emitted (only psaN and closed)")
    # The control part refers to the gain program's outputs by name (G, gq), so C and Python can
    # evaluate the gain once in a shared helper.
    Gs = sp.Matrix(n, nx, lambda j, i: sp.Symbol(f"G[{j}][{i}]", real=True))
    gs = [sp.Symbol(f"gq[{j}]", real=True) for j in range(n)]
    table = law if isinstance(law, GridPSALaw) else None
    needed = list(g) + ([e for rp, Gk in regions for _, e in rp.assign] + [e for _, Gk in regions for e in Gk]
                        if regions else ([] if table else list(G)))
    prog.prune(needed)
    fric = coulomb_calls(robot, xd[n:])
    u = [-sum(Gs[j, i] * (xs[i] - xd[i]) for i in range(nx)) + gs[j] + fric[j] for j in range(n)]
    return LawProgram(program=prog, gain=G, g=list(g), u=u, regions=regions, select=select,
                      points=points, table=table, gravity=gprog, gravity_out=list(g_only),
                      helpers_c=coulomb_c(robot),
                      helpers_py=coulomb_py(robot), nj=n, nx=nx, name=law_name, meta=meta)


def law_op_counts(lp: LawProgram):
    """Operations of one call of scout_law_control (the costliest region for multi-point laws)."""
    ops = op_counts([e for _, e in lp.program.assign] + list(lp.u))
    if lp.regions:
        worst = max((op_counts([e for _, e in rp.assign] + list(Gk)) for rp, Gk in lp.regions),
                    key=lambda c: sum(c.values()))
        ops = ops + worst
        ops["mul"] += 2 * len(lp.points) * len(lp.select) // 2   # region selection
        ops["add"] += len(lp.points) * (2 * len(lp.select) - 1)
    return ops


def header_comment(lp: LawProgram, digest: str) -> str:
    ops = law_op_counts(lp)
    meta = ", ".join(f"{k}={v}" for k, v in lp.meta.items() if k != "expansion")
    lines = [f"Generated by scout-codegen from robot description {lp.meta['robot']} "
             f"(sha256 {digest[:16]}): law {lp.name}. Do not edit.",
             meta,
             "float operations: " + ", ".join(f"{k} {v}" for k, v in sorted(ops.items()))]
    if "expansion" in lp.meta:
        lines.append("PSA expansion point x0 = [" + ", ".join(f"{v:.6g}" for v in lp.meta["expansion"]) + "]")
    return "\n".join(" * " + s for s in lines)


def description_digest(robot, law_name: str, law_kw: dict) -> str:
    h = hashlib.sha256(robot.spec.digest.encode())
    h.update(repr((law_name, sorted(law_kw.items()), robot.payload)).encode())
    return h.hexdigest()
