"""The one integrator: fixed-step classic Runge-Kutta 4, used by every simulator in the project."""
from __future__ import annotations

import numpy as np


def rk4_step(f, t: float, x: np.ndarray, dt: float) -> np.ndarray:
    """One RK4 step of xdot = f(t, x); returns x(t + dt)."""
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
