"""Inverse kinematics: the study's closed form for Scout's 3-joint arm, and one Newton solver.

Scout (scout.md, with control.md's correction): with Ybar the target's Y in the arm's base
frame, q1 = atan2(Ybar, X); q3 = acos(D); q2 = -atan2(Z - d1, r) - atan2(a3 sin q3, a2 + a3
cos q3), r = sqrt(X^2 + Ybar^2). The study writes atan for q2's second term: that gives the
wrong quadrant (q2 off by pi) at the stated start pose; atan2 reproduces q_l(0) exactly.
Every other arm (and every refinement) goes through `solve_ik`, a damped Newton iteration on
the task error seeded by the previous waypoint, so neighbouring samples stay on one branch.
"""
from __future__ import annotations

import math

import numpy as np


class IKError(ValueError):
    """A target cannot be reached; the message says which and why."""


def task_value(robot, q, task: str) -> np.ndarray:
    T = robot.fk(q)
    if task == "position":
        return T[:3, 3]
    if task == "planar":              # x, y and the end effector's angle in the XY plane
        return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
    raise ValueError(f"unknown task {task!r} (position | planar)")


def task_jacobian(robot, q, task: str) -> np.ndarray:
    J = robot.jacobian(q)
    return J[:3] if task == "position" else J[[0, 1, 5]]


def _wrap(d: np.ndarray, task: str) -> np.ndarray:
    if task == "planar":
        d = d.copy()
        d[2] = (d[2] + math.pi) % (2 * math.pi) - math.pi
    return d


def solve_ik(robot, target, q0, task: str = "position", tol: float = 1e-12, iters: int = 60):
    """Newton (pseudo-inverse, damped near singularities) from q0 to the task target."""
    q = np.array(q0, dtype=float)
    target = np.asarray(target, dtype=float)
    for _ in range(iters):
        err = _wrap(target - task_value(robot, q, task), task)
        if np.linalg.norm(err) < tol:
            return q
        J = task_jacobian(robot, q, task)
        lam = 1e-10
        q = q + J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(err)), err)
    err = np.linalg.norm(_wrap(target - task_value(robot, q, task), task))
    if err < 1e-9:
        return q
    raise IKError(f"target {target.tolist()} not reached from q0 = {np.round(q0, 4).tolist()} "
                  f"(residual {err:.2e}): outside the workspace or at a singularity")


def puma3_parameters(robot):
    """d1, a2, a3 when the arm has Scout's geometry (else None)."""
    dh = robot.spec.dh
    if (robot.n == 3 and all(j.revolute for j in robot.joints)
            and dh[0].a == 0 and dh[0].alpha_deg == -90 and dh[1].d == 0 and dh[1].alpha_deg == 0
            and dh[2].d == 0 and dh[2].alpha_deg == 0
            and all(r.theta_offset_deg == 0 for r in dh)):
        return dh[0].d, dh[1].a, dh[2].a
    return None


def scout_ik(robot, p_base) -> np.ndarray:
    """The study's closed form (elbow branch of the stated initial pose), p in the arm's base frame."""
    params = puma3_parameters(robot)
    if params is None:
        raise IKError(f"{robot.name}: closed-form IK needs Scout's geometry; use solve_ik")
    d1, a2, a3 = params
    X, Yb, Z = (float(v) for v in p_base)
    r2 = X * X + Yb * Yb
    D = (r2 + (Z - d1) ** 2 - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    if not -1.0 <= D <= 1.0:
        # |cos q3| > 1: the shoulder-to-point distance is not one the two links can span
        rho = math.sqrt(r2 + (Z - d1) ** 2)
        raise IKError(f"point {np.round(p_base, 4).tolist()} (arm base frame) is out of reach: "
                      f"{rho:.3f} m from the shoulder, the arm spans {abs(a2 - a3):.3f} to "
                      f"{a2 + a3:.3f} m")
    q1 = math.atan2(Yb, X)
    q3 = math.acos(D)
    q2 = -math.atan2(Z - d1, math.sqrt(r2)) - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
    return np.array([q1, q2, q3])


def joint_samples(robot, traj, times, base=(0.0, 0.0, 0.0), q0=None, task: str = "position"):
    """q, qd, qdd of one arm following `traj` (world frame) at `times`.

    Position by IK (closed form for Scout, Newton seeded by the previous sample otherwise),
    qd = J^+ xd, qdd = J^+ (xdd - Jdot qd) with Jdot qd by a central difference of J along qd.
    """
    times = np.asarray(times, dtype=float)
    P, V, A = traj.position(times), traj.velocity(times), traj.acceleration(times)
    off = np.zeros(P.shape[1])
    off[:3 if task == "position" else 2] = np.asarray(base, dtype=float)[:3 if task == "position" else 2]
    closed = task == "position" and puma3_parameters(robot) is not None and q0 is None
    n = robot.n
    q, qd, qdd = (np.zeros((len(times), n)) for _ in range(3))
    seed = None if q0 is None else np.asarray(q0, dtype=float)
    for k, t in enumerate(times):
        target = P[k] - off
        try:
            qk = scout_ik(robot, target) if closed else solve_ik(robot, target, seed, task)
        except IKError as e:
            raise IKError(f"{traj.name}: sample {k} at t = {t:.4f} s: {e}") from None
        J = task_jacobian(robot, qk, task)
        Jp = np.linalg.pinv(J)
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < 1e-6 * max(sv[0], 1e-300):
            raise IKError(f"{traj.name}: sample {k} at t = {t:.4f} s: the Jacobian is singular")
        qdk = Jp @ V[k]
        h = 1e-6
        Jdot_qd = (task_jacobian(robot, qk + h * qdk, task) - task_jacobian(robot, qk - h * qdk, task)) \
            @ qdk / (2 * h)
        q[k], qd[k], qdd[k] = qk, qdk, Jp @ (A[k] - Jdot_qd)
        seed = qk
    return q, qd, qdd
