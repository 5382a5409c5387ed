"""Emit a control law (PSA of order N, or the closed form) as a straight-line C99 unit and as Python.

The law is first built as one Program (program.py) from the shared symbolic model; C and Python
are two printings of that same program, so they cannot drift. The C unit uses float
arithmetic, no allocation, and only sinf/cosf/sqrtf/expf from libm:

    void scout_law_gain(const float x[NX], float G[NJ][NX]);
    void scout_law_control(const float x[NX], const float xdes[NX], float u[NJ]);
        u = -G(x) (x - xdes) + g(q) + b_Coulomb(qd_des)      (N m)

x = [q; qd] (rad, rad/s) of one arm in the model's joint angles, xdes the desired state.
Every unit also has the firmware's integer entry point scout_law_control_q (emit_units.py).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.codegen.ast import float32, real
from sympy.printing.c import C99CodePrinter
from sympy.printing.pycode import PythonCodePrinter

from . import emit_fixed, emit_table, emit_units
from .laws import ClosedFormLaw, GridPSALaw, MultiPSALaw, PSALaw, make_law
from .outputs import c_float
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


# Constant tables live in flash on the AVR (8 KiB of RAM), plain arrays elsewhere.
C_FLASH = """#ifdef __AVR__
#include <avr/pgmspace.h>   /* PROGMEM, pgm_read_float, pgm_read_word: tables stay in flash */
#define SCOUT_TABLE_READ(p) pgm_read_float(p)
#define SCOUT_TABLE_WORD(p) ((int16_t)pgm_read_word(p))
#else
#define PROGMEM
#define SCOUT_TABLE_READ(p) (*(p))
#define SCOUT_TABLE_WORD(p) (*(p))
#endif"""

COULOMB_POINTS = 33        # table over |v| in [0, 8 eps]: linear-interpolation error < 5e-5 N m here


def _coulomb_groups(robot) -> list[tuple[float, float, float]]:
    """Distinct (bd, bs, eps) friction laws of the joints (one table each)."""
    out = []
    for j in range(robot.n):
        key = (float(robot.bd[j]), float(robot.bs[j]), float(robot.eps[j]))
        if key not in out:
            out.append(key)
    return out


def _coulomb(robot, qd):
    """b_Coulomb(qd) = sgn(qd) [bd + (bs - bd) exp(-|qd|/eps)] as a call of the unit's table
    helper scout_coulomb_k (expf costs ~2 300 cycles on the AVR; the table ~600)."""
    groups = _coulomb_groups(robot)
    out = []
    for j in range(robot.n):
        key = (float(robot.bd[j]), float(robot.bs[j]), float(robot.eps[j]))
        out.append(sp.Function(f"scout_coulomb_{groups.index(key)}")(qd[j]))
    return out


def _coulomb_c(robot) -> str:
    L = []
    for k, (bd, bs, eps) in enumerate(_coulomb_groups(robot)):
        vals = [bd + (bs - bd) * np.exp(-i / 4.0) for i in range(COULOMB_POINTS)]
        L.append(f"""/* sgn(v) [{bd:g} + ({bs - bd:g}) exp(-|v|/{eps:g})]: linear interpolation over |v| in
 * [0, {8 * eps:g}] (step eps/4); beyond, the exponential is below 3.4e-4 of its amplitude. */
static const float scout_coulomb_tab{k}[{COULOMB_POINTS}] PROGMEM = {{{", ".join(c_float(v) for v in vals)}}};
static float scout_coulomb_{k}(float v)
{{
    if (v == 0.0F) return 0.0F;
    const float a = (v > 0.0F ? v : -v) * {c_float(4.0 / eps)};
    float m;
    if (a >= {c_float(COULOMB_POINTS - 1)}) {{
        m = SCOUT_TABLE_READ(&scout_coulomb_tab{k}[{COULOMB_POINTS - 1}]);
    }} else {{
        const int i = (int)a;
        const float m0 = SCOUT_TABLE_READ(&scout_coulomb_tab{k}[i]);
        m = m0 + (a - (float)i) * (SCOUT_TABLE_READ(&scout_coulomb_tab{k}[i + 1]) - m0);
    }}
    return v > 0.0F ? m : -m;
}}""")
    return C_FLASH + "\n\n" + "\n".join(L)


def _coulomb_py(robot) -> str:
    L = []
    for k, (bd, bs, eps) in enumerate(_coulomb_groups(robot)):
        vals = [float(np.float32(bd + (bs - bd) * np.exp(-i / 4.0))) for i in range(COULOMB_POINTS)]
        L.append(f"""_COULOMB_TAB{k} = {vals!r}


def scout_coulomb_{k}(v):
    if v == 0.0:
        return 0.0
    a = abs(v) * {4.0 / eps!r}
    if a >= {float(COULOMB_POINTS - 1)!r}:
        m = _COULOMB_TAB{k}[-1]
    else:
        i = int(a)
        m = _COULOMB_TAB{k}[i] + (a - i) * (_COULOMB_TAB{k}[i + 1] - _COULOMB_TAB{k}[i])
    return m if v > 0.0 else -m
""")
    return "\n".join(L)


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
    fric = _coulomb(robot, xd[n:])
    u = [-sum(Gs[j, i] * (xs[i] - xd[i]) for i in range(nx)) + gs[j] + fric[j] for j in range(n)]
    return LawProgram(program=prog, gain=G, g=list(g), u=u, regions=regions, select=select,
                      points=points, table=table, gravity=gprog, gravity_out=list(g_only),
                      helpers_c=_coulomb_c(robot),
                      helpers_py=_coulomb_py(robot), nj=n, nx=nx, name=law_name, meta=meta)


# ----------------------------------------------------------------------------------------------
class _CPrinter(C99CodePrinter):
    """float32 C99 with integer powers as products and reciprocals as divisions."""

    def __init__(self):
        super().__init__({"type_aliases": {real: float32}, "strict": False})

    def _print_Function(self, e):
        if e.func.__name__.startswith("scout_coulomb_"):
            return f"{e.func.__name__}({self._print(e.args[0])})"
        return super()._print_Function(e)

    def _print_Pow(self, e):
        if e.exp.is_Integer and 0 < e.exp <= 4:
            b = self.parenthesize(e.base, 100)
            return "*".join([b] * int(e.exp))
        if e.exp == -1:
            return f"1.0F/{self.parenthesize(e.base, 100)}"
        return super()._print_Pow(e)

    def _print_Piecewise(self, e):
        s = self._print(e.args[-1][0])
        for val, cond in reversed(e.args[:-1]):
            s = f"(({self._print(cond)}) ? ({self._print(val)}) : ({s}))"
        return s


class _PyPrinter(PythonCodePrinter):
    def __init__(self):
        super().__init__({"standard": "python3", "fully_qualified_modules": True, "strict": False})

    def _print_Function(self, e):
        if e.func.__name__.startswith("scout_coulomb_"):
            return f"{e.func.__name__}({self._print(e.args[0])})"
        return super()._print_Function(e)

    def _print_Pow(self, e):
        if e.exp.is_Integer and 0 < e.exp <= 4:
            return "*".join([self.parenthesize(e.base, 100)] * int(e.exp))
        return super()._print_Pow(e)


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


def _c_regions(lp: LawProgram, p) -> str:
    """Nearest expansion point (squared distance in the selecting joints), then its program."""
    nj, nx = lp.nj, lp.nx
    L = ["    /* region: the nearest expansion point in x[" + "], x[".join(map(str, lp.select)) + "] */",
         "    int region = 0;", "    float best = 3.4e38F;"]
    for k, pt in enumerate(lp.points):
        terms = " + ".join(f"(x[{i}] - ({v:.9g}F))*(x[{i}] - ({v:.9g}F))" for i, v in zip(lp.select, pt))
        L += [f"    {{ const float d = {terms}; if (d < best) {{ best = d; region = {k}; }} }}"]
    L.append("    switch (region) {")
    for k, (rp, Gk) in enumerate(lp.regions):
        L.append(f"    {'default' if k == len(lp.regions) - 1 else f'case {k}'}: {{")
        L += [f"        const float {s} = {p.doprint(e)};" for s, e in rp.assign]
        L += [f"        G[{j}][{i}] = {p.doprint(Gk[j, i])};" for j in range(nj) for i in range(nx)]
        L.append("        break;\n    }")
    L.append("    }")
    return "\n".join(L)


def _py_regions(lp: LawProgram, p) -> str:
    nj, nx = lp.nj, lp.nx
    L = ["    d = [" + ", ".join(" + ".join(f"(x[{i}] - {v!r})**2" for i, v in zip(lp.select, pt))
                               for pt in lp.points) + "]",
         "    region = d.index(min(d))"]
    for k, (rp, Gk) in enumerate(lp.regions):
        L.append(f"    {'if' if k == 0 else 'elif'} region == {k}:" if k < len(lp.regions) - 1 else "    else:")
        L += [f"        {s} = {p.doprint(e)}" for s, e in rp.assign]
        L.append("        G = [" + ", ".join("[" + ", ".join(p.doprint(Gk[j, i]) for i in range(nx)) + "]"
                                       for j in range(nj)) + "]")
    return "\n".join(L)


def _c_uadd(lp: LawProgram, p) -> str:
    """scout_law_gravity (its own pruned program) and scout_law_uadd, shared by every unit."""
    nj = lp.nj
    assign = "\n".join(f"    const float {s} = {p.doprint(e)};" for s, e in lp.gravity.assign)
    g_lines = "\n".join(f"    gq[{j}] = {p.doprint(lp.gravity_out[j])};" for j in range(nj))
    Gs = {sp.Symbol(f"G[{j}][{i}]", real=True): 0 for j in range(nj) for i in range(lp.nx)}
    rest = [p.doprint(u.xreplace(Gs)) for u in lp.u]
    out = "\n".join(f"    u[{j}] = {rest[j]};" for j in range(nj))
    return f"""static void scout_law_gravity(const float x[SCOUT_LAW_NX], float gq[SCOUT_LAW_NJ])
{{
{assign}
{g_lines}
}}

void scout_law_uadd(const float x[SCOUT_LAW_NX], const float xdes[SCOUT_LAW_NX],
                    float u[SCOUT_LAW_NJ])
{{
    float gq[SCOUT_LAW_NJ];
    scout_law_gravity(x, gq);
{out}
}}"""


def _c_fixed(lp: LawProgram, p, head: str) -> str:
    """The grid law with its feedback in Q15 integers (emit_fixed.py); gravity and Coulomb in float."""
    nj = lp.nj
    Gs = {sp.Symbol(f"G[{j}][{i}]", real=True): 0 for j in range(nj) for i in range(lp.nx)}
    # u = -ufb + gq + b_Coulomb: the control expressions without their -G e part
    rest = [p.doprint(u.xreplace(Gs)) for u in lp.u]
    out_lines = "\n".join(f"    u[{j}] = -ufb[{j}] + {rest[j]};" for j in range(nj))
    trig, gq = emit_units.c_gravity(lp.table.robot)
    groups = _coulomb_groups(lp.table.robot)
    robot = lp.table.robot
    fq = [groups.index((float(robot.bd[j]), float(robot.bs[j]), float(robot.eps[j]))) for j in range(nj)]
    out_q = "\n".join(f"    u[{j}] = scout_mnm_q4(-ufb[{j}] + {gq[j]} + scout_coulomb_q{fq[j]}(xdq[{nj + j}]));"
                       for j in range(nj))
    return f"""/* Control law of one arm: Q15 fixed-point feedback from flash tables; the firmware's
 * entry point scout_law_control_q runs it from integer units with integer gravity and Coulomb.
{head}
 */
#include "scout_law.h"
#include <stdint.h>   /* int16_t, int32_t */
#include <math.h>   /* cosf, sinf */
{lp.helpers_c}
{emit_fixed.c_preamble(lp.table)}
{emit_fixed.c_feedback(lp.table)}

{_c_uadd(lp, p)}

void scout_law_gain(const float x[SCOUT_LAW_NX], float G[SCOUT_LAW_NJ][SCOUT_LAW_NX])
{{
    /* column i of G: the feedback of a unit error in e_i, taken at the encoding's full scale */
    for (int i = 0; i < SCOUT_LAW_NX; i++) {{
        float e[SCOUT_LAW_NX] = {{0}};
        float ufb[SCOUT_LAW_NJ];
        const float full = 32767.0F / scout_law_inv_rho[i];
        e[i] = full;
        scout_law_feedback(x, e, ufb);
        for (int j = 0; j < SCOUT_LAW_NJ; j++) G[j][i] = ufb[j] / full;
    }}
}}

void scout_law_control(const float x[SCOUT_LAW_NX], const float xdes[SCOUT_LAW_NX],
                       float u[SCOUT_LAW_NJ])
{{
    float e[SCOUT_LAW_NX], ufb[SCOUT_LAW_NJ], gq[SCOUT_LAW_NJ];
    for (int i = 0; i < SCOUT_LAW_NX; i++) e[i] = x[i] - xdes[i];
    scout_law_feedback(x, e, ufb);
    scout_law_gravity(x, gq);
{out_lines}
}}

/* ---- the same law from the link's integer units, no float operation (emit_units.py) ---- */
{emit_units.c_trig_helpers()}
{emit_units.c_coulomb_q(lp.table.robot, _coulomb_groups(lp.table.robot), COULOMB_POINTS)}
{emit_units.C_ROUND}
{emit_fixed.c_feedback_q(lp.table)}

void scout_law_control_q(const int16_t xq[SCOUT_LAW_NX], const int16_t xdq[SCOUT_LAW_NX],
                         int16_t u[SCOUT_LAW_NJ])
{{
    int32_t ufb[SCOUT_LAW_NJ];
    scout_law_feedback_q(xq, xdq, ufb);
{trig}
{out_q}
}}
"""


def emit_c(lp: LawProgram, digest: str) -> tuple[str, str]:
    """(scout_law.h, scout_law.c) text."""
    p = _CPrinter()
    nj, nx = lp.nj, lp.nx
    head = header_comment(lp, digest)
    h = f"""/* Control law of one arm.
{head}
 */
#ifndef SCOUT_LAW_H
#define SCOUT_LAW_H

#include <stdint.h>   /* int16_t: scout_law_control_q */

#define SCOUT_LAW_NJ {nj}   /* joints per arm */
#define SCOUT_LAW_NX {nx}   /* state per arm: q (rad) then qd (rad/s), model joint angles */
#define SCOUT_LAW_NAME "{lp.name}"

/* G such that u = -G (x - xdes) + u_add (N m per rad, N m s per rad). */
void scout_law_gain(const float x[SCOUT_LAW_NX], float G[SCOUT_LAW_NJ][SCOUT_LAW_NX]);
/* u = -G(x) (x - xdes) + g(q) + b_Coulomb(qd_des): torque (N m) of the arm alone. */
void scout_law_control(const float x[SCOUT_LAW_NX], const float xdes[SCOUT_LAW_NX],
                       float u[SCOUT_LAW_NJ]);
/* u_add alone, g(q) + b_Coulomb(qd_des) (N m): the law's torque without feedback, far cheaper. */
void scout_law_uadd(const float x[SCOUT_LAW_NX], const float xdes[SCOUT_LAW_NX],
                    float u[SCOUT_LAW_NJ]);
{emit_units.C_DECL}

#endif
"""
    assign = "\n".join(f"    const float {s} = {p.doprint(e)};" for s, e in lp.program.assign)
    if lp.table is not None and lp.table.fixed_point:
        return h, _c_fixed(lp, p, head)
    preamble = emit_table.c_preamble(lp.table) if lp.table else ""
    if lp.regions:
        gain_lines = _c_regions(lp, p)
    elif lp.table:
        gain_lines = emit_table.c_gain_lines(lp.table)
    else:
        gain_lines = "\n".join(f"    G[{j}][{i}] = {p.doprint(lp.gain[j, i])};"
                               for j in range(nj) for i in range(nx))
    g_lines = "\n".join(f"    gq[{j}] = {p.doprint(lp.g[j])};" for j in range(nj))
    out_lines = "\n".join(f"    u[{j}] = {p.doprint(lp.u[j])};" for j in range(nj))
    c = f"""/* Control law of one arm (straight-line float code).
{head}
 */
#include "scout_law.h"
#include <stdint.h>   /* int16_t (table reads) */
#include <math.h>   /* sinf, cosf, sqrtf */
{lp.helpers_c}
{preamble}
/* The gain and the arm's gravity torques at state x: the one program both entry points run. */
static void scout_law_eval(const float x[SCOUT_LAW_NX], float G[SCOUT_LAW_NJ][SCOUT_LAW_NX],
                           float gq[SCOUT_LAW_NJ])
{{
{assign}
{gain_lines}
{g_lines}
}}

void scout_law_gain(const float x[SCOUT_LAW_NX], float G[SCOUT_LAW_NJ][SCOUT_LAW_NX])
{{
    float gq[SCOUT_LAW_NJ];
    scout_law_eval(x, G, gq);
}}

void scout_law_control(const float x[SCOUT_LAW_NX], const float xdes[SCOUT_LAW_NX],
                       float u[SCOUT_LAW_NJ])
{{
    float G[SCOUT_LAW_NJ][SCOUT_LAW_NX];
    float gq[SCOUT_LAW_NJ];
    scout_law_eval(x, G, gq);
{out_lines}
}}

{_c_uadd(lp, p)}

{emit_units.c_float_wrapper(nj)}
"""
    return h, c


def emit_python(lp: LawProgram, digest: str) -> str:
    p = _PyPrinter()
    nj, nx = lp.nj, lp.nx
    head = header_comment(lp, digest).replace(" * ", "# ")
    assign = "\n".join(f"    {s} = {p.doprint(e)}" for s, e in lp.program.assign)
    if lp.table is not None and lp.table.fixed_point:
        Gs = {sp.Symbol(f"G[{j}][{i}]", real=True): 0 for j in range(nj) for i in range(nx)}
        rest = [p.doprint(u.xreplace(Gs)) for u in lp.u]
        return f'''"""Control law of one arm: the fixed-point program of scout_law.c, mirrored in Python."""
{head}
import math

NJ, NX, NAME = {nj}, {nx}, {lp.name!r}
{emit_fixed.py_mirror(lp.table)}
{lp.helpers_py}

def gravity(x):
{assign}
    return {"[" + ", ".join(p.doprint(v) for v in lp.g) + "]"}


def gain(x):
    G = [[0.0] * NX for _ in range(NJ)]
    for i in range(NX):
        full = 32767.0 / INV_RHO[i]
        e = [0.0] * NX
        e[i] = full
        ufb = feedback(x, e)
        for j in range(NJ):
            G[j][i] = ufb[j] / full
    return G


def control(x, xdes):
    ufb = feedback(x, [a - b for a, b in zip(x, xdes)])
    gq = gravity(x)
    return [{", ".join(f"-ufb[{j}] + {rest[j]}" for j in range(nj))}]


def uadd(x, xdes):
    gq = gravity(x)
    return [{", ".join(rest)}]
'''
    if lp.regions:
        assign += "\n" + _py_regions(lp, p)
        G = "G"
    elif lp.table:
        assign += "\n" + emit_table.py_gain_lines(lp.table)
        G = "G"
    else:
        G = "[" + ", ".join("[" + ", ".join(p.doprint(lp.gain[j, i]) for i in range(nx)) + "]"
                            for j in range(nj)) + "]"
    gq = "[" + ", ".join(p.doprint(v) for v in lp.g) + "]"
    return f'''"""Control law of one arm: the same program as scout_law.c, printed as Python."""
{head}
import math

NJ, NX, NAME = {nj}, {nx}, {lp.name!r}
{emit_table.py_preamble(lp.table) if lp.table else ""}
{lp.helpers_py}

def evaluate(x):
    """(G, gq): the gain and the arm's gravity torques at state x."""
{assign}
    return {G}, {gq}


def gain(x):
    return evaluate(x)[0]


def control(x, xdes):
    G, gq = evaluate(x)
    return [{", ".join(p.doprint(v) for v in lp.u)}]


def uadd(x, xdes):
    gq = evaluate(x)[1]
    return [{", ".join(p.doprint(u.xreplace({sp.Symbol(f"G[{j}][{i}]", real=True): 0 for j in range(nj) for i in range(nx)})) for u in lp.u)}]
'''


def robot_header(robot, digest: str) -> str:
    """Calibration and limits the firmware needs, from the same description (scout_robot.h)."""
    js = robot.joints

    def arr(vals, fmt=None):
        return "{" + ", ".join(fmt.format(v) if fmt else c_float(v) for v in vals) + "}"

    if any(j.servo is None or j.pot is None for j in js):
        raise ValueError(f"{robot.name}: every joint needs servo and pot calibration for the firmware")
    stiff = [j.servo.stiffness(j.actuator.stall_torque) for j in js]
    return f"""/* Robot calibration and limits for the firmware.
 * Generated by scout-codegen from {robot.name} (sha256 {digest[:16]}). Do not edit.
 */
#ifndef SCOUT_ROBOT_H
#define SCOUT_ROBOT_H

#define SCOUT_NJ {robot.n}
#define SCOUT_NARMS {len(robot.arms)}
#define SCOUT_SERVO_PULSE_MIN_US {arr([j.servo.pulse_min_us for j in js], "{:.0f}")}
#define SCOUT_SERVO_PULSE_MAX_US {arr([j.servo.pulse_max_us for j in js], "{:.0f}")}
#define SCOUT_SERVO_ANGLE_AT_MIN {arr([j.servo.angle_at_min for j in js])}   /* rad at pulse_min */
#define SCOUT_SERVO_ANGLE_AT_MAX {arr([j.servo.angle_at_max for j in js])}
#define SCOUT_SERVO_DEADBAND_US {arr([j.servo.deadband_us for j in js])}
#define SCOUT_POT_GAIN_V_PER_RAD {arr([j.pot.gain for j in js])}   /* volts = offset + gain*angle */
#define SCOUT_POT_OFFSET_V {arr([j.pot.offset for j in js])}
#define SCOUT_JOINT_MIN_RAD {arr([j.limits[0] for j in js])}
#define SCOUT_JOINT_MAX_RAD {arr([j.limits[1] for j in js])}
#define SCOUT_U_LIMIT_NM {arr([j.actuator.stall_torque for j in js])}   /* speed-map full scale */
#define SCOUT_SERVO_STIFFNESS_NM_PER_RAD {arr(stiff)}   /* stall torque at stall_error_us */
#define SCOUT_NO_LOAD_SPEED_RAD_S {arr([j.actuator.no_load_speed for j in js])}

#endif
"""


def description_digest(robot, law_name: str, law_kw: dict) -> str:
    h = hashlib.sha256(robot.spec.digest.encode())
    h.update(repr((law_name, sorted(law_kw.items()), robot.payload)).encode())
    return h.hexdigest()
