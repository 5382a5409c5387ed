"""The one integrator: fixed-step classic Runge-Kutta 4, used by every simulator in the project."""
from __future__ import annotations

import numpy as np


def rk4_step(f, t: float, x: np.ndarray, dt: float) -> np.ndarray:
    """One RK4 step of xdot = f(t, x); returns x(t + dt)."""
    h = dt / 2
    k1 = f(t, x)
    k2 = f(t + h, x + h * k1)
    k3 = f(t + h, x + h * k2)
    k4 = f(t + dt, x + dt * k3)
    # (k1 + 2 k2 + 2 k3 + k4) in that order, in one temporary (the same rounding as written out)
    s = 2 * k2
    s += k1
    k = 2 * k3
    s += k
    s += k4
    s *= dt / 6
    return x + s
