"""The object's wrench and each arm's share of it: the feed-forward torque a waypoint carries.

Everything physical comes from scout_model.cooperative (the one implementation): the lumped
object's wrench f_e = -m (pdd - g_vec) on the grippers (control.md eq. 1), and its split by the
optimal load distribution (OLD, eqs 7-9, weights Qbar) or equally (f_e / 2, no squeeze). One
arm alone carries all of f_e. The feed-forward of arm i is the object part only,
ff_i = -J_i^T f_e,i: the firmware's law already adds the arm's own gravity g_i(q).
"""
from __future__ import annotations

import numpy as np

SHARES = ("old", "equal")
TASK = "position"            # Scout: force only, the square 3 x 3 translational Jacobian


def object_wrench(robot, mass: float, pdd: np.ndarray) -> np.ndarray:
    """f_e (K, 3) of a lumped mass moving with acceleration pdd (K, 3), N."""
    from scout_model.cooperative import RigidObject, object_wrench as wrench
    obj = RigidObject.lumped(mass)
    return np.array([wrench(obj, TASK, robot.spec.gravity, a) for a in np.asarray(pdd, float)])


def feedforward(robot, f_e_arm: np.ndarray, q: np.ndarray) -> np.ndarray:
    """-J^T f_e,i along one arm's samples: q (K, n), f_e_arm (K, 3) -> (K, n), N m."""
    return np.array([-robot.jacobian(qk)[:3].T @ fk for qk, fk in zip(q, f_e_arm)])


def share(robot, f_e: np.ndarray, qs, qds, qdds, qbars, method: str = "old"):
    """Split the object's wrench between the arms holding it (one robot model for all).

    f_e: (K, 3); qs/qds/qdds: one (K, n) array per holding arm; qbars: one weight per arm (n x n
    or diagonal). Returns (f_e per arm (A, K, 3), internal force of the first arm (K, 3) or
    None: its squeeze share f_e,1 - f_e / A, the others' summing to its opposite).
    """
    from scout_model.cooperative import equal_split, optimal_load_distribution
    f_e = np.asarray(f_e, dtype=float)
    A = len(qs)
    if A == 1:
        return f_e[None].copy(), None
    if method not in SHARES:
        raise ValueError(f"share method must be one of {SHARES}, got {method!r}")
    robots = [robot] * A
    fe_arms = np.zeros((A, len(f_e), 3))
    for k in range(len(f_e)):
        args = (robots, [q[k] for q in qs], [q[k] for q in qds], [q[k] for q in qdds], f_e[k])
        if method == "old":
            _, fe_list, _ = optimal_load_distribution(*args, Qbars=qbars, task=TASK)
        else:
            _, fe_list, _ = equal_split(*args, task=TASK)
        for i in range(A):
            fe_arms[i, k] = fe_list[i]
    return fe_arms, fe_arms[0] - f_e / A
