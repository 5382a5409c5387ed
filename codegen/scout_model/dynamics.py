"""Symbolic rigid-body dynamics: M(q), Christoffel Cbar(q, qd), g(q), with a payload parameter.

Lagrangian form from link Jacobians: M = sum m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i, plus
a point payload m_p at the end effector, kept as the symbol `m_p` so one derivation serves
every payload. Cbar_kj = sum_i Gamma_ijk qd_i with the Christoffel symbols of M, so that
c = Cbar qd and Mdot - 2 Cbar is skew. g = dV/dq. The result is cached on disk by the hash of
what it is derived from (and this module's version), since sympy derivation dominates start-up.
"""
from __future__ import annotations

import hashlib
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from . import kinematics
from .kinematics import _exact
from .robot import RobotSpec

MODEL_VERSION = "dyn-4"   # bump when the derivation changes, to invalidate caches


@dataclass
class SymbolicModel:
    q: list[sp.Symbol]
    qd: list[sp.Symbol]
    mp: sp.Symbol
    fk: sp.Matrix          # 4x4, T_0^n
    jacobian: sp.Matrix    # 6xn
    M: sp.Matrix           # nxn
    Cbar: sp.Matrix        # nxn
    g: sp.Matrix           # n


def _simplify(e, n: int, memo: dict | None = None):
    # Trig simplification pays off in emitted op counts for small arms and costs minutes for
    # large ones; beyond 4 joints (_derive_large) the expressions are left expanded-free and
    # CSE does the work. memo: trigsimp's result per expanded expression (M[i, j] and M[j, i]
    # expand to the same one; trigsimp is deterministic, so the result is the same bytes).
    if n <= 4:
        x = sp.expand(e)
        if memo is None:
            return sp.trigsimp(x)
        if x not in memo:
            memo[x] = sp.trigsimp(x)
        return memo[x]
    return e


def derive(spec: RobotSpec, part: bool = False) -> SymbolicModel:
    """The model of `spec`. part=True: a link part of model.perturbed_robot, of which only M,
    Cbar and g are used, with no payload: the payload's terms are left out (m_p then appears
    nowhere) and fk and the Jacobian are not simplified."""
    n = spec.n
    if n > 4:
        return _derive_large(spec, payload=not part)
    memo: dict = {}
    simplify = lambda e: _simplify(e, n, memo)      # noqa: E731
    q = list(sp.symbols(f"q0:{n}", real=True))
    qd = list(sp.symbols(f"qd0:{n}", real=True))
    mp = sp.Symbol("m_p", nonnegative=True)
    Ts = kinematics.frames(spec, q)
    gvec = sp.Matrix([_exact(x) for x in spec.gravity])

    M = sp.zeros(n, n)
    V = sp.Integer(0)
    for m, pc, Jv, Jw, R, I in _link_terms(spec, q, Ts):
        M += m * Jv.T * Jv + Jw.T * (R * I * R.T) * Jw
        V += -m * (gvec.T * pc)[0]
    pe = Ts[-1][:3, 3]
    Jve = kinematics.point_jacobian(pe, q)
    if not part:
        M += mp * Jve.T * Jve
        V += -mp * (gvec.T * pe)[0]

    M = M.applyfunc(simplify)
    g = sp.Matrix([simplify(sp.diff(V, qi)) for qi in q])

    dM = [M.diff(qi) for qi in q]
    Cbar = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            Cbar[k, j] = simplify(sum(sp.Rational(1, 2) * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j])
                                      * qd[i] for i in range(n)))
    fk, jac = Ts[-1], kinematics.geometric_jacobian(spec, Ts, q)
    if not part:
        fk, jac = fk.applyfunc(simplify), jac.applyfunc(simplify)
    return SymbolicModel(q=q, qd=qd, mp=mp, fk=fk, jacobian=jac, M=M, Cbar=Cbar, g=g)


def _link_terms(spec: RobotSpec, q, Ts):
    """Per link: its mass, centre of mass (base frame), the linear Jacobian of that point, the
    angular Jacobian, its rotation and its inertia about the centre of mass (link frame)."""
    for i, link in enumerate(spec.links):
        T = Ts[i + 1]
        R, o = T[:3, :3], T[:3, 3]
        pc = o + R * sp.Matrix([_exact(x) for x in link.com])
        Jv = kinematics.point_jacobian(pc, q)
        Jw = kinematics.angular_jacobian(spec, Ts, i + 1)
        I = sp.Matrix([[_exact(x) for x in row] for row in link.inertia_matrix()])
        yield _exact(link.mass), pc, Jv, Jw, R, I


def _derive_large(spec: RobotSpec, payload: bool = True) -> SymbolicModel:
    """The same model for more than 4 joints, without simplification, built so that sympy never
    differentiates the whole mass matrix: M's entries are products of the link Jacobians, so
    dM/dq_k comes from the product rule on those small factors (each differentiated once),
    M_raw = sum m Jv^T Jv + Jw^T A Jw (A = R I R^T) gives
        dM_k = sum m (dJv^T Jv + Jv^T dJv) + dJw^T A Jw + Jw^T dA Jw + Jw^T A dJw,
        dA = dR I R^T + R I dR^T  (d = d/dq_k),
    plus the payload's m_p (dJve^T Jve + Jve^T dJve). Differentiating M's entries instead
    repeats the derivative of every shared factor in every entry (arm7: 30 s against 5 s).
    M and each dM_k are made symmetric by mirroring their upper triangle (M_raw is symmetric
    in value, not in form). Cbar and g as in `derive`."""
    n = spec.n
    q = list(sp.symbols(f"q0:{n}", real=True))
    qd = list(sp.symbols(f"qd0:{n}", real=True))
    mp = sp.Symbol("m_p", nonnegative=True)
    Ts = kinematics.frames(spec, q)
    gvec = sp.Matrix([_exact(x) for x in spec.gravity])

    def upper(A):
        return sp.Matrix(n, n, lambda i, j: A[min(i, j), max(i, j)])

    parts = []
    M = sp.zeros(n, n)
    V = sp.Integer(0)
    for m, pc, Jv, Jw, R, I in _link_terms(spec, q, Ts):
        A = R * I * R.T
        parts.append((m, Jv, Jw, R, I, A))
        M += m * Jv.T * Jv + Jw.T * A * Jw
        V += -m * (gvec.T * pc)[0]
    pe = Ts[-1][:3, 3]
    Jve = kinematics.point_jacobian(pe, q)
    if payload:
        M += mp * Jve.T * Jve
        V += -mp * (gvec.T * pe)[0]
    M = upper(M)
    g = sp.Matrix([sp.diff(V, qi) for qi in q])

    dM = []
    for qk in q:
        D = sp.zeros(n, n)
        for m, Jv, Jw, R, I, A in parts:
            dJv, dJw, dR = Jv.diff(qk), Jw.diff(qk), R.diff(qk)
            dA = dR * I * R.T + R * I * dR.T
            D += m * (dJv.T * Jv + Jv.T * dJv) + dJw.T * A * Jw + Jw.T * dA * Jw + Jw.T * A * dJw
        if payload:
            dJve = Jve.diff(qk)
            D += mp * (dJve.T * Jve + Jve.T * dJve)
        dM.append(upper(D))
    Cbar = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            Cbar[k, j] = sum(sp.Rational(1, 2) * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qd[i]
                             for i in range(n))
    return SymbolicModel(q=q, qd=qd, mp=mp, fk=Ts[-1],
                         jacobian=kinematics.geometric_jacobian(spec, Ts, q), M=M, Cbar=Cbar, g=g)


def cache_dir() -> Path:
    d = os.environ.get("SCOUT_CACHE_DIR")
    if d:
        return Path(d)
    return Path(__file__).resolve().parents[2] / "build" / "cache"


def model_key(spec: RobotSpec) -> str:
    """Cache key of a description's model: what the derivation reads of it (D-H table, joint
    types, links, gravity), this derivation's version, sympy's. Not the file's bytes: two
    descriptions that differ only elsewhere (scout3 and scout3_flex: flexible joints, friction,
    limits, calibration) have one model, derived once."""
    inputs = repr((spec.dh, tuple(j.revolute for j in spec.joints), spec.links, spec.gravity))
    return hashlib.sha256(f"{MODEL_VERSION}:{inputs}:{sp.__version__}".encode()).hexdigest()[:20]


def derive_cached(spec: RobotSpec, part: bool = False) -> SymbolicModel:
    path = cache_dir() / f"model-{model_key(spec)}{'-part' if part else ''}.pkl"
    if path.exists():
        try:
            with path.open("rb") as f:
                return pickle.load(f)
        except Exception:       # a stale or torn cache file is rebuilt, never trusted
            pass
    model = derive(spec, part)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    with tmp.open("wb") as f:
        pickle.dump(model, f)
    os.replace(tmp, path)       # atomic: a concurrent reader never sees half a file
    return model
