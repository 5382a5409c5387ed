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

    def __repr__(self) -> str:
        return f"Robot({self.spec.name!r}, n={self.n}, payload={self.payload} kg)"


def load_robot(name_or_path, payload: float | None = None) -> Robot:
    return Robot(load_spec(name_or_path), payload)
