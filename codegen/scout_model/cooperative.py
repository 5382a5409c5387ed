"""Cooperative manipulation: the carried object's wrench and its optimal load distribution (OLD).

Object (control.md eq. 1), gravity vector g_vec from the robot description (e.g. -g0 e_z):
    f_e = -[m_p (pdd - g_vec); I_p wd + w x (I_p w)]
is the wrench the object exerts on the grippers, f_e = sum_i f_e,i. Arm i:
    M_i qdd_i + c_i + g_i + b_i = u_i + J_i^T f_e,i                          (2)
OLD minimises (1/2) sum_i u_i^T Qbar_i u_i subject to (2) and sum_i f_e,i = f_e. With
h_i = M_i qdd_i + c_i + g_i + b_i, the stationarity conditions give, for any task Jacobian J_i
(d x n, d <= n):
    lambda = (sum_i W_i)^-1 (sum_i W_i J_i Qbar_i h_i - f_e),   W_i = (J_i Qbar_i J_i^T)^-1
    f_e,i  = W_i (J_i Qbar_i h_i - lambda),   u_i = h_i - J_i^T f_e,i = Qbar_i^-1 J_i^T W_i lambda
For a square J_i this is exactly the study's eqs 7-9 (P_i = J_i^-T, gamma = lambda): W_i =
P_i Qbar_i^-1 P_i^T and W_i J_i Qbar_i = P_i. For a redundant arm (n > d) the study's
pseudo-inverse form leaves u_i in range(J_i^T) and so breaks (2) by the null-space part of h_i;
the form above satisfies (2) exactly and is the true minimiser (tests check both claims).

Task coordinates ("load tasks"): "position" (force only, rows 0-2 of the 6 x n geometric
Jacobian: Scout's square 3 x 3), "planar" (fx, fy, moment about z: rows 0, 1, 5), "full"
(force and moment, all six rows: the 7-DoF arms). All grippers hold the object at one point,
the object's reference point, so the grasp map is the identity and the internal (squeeze)
part of each share is f_e,i - f_e / m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TASK_ROWS = {"position": [0, 1, 2], "planar": [0, 1, 5], "full": [0, 1, 2, 3, 4, 5]}


def task_rows(task: str) -> list[int]:
    if task not in TASK_ROWS:
        raise ValueError(f"unknown load task {task!r} ({' | '.join(TASK_ROWS)})")
    return TASK_ROWS[task]


def embed_wrench(f, task: str) -> np.ndarray:
    """A task-space wrench as the 6-vector [force; moment] that Robot.forward_dynamics takes."""
    w = np.zeros(6)
    w[task_rows(task)] = np.asarray(f, dtype=float)
    return w


@dataclass(frozen=True)
class RigidObject:
    """The carried object: mass (kg) and inertia about its reference point (kg m^2, 3 x 3, world
    axes; zero for a lumped mass). planar_box(m, b, l) gives the study's I_zz = m (b^2 + l^2) / 12."""
    mass: float
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    @staticmethod
    def lumped(mass: float) -> "RigidObject":
        return RigidObject(float(mass))

    @staticmethod
    def planar_box(mass: float, b: float, l: float) -> "RigidObject":
        izz = float(mass) * (b * b + l * l) / 12.0
        return RigidObject(float(mass), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, izz)))


def object_wrench(obj: RigidObject, task: str, gravity, acc, omega=None, omegad=None) -> np.ndarray:
    """f_e in task coordinates from the object's motion (eq. 1). acc: the reference point's
    acceleration (3, world); omega, omegad: angular velocity and acceleration (3, world; zero
    when omitted). For planar motion about a principal axis w x (I w) = 0 (the study's printed
    "+ I w^2" term is not in eq. 1 and is left out)."""
    I = np.asarray(obj.inertia, dtype=float)
    w = np.zeros(3) if omega is None else np.asarray(omega, dtype=float)
    wd = np.zeros(3) if omegad is None else np.asarray(omegad, dtype=float)
    force = -obj.mass * (np.asarray(acc, dtype=float) - np.asarray(gravity, dtype=float))
    moment = -(I @ wd + np.cross(w, I @ w))
    return np.concatenate([force, moment])[task_rows(task)]


@dataclass
class LoadShares:
    u: list            # OLD torques per arm (n_i,): u_i = h_i - J_i^T f_e,i
    f_e: list          # shares per arm (d,), task coordinates; they sum to f_e
    internal: list     # squeeze part per arm, f_e,i - f_e / m (sums to zero)
    lam: np.ndarray    # the multiplier (the study's gamma)


def distribute(Js, hs, f_e_total, Qbars) -> LoadShares:
    """OLD from task Jacobians J_i (d x n_i), required torques h_i and weights Qbar_i (n_i x n_i
    matrices or diagonals)."""
    f_e_total = np.asarray(f_e_total, dtype=float)
    m = len(Js)
    Qs = [np.diag(q) if np.ndim(q) == 1 else np.asarray(q, float) for q in Qbars]
    Ws = [np.linalg.inv(J @ Qb @ J.T) for J, Qb in zip(Js, Qs)]
    a = [W @ J @ Qb @ h for W, J, Qb, h in zip(Ws, Js, Qs, hs)]
    lam = np.linalg.solve(sum(Ws), sum(a) - f_e_total)
    # one arm takes the whole wrench: exactly, not to rounding (its Qbar cannot matter)
    fs = [f_e_total.copy()] if m == 1 else [ai - W @ lam for ai, W in zip(a, Ws)]
    us = [h - J.T @ f for h, J, f in zip(hs, Js, fs)]
    internal = [f - f_e_total / m for f in fs]
    return LoadShares(u=us, f_e=fs, internal=internal, lam=lam)


def optimal_load_distribution(robots, qs, qds, qdds, f_e_total, Qbars=None, task: str = "position"):
    """OLD at one instant: (u_list, f_e_list, internal_force).

    robots: one Robot per arm (its own payload excluded from the object); qs, qds, qdds: each
    arm's joint state and acceleration (the desired ones for feed-forward, the measured ones
    for a measured-state variant: the caller chooses); f_e_total: the object's wrench in `task`
    coordinates (object_wrench); Qbars: per-arm weights (default each description's
    Qbar_diag). internal_force: the largest squeeze share, max_i |f_e,i - f_e / m| over the
    force components (N)."""
    rows = task_rows(task)
    Js = [r.jacobian(q)[rows] for r, q in zip(robots, qs)]
    hs = [r.inverse_dynamics(q, qd, qdd) for r, q, qd, qdd in zip(robots, qs, qds, qdds)]
    if Qbars is None:
        Qbars = [np.asarray(r.spec.control.Qbar_diag) for r in robots]
    sh = distribute(Js, hs, f_e_total, Qbars)
    nf = 2 if task == "planar" else 3
    internal = max(float(np.linalg.norm(f[:nf])) for f in sh.internal)
    return sh.u, sh.f_e, internal


def equal_split(robots, qs, qds, qdds, f_e_total, task: str = "position"):
    """The plain alternative to OLD: every arm takes f_e / m (no squeeze). Same return as OLD."""
    rows = task_rows(task)
    m = len(robots)
    f = np.asarray(f_e_total, dtype=float) / m
    us = [r.inverse_dynamics(q, qd, qdd) - r.jacobian(q)[rows].T @ f
          for r, q, qd, qdd in zip(robots, qs, qds, qdds)]
    return us, [f.copy() for _ in range(m)], 0.0
