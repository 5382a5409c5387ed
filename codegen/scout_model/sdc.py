"""State-dependent coefficient (SDC) forms of the study: rigid (eqs 22-25), flexible (34-37),
uniform (26-31) and the "optimal" variant (44-46).

Rigid, per arm, x = [q; qd]:  A = [0, I; 0, -M^-1 (Cbar + diag(bv))],  B = [0; M^-1],
u_add = g(q) + b_Coulomb(qd_c) - J^T f_e (the terms that do not factor through x; applied as
an input offset). qd_c is the velocity the Coulomb compensation uses: the desired one by
default (sgn of the measured velocity chatters at reversals, control.md section 3).
Flexible, x = [q; theta; qd; thetad]: A = [0, I; W_f1, W_f2], B = [0; diag(1/J)].
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import block_diag


def _split(robot, x):
    n = robot.n
    x = np.asarray(x, dtype=float)
    return x[:n], x[n:2 * n]


def u_add(robot, x, f_e=None, qd_coulomb=None) -> np.ndarray:
    q, qd = _split(robot, x) if robot.flexible is None else _flex_split(robot, x)[::2]
    u = robot.g(q) + robot.friction_coulomb(qd if qd_coulomb is None else qd_coulomb)
    if f_e is not None:
        u = u - robot.jacobian(q).T @ np.asarray(f_e, dtype=float)
    return u


def _flex_split(robot, x):
    n = robot.n
    x = np.asarray(x, dtype=float)
    return x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]


def sdc_rigid(robot, x, optimal: bool = False, f_e=None, qd_coulomb=None):
    n = robot.n
    q, qd = _split(robot, x)
    Minv = np.linalg.inv(robot.M(q))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, n:] = -Minv @ (robot.C(q, qd) + np.diag(robot.bv))
    B = np.vstack([np.zeros((n, n)), Minv])
    ua = u_add(robot, x, f_e, qd_coulomb)
    if optimal:
        # eq. 44-46: the unfactored terms become a state column Omega = diag(u_add_j / q_j);
        # singular where q_j = 0, so it is only defined away from those points.
        if np.any(np.abs(q) < 1e-9):
            raise ValueError(f"optimal SDC is singular at q = {q.tolist()} (a joint angle is 0)")
        A[n:, :n] = -Minv @ np.diag(ua / q)
        ua = np.zeros(n)
    return A, B, ua


def sdc_flexible(robot, x, f_e=None, qd_coulomb=None):
    fl = robot.flexible
    n = robot.n
    q, th, qd, thd = _flex_split(robot, x)
    Minv = np.linalg.inv(robot.M(q))
    k = np.diag(fl.stiffness)
    kJ = np.diag(np.array(fl.stiffness) / np.array(fl.rotor_inertia))
    Wf1 = np.block([[-Minv @ k, Minv @ k], [kJ, -kJ]])
    Wf2 = np.block([[-Minv @ (robot.C(q, qd) + np.diag(robot.bv)), np.zeros((n, n))],
                    [np.zeros((n, n)), np.zeros((n, n))]])
    A = np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)], [Wf1, Wf2]])
    B = np.vstack([np.zeros((3 * n, n)), np.diag(1.0 / np.array(fl.rotor_inertia))])
    return A, B, u_add(robot, x, f_e, qd_coulomb)


def sdc(robot, x, f_e=None, optimal: bool = False, qd_coulomb=None):
    """(A, B, u_add) at state x: the flexible form when the robot has flexible joints."""
    if robot.flexible is not None:
        if optimal:
            raise ValueError("the optimal SDC variant is defined for rigid joints only")
        return sdc_flexible(robot, x, f_e, qd_coulomb)
    return sdc_rigid(robot, x, optimal, f_e, qd_coulomb)


def sdc_uniform(robots, xs, f_es=None):
    """One SDC system for m arms (eqs 26-31): x = [q_1..q_m; qd_1..qd_m]."""
    parts = [sdc_rigid(r, x, f_e=None if f_es is None else f_es[i])
             for i, (r, x) in enumerate(zip(robots, xs))]
    ns = [r.n for r in robots]
    N = sum(ns)
    W = block_diag(*[A[n:, n:] for (A, _, _), n in zip(parts, ns)])
    Minv = block_diag(*[B[n:] for (_, B, _), n in zip(parts, ns)])
    A = np.block([[np.zeros((N, N)), np.eye(N)], [np.zeros((N, N)), W]])
    B = np.vstack([np.zeros((N, N)), Minv])
    return A, B, np.concatenate([ua for _, _, ua in parts])


def stack_uniform_state(robots, xs) -> np.ndarray:
    qs = [np.asarray(x)[:r.n] for r, x in zip(robots, xs)]
    qds = [np.asarray(x)[r.n:2 * r.n] for r, x in zip(robots, xs)]
    return np.concatenate(qs + qds)
