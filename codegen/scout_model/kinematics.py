"""Symbolic forward kinematics and geometric Jacobians from a D-H table.

Standard D-H: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), with theta_i = q_i + offset for a
revolute joint and d_i = d + q_i for a prismatic one. Frame i sits at link i's distal end.
"""
from __future__ import annotations

import sympy as sp

from .robot import RobotSpec


def _exact(x: float):
    """A float as an exact sympy number when it is a short decimal (keeps 0.1 as 1/10)."""
    return sp.Rational(repr(float(x)))   # the shortest decimal that round-trips, exactly


def _cos_sin_deg(deg: float):
    """Exact cos/sin for multiples of 90 degrees (so -90 gives 0, -1 and no 6e-17 terms)."""
    if float(deg).is_integer() and int(deg) % 90 == 0:
        k = (int(deg) // 90) % 4
        return [(1, 0), (0, 1), (-1, 0), (0, -1)][k]
    rad = sp.pi * _exact(deg) / 180
    return sp.cos(rad), sp.sin(rad)


def dh_transform(theta, d, a, ca, sa) -> sp.Matrix:
    ct, st = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[ct, -st * ca, st * sa, a * ct],
                      [st, ct * ca, -ct * sa, a * st],
                      [0, sa, ca, d],
                      [0, 0, 0, 1]])


def frames(spec: RobotSpec, q: list[sp.Symbol]) -> list[sp.Matrix]:
    """T_0^i for i = 0..n (T_0^0 = identity), as sympy 4x4 matrices."""
    Ts = [sp.eye(4)]
    for i, (row, joint) in enumerate(zip(spec.dh, spec.joints)):
        ca, sa = _cos_sin_deg(row.alpha_deg)
        off = 0 if row.theta_offset_deg == 0 else sp.pi * _exact(row.theta_offset_deg) / 180
        if joint.revolute:
            theta, d = q[i] + off, _exact(row.d)
        else:
            theta, d = off, _exact(row.d) + q[i]
        Ts.append(Ts[-1] * dh_transform(theta, d, _exact(row.a), ca, sa))
    return Ts


def point_jacobian(p: sp.Matrix, q) -> sp.Matrix:
    """Translational Jacobian of a point p(q) (3 x n)."""
    return p.jacobian(sp.Matrix(q))


def angular_jacobian(spec: RobotSpec, Ts: list[sp.Matrix], upto: int) -> sp.Matrix:
    """Angular-velocity Jacobian of frame `upto` (3 x n): z_(j-1) for revolute joints j <= upto."""
    n = spec.n
    cols = []
    for j in range(n):
        if j < upto and spec.joints[j].revolute:
            cols.append(Ts[j][:3, 2])
        else:
            cols.append(sp.zeros(3, 1))
    return sp.Matrix.hstack(*cols)


def geometric_jacobian(spec: RobotSpec, Ts: list[sp.Matrix], q) -> sp.Matrix:
    """6 x n geometric Jacobian of the end effector (frame n's origin) in the base frame."""
    p = Ts[-1][:3, 3]
    return sp.Matrix.vstack(point_jacobian(p, q), angular_jacobian(spec, Ts, spec.n))
