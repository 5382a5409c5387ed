"""The numeric robot: one model that every simulator, planner and law evaluates.

`load_robot(name_or_path)` returns a Robot with float64 numpy methods fk, jacobian, M, C, c, g,
friction, built by lambdifying the cached symbolic model. Payload is a parameter of the model
(`with_payload(kg)` returns a copy that shares the compiled functions).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import sympy as sp

from .dynamics import SymbolicModel, derive_cached
from .robot import RobotSpec, load_spec


@dataclass(frozen=True)
class _Compiled:
    sym: SymbolicModel
    fk: object
    jacobian: object
    M: object
    Cbar: object
    g: object


_COMPILED: dict[str, _Compiled] = {}


def _compile(spec: RobotSpec) -> _Compiled:
    if spec.digest in _COMPILED:
        return _COMPILED[spec.digest]
    s = derive_cached(spec)
    args = (s.q, s.qd, s.mp)

    def lam(expr):
        return sp.lambdify(args, expr, modules="numpy", cse=True)

    comp = _Compiled(sym=s, fk=lam(s.fk), jacobian=lam(s.jacobian), M=lam(s.M),
                     Cbar=lam(s.Cbar), g=lam(s.g))
    _COMPILED[spec.digest] = comp
    return comp


class Robot:
    """Numeric dynamics of one arm: M(q) qdd + c(q, qd) + g(q) + b(qd) = u + J^T f_e."""

    def __init__(self, spec: RobotSpec, payload: float | None = None):
        self.spec = spec
        self.payload = spec.payload_mass if payload is None else float(payload)
        if self.payload < 0 or not math.isfinite(self.payload):
            raise ValueError(f"payload must be a finite mass >= 0 kg, got {payload}")
        self._c = _compile(spec)
        n = spec.n
        self.n = n
        self._zero = np.zeros(n)
        f = [j.friction for j in spec.joints]
        self.bv = np.array([x.viscous for x in f])
        self.bd = np.array([x.coulomb for x in f])
        self.bs = np.array([x.static for x in f])
        self.eps = np.array([x.stribeck_velocity for x in f])
        self.u_stall = np.array([j.actuator.stall_torque for j in spec.joints])
        self.w_nl = np.array([j.actuator.no_load_speed for j in spec.joints])

    # --- description passthroughs -------------------------------------------------------
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def joints(self):
        return self.spec.joints

    @property
    def arms(self):
        return self.spec.arms

    @property
    def symbolic(self) -> SymbolicModel:
        return self._c.sym

    @property
    def flexible(self):
        return self.spec.flexible

    def with_payload(self, kg: float) -> "Robot":
        return Robot(self.spec, kg)

    # --- numeric model --------------------------------------------------------------------
    def _call(self, fn, q, qd=None):
        q = np.asarray(q, dtype=float)
        qd = self._zero if qd is None else np.asarray(qd, dtype=float)
        return np.array(fn(q, qd, self.payload), dtype=float)

    def fk(self, q) -> np.ndarray:
        return self._call(self._c.fk, q)

    def jacobian(self, q) -> np.ndarray:
        return self._call(self._c.jacobian, q)

    def M(self, q) -> np.ndarray:
        return self._call(self._c.M, q)

    def C(self, q, qd) -> np.ndarray:
        """Christoffel matrix Cbar(q, qd): c = Cbar qd, Mdot - 2 Cbar skew-symmetric."""
        return self._call(self._c.Cbar, q, qd)

    def c(self, q, qd) -> np.ndarray:
        return self.C(q, qd) @ np.asarray(qd, dtype=float)

    def g(self, q) -> np.ndarray:
        return self._call(self._c.g, q).reshape(self.n)

    def friction_coulomb(self, qd) -> np.ndarray:
        """Non-viscous part: sgn(qd) [bd + (bs - bd) exp(-|qd| / eps)] (scout.md)."""
        qd = np.asarray(qd, dtype=float)
        return np.sign(qd) * (self.bd + (self.bs - self.bd) * np.exp(-np.abs(qd) / self.eps))

    def friction(self, qd) -> np.ndarray:
        qd = np.asarray(qd, dtype=float)
        return self.bv * qd + self.friction_coulomb(qd)

    def torque_bounds(self, qd) -> tuple[np.ndarray, np.ndarray]:
        """DC-motor line: u_max = stall - (stall/w_nl) qd, u_min = -stall - (stall/w_nl) qd."""
        slope = self.u_stall / self.w_nl * np.asarray(qd, dtype=float)
        return -self.u_stall - slope, self.u_stall - slope

    def forward_dynamics(self, q, qd, u, f_e=None) -> np.ndarray:
        """qdd from the equation of motion (f_e: wrench on the end effector, base frame)."""
        rhs = np.asarray(u, dtype=float) - self.c(q, qd) - self.g(q) - self.friction(qd)
        if f_e is not None:
            rhs = rhs + self.jacobian(q).T @ np.asarray(f_e, dtype=float)
        return np.linalg.solve(self.M(q), rhs)

    def ee_position(self, q) -> np.ndarray:
        return self.fk(q)[:3, 3]

    # --- whole-state dynamics (rigid [q; qd], flexible [q; theta; qd; thetad]) ---------------
    @property
    def nx(self) -> int:
        """State size of one arm: 2n rigid, 4n with flexible joints."""
        return 4 * self.n if self.flexible is not None else 2 * self.n

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """h = M qdd + c + g + b(qd): the link-side torque the motion needs (no external wrench)."""
        qdd = np.asarray(qdd, dtype=float)
        return self.M(q) @ qdd + self.c(q, qd) + self.g(q) + self.friction(qd)

    def actuator_velocity(self, x) -> np.ndarray:
        """The velocity the DC-motor bound line sees: qd (rigid) or the rotor's thetad (flexible)."""
        x = np.asarray(x, dtype=float)
        n = self.n
        return x[3 * n:] if self.flexible is not None else x[n:2 * n]

    def flexible_dynamics(self, x, u, f_e=None) -> np.ndarray:
        """xdot of x = [q; theta; qd; thetad] (study 11-19): a spring k (theta - q) drives each
        link, M qdd + c + g + b(qd) = k (theta - q) + J^T f_e; the rotor J_m thetadd + k (theta - q) = u.
        Friction acts on the link side only, as in the flexible SDC form (W_f2 has no rotor block)."""
        fl = self.flexible
        if fl is None:
            raise ValueError(f"{self.name} has no [flexible] section: use forward_dynamics")
        n = self.n
        x = np.asarray(x, dtype=float)
        q, th, qd, thd = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        tau_s = np.asarray(fl.stiffness) * (th - q)
        qdd = self.forward_dynamics(q, qd, tau_s, f_e)
        thdd = (np.asarray(u, dtype=float) - tau_s) / np.asarray(fl.rotor_inertia)
        return np.concatenate([qd, thd, qdd, thdd])

    def dynamics(self, x, u, f_e=None) -> np.ndarray:
        """xdot of the whole arm state, rigid or flexible: the plant every simulator integrates."""
        if self.flexible is not None:
            return self.flexible_dynamics(x, u, f_e)
        n = self.n
        x = np.asarray(x, dtype=float)
        return np.concatenate([x[n:], self.forward_dynamics(x[:n], x[n:], u, f_e)])

    def __repr__(self) -> str:
        return f"Robot({self.spec.name!r}, n={self.n}, payload={self.payload} kg)"


def load_robot(name_or_path, payload: float | None = None) -> Robot:
    return Robot(load_spec(name_or_path), payload)
